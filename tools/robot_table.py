"""The README's robot table, from real runs: each robot's modes through ``nmpc-ros launch`` (sim_node,
planner_node and nmpc_node over DDS), plus the configured mode on a mismatched plant with a push. Each run's
JSON summary is kept in out/robot_table/; the table between the README's robot-table markers is replaced.

    make robot-table            # or: .venv/bin/python tools/robot_table.py [--robots acrobot lander]

About 30 s a run; the figures depend on the machine's load (the line under the table says what it was).
"""
import argparse
import json
import os
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ.setdefault('NMPC_ROS_CONFIG', str(ROOT / 'config'))

from nmpc_ros import problems  # noqa: E402
from nmpc_ros.control import settings  # noqa: E402

# robot: (task, launch duration [s], other modes (a mode, or (mode, [--set values]) for a variant of its
# configuration), mismatch and push cases: [(--set values, --push TIME:FX)], [] for none)
ROBOTS = {
    'cartpole': ('swing-up from hanging rest, balance at x = 0 (setpoint) / along the 2 s plan to x = 1 m', 12,
                 ['track', 'tvlqr'], [(['sim_node.body_mass_scale.pole=1.2'], ['6:10'])]),
    'pendulum': ('swing-up with |τ| ≤ 3 N m < m g l (it must pump), balance', 10, ['track', 'tvlqr'],
                 [(['sim_node.body_mass_scale.pole=0.85'], ['6:4'])]),
    'acrobot': ('swing-up of both links, balance (elbow torque only)', 10,
                ['tvlqr', ('setpoint', ['nmpc_node.horizon_steps=60'])],   # setpoint: the swing needs 3 s ahead
                [([f'sim_node.body_mass_scale.{link}={scale}' for link in ('link1', 'link2')], ['6:2'])
                 for scale in (0.9, 1.1)]),
    'quadrotor': ('the planner\'s flip (0, 1) → (1, 1), θ 0 → 2π, z ≥ 0.2 m, then hover', 6, ['track'],
                  [(['sim_node.body_mass_scale.body=1.15'], ['3.5:1.5'])]),
    'lander': ('minimum-fuel landing, free final time; judged at touchdown', 7, ['track'],
               [(['sim_node.body_mass_scale.body=0.9'], ['1.5:0.5']),
                (['sim_node.body_mass_scale.body=1.1'], ['1.5:0.5'])]),
    'diffdrive': ('the 2 m × 1 m figure-eight in 20 s by flatness (/odom → /cmd_vel)', 26, [], []),
}
START, END = '<!-- robot-table:start -->', '<!-- robot-table:end -->'


def launch(robot, mode, duration, out: Path, sets=(), pushes=(), reuse=False) -> dict:
    """One run's JSON summary (or {'error': ...}); ``reuse``: the summary a previous run left, if any."""
    if sets or pushes:   # a folder per variant: the plot is named <robot>_<mode>.png
        out = out / 'variants' / '_'.join([*(short(v) for v in sets), *pushes])
    out.mkdir(parents=True, exist_ok=True)
    summary = out / f'{robot}_{mode}.json'
    if reuse and summary.exists():
        return json.loads(summary.read_text())
    cmd = [str(ROOT / '.venv/bin/nmpc-ros'), 'launch', '--robot', robot, '--mode', mode, '--duration', str(duration),
           '--out', str(out), '--summary', str(summary)]
    for s in sets:
        cmd += ['--set', s]
    for p in pushes:
        cmd += ['--push', p]
    print('$', ' '.join(cmd[1:]), flush=True)
    summary.unlink(missing_ok=True)
    r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=600)
    if not summary.exists():
        return {'error': f'exit {r.returncode}: {r.stderr[-300:]}'}
    s = json.loads(summary.read_text())
    print('  ' + result(s, float(pushes[0].split(':')[0]) if pushes else None), flush=True)
    return s


def short(setting: str) -> str:
    """A --set value as the table says it: 'sim_node.body_mass_scale.link1=0.9' -> 'link1=0.9'."""
    key, eq, value = setting.partition('=')
    return key.rpartition('.')[2] + eq + value


def result(s, pushed_at=None) -> str:
    """The measured outcome in a table cell; ``pushed_at`` [s after the first command]: a disturbed run,
    which succeeds when it settles again after the push (or lands)."""
    return _cell(s, pushed_at).replace('|', '\\|')


def _cell(s, pushed_at):
    if 'error' in s:
        return 'no run: ' + s['error'].splitlines()[-1][:80]
    verdict = '✓' if s['success'] else '✗'
    if s.get('touchdown'):
        td = s['touchdown']
        cell = (f'{verdict} touchdown {td["time_s"]:.2f} s, |x| {td["error"][0]:.3f} m, |θ| {td["error"][1]:.3f} rad, '
                f'v_z {td["state"][4]:.3f} m/s')
        if s.get('fuel', {}).get('plan'):
            f = s['fuel']
            cell += f', fuel {f["closed_loop"]:.3f} vs plan {f["plan"]:.3f} ({100 * (f["closed_loop"] / f["plan"] - 1):+.1f} %)'
        return cell
    if 'tracking' in s:
        e = s['tracking']
        return f'✓ RMS {100 * e["position_error_rms_m"]:.2f} cm, max {100 * e["position_error_max_m"]:.2f} cm along the path' \
            if e['position_error_rms_m'] < 0.05 else f'✗ RMS {100 * e["position_error_rms_m"]:.2f} cm'
    if pushed_at is not None:
        verdict = '✓' if s['settle_time_s'] is not None and s['settle_time_s'] >= pushed_at else '✗'
    settle = 'never settled' if s['settle_time_s'] is None else f'settled {s["settle_time_s"]:.2f} s'
    if s['held_s'] is not None:
        settle += f' (held {s["held_s"]:.1f} s)'
    cell = f'{verdict} {settle}, final error {max(s["final_error"]):.1e}'
    if s.get('plan_error'):
        cell += f', error to the plan RMS {s["plan_error"]["rms"]:.3f}'
    if s.get('minimum'):
        cell += ', min ' + ', '.join(f'{k} {v:.2f}' for k, v in s['minimum'].items())
    return cell


def table(rows) -> str:
    lines = ['| robot | state / control | task | mode | result (nominal) | mismatch + push (configured mode) |',
             '|---|---|---|---|---|---|']
    lines += ['| ' + ' | '.join(re.sub(r'(?<!\\)\|', r'\\|', c) for c in r) + ' |' for r in rows]
    return '\n'.join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--robots', nargs='+', default=list(ROBOTS), choices=list(ROBOTS))
    ap.add_argument('--no-readme', action='store_true', help='print the table only')
    ap.add_argument('--reuse', action='store_true', help='rebuild the table from the summaries the last runs left '
                    'in out/robot_table/ (runs only what is missing)')
    args = ap.parse_args()
    out = ROOT / 'out' / 'robot_table'
    out.mkdir(parents=True, exist_ok=True)
    loadfile = out / 'load.txt'   # the load while the runs ran, kept for --reuse
    load = loadfile.read_text().split() if args.reuse and loadfile.exists() else None
    rows = []
    for robot in args.robots:
        task, duration, others, disturbed = ROBOTS[robot]
        p = settings.configured(robot)
        model = problems.model_of(p)
        state = f'[{", ".join(model.state_names)}] / [{", ".join(model.control_names)}]'
        for i, entry in enumerate([p['mode']] + others):
            mode, variant = (entry, []) if isinstance(entry, str) else entry
            s = launch(robot, mode, duration, out, variant, reuse=args.reuse)
            extra = ''
            for sets, pushes in disturbed if i == 0 else []:
                d = launch(robot, mode, duration, out, sets, pushes, args.reuse)
                at, force = (float(v) for v in pushes[0].split(':'))
                extra += ('<br>' if extra else '') + \
                    f'{", ".join(short(x) for x in sets)}, push {force:g} N at {at:g} s: {result(d, at)}'
            if i == 0 and not disturbed:
                extra = 'n/a (a kinematic base)'
            label = f'{mode} ({", ".join(short(v) for v in variant)})' if variant else mode
            rows.append([robot if i == 0 else '', state if i == 0 else '', task if i == 0 else '', label, result(s),
                         extra])
    if load is None:
        load = Path('/proc/loadavg').read_text().split()[:3]
        loadfile.write_text(' '.join(load))
    text = table(rows) + f'\n\nGenerated by `make robot-table` (tools/robot_table.py); load average during the runs ' \
                         f'{" ".join(load)} (2 cores).'
    print(text)
    if not args.no_readme:
        readme = ROOT / 'README.md'
        body = readme.read_text()
        if START not in body:
            raise SystemExit(f'README.md has no {START} ... {END} markers')
        readme.write_text(re.sub(re.escape(START) + '.*?' + re.escape(END), lambda _: f'{START}\n{text}\n{END}', body,
                                 flags=re.S))
    return 0


if __name__ == '__main__':
    sys.exit(main())
