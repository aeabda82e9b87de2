"""Soak (issue 14; not in CI's default run): the cart-pole's closed loop (sim + planner + NMPC balancing,
through ``nmpc-ros launch``) for a long time beside a CPU-heavy background load, pushed every 10 s and
asked for a plan every 5 s. Samples every node's resident memory and the controller's deadline misses over
time, and after the stop checks that no node process and no Fast DDS shared-memory segment is left.

    python bench/soak.py [--duration 1800] [--load 2] [--sample 10] [--json FILE] [--set NODE.PARAM=VALUE]

Figures printed: per node RSS at the first sample, the last and the max, and the growth (median of the
last quarter of samples minus that of the first quarter; bound: RSS_BOUND_MB); deadline misses per
sample window with their least-squares trend [misses/min per hour]; plan queries answered and their
median answer time; the share of time the pole was upright; leaked processes and /dev/shm segments.
Exit code 1 if a bound is broken (a node's memory growth, a leak, a node gone, a stalled loop: a gap
between two commands longer than STALL_GAP_S, the pole fallen at the end). Windows with fewer than half
the commands the controller's rate gives are counted and reported (a low rate under load), not failed.
"""
import argparse
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'bench'))
import machine  # noqa: E402
import nmpc_node_rate  # noqa: E402,F401  (imported for its side effect: a private ROS domain, the ROS environment)
from nmpc_ros import dds  # noqa: E402

dds.apply(os.environ)  # before rclpy: loopback only, like the nodes

import numpy as np  # noqa: E402
import rclpy  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import WrenchStamped  # noqa: E402
from nmpc_interfaces.srv import PlanTrajectory  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402

BIN = Path(sys.executable).parent
RSS_BOUND_MB = 50.0      # largest accepted growth of a node's resident memory over the run (not the launcher's:
                         # it keeps the whole run's record for its summary, so it grows with the duration)
RATE_HZ = 50.0           # the cart-pole controller's rate; a window with under half of it is reported as low
STALL_GAP_S = 1.0        # a gap between commands longer than this is a stall: the sim's command timeout
                         # (0.5 s) has zeroed the efforts, and the controller's watchdog (0.2 s) did not act
PUSH_EVERY_S, PLAN_EVERY_S, PUSH_N = 10.0, 5.0, 15.0
SHM = Path('/dev/shm')


def rss_mb(pid: int):
    try:
        for line in Path(f'/proc/{pid}/status').read_text().splitlines():
            if line.startswith('VmRSS:'):
                return int(line.split()[1]) / 1024
    except FileNotFoundError:
        return None


def children(pid: int) -> list:
    try:
        return [int(c) for t in Path(f'/proc/{pid}/task').iterdir() for c in (t / 'children').read_text().split()]
    except FileNotFoundError:
        return []


def name_of(pid: int) -> str:
    """The program a process runs: the first of its argv that is not the interpreter."""
    try:
        argv = [Path(a.decode()).name for a in Path(f'/proc/{pid}/cmdline').read_bytes().split(b'\0') if a]
    except FileNotFoundError:
        return '?'
    return next((a for a in argv if not a.startswith('python')), argv[0] if argv else '?')


def mapped_shm() -> set:
    """Names of /dev/shm files some live process has mapped or open."""
    names = set()
    for proc in Path('/proc').iterdir():
        if not proc.name.isdigit():
            continue
        try:
            names |= {line.split('/dev/shm/')[1].split()[0] for line in (proc / 'maps').read_text().splitlines()
                      if '/dev/shm/' in line}
            names |= {os.readlink(fd).split('/dev/shm/')[1] for fd in (proc / 'fd').iterdir()
                      if os.readlink(fd).startswith('/dev/shm/')}
        except (FileNotFoundError, PermissionError, ProcessLookupError, OSError):
            continue
    return names


def trend_per_hour(t_s, values) -> float:
    """Least-squares slope of ``values`` against time, per hour."""
    if len(t_s) < 2:
        return 0.0
    return float(np.polyfit(np.asarray(t_s) / 3600.0, np.asarray(values, float), 1)[0])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--duration', type=float, default=1800.0, help='seconds of closed loop (default 1800)')
    ap.add_argument('--load', type=int, default=2, help='busy-loop background processes (default 2)')
    ap.add_argument('--sample', type=float, default=10.0, help='sampling period [s] (default 10)')
    ap.add_argument('--json', help='also write every sample and the figures as JSON')
    ap.add_argument('--set', action='append', default=[], metavar='NODE.PARAM=VALUE',
                    help='passed on to nmpc-ros launch (e.g. nmpc_node.solver=ipopt; repeatable)')
    args = ap.parse_args()

    before = machine.state()   # (before the busy processes and the nodes start)
    shm_before = set(os.listdir(SHM))
    load = [subprocess.Popen([sys.executable, '-c', 'while True: pass']) for _ in range(args.load)]
    log = open(Path(os.environ.get('TMPDIR', '/tmp')) / f'soak_{os.getpid()}.log', 'w')
    launch = subprocess.Popen([str(BIN / 'nmpc-ros'), 'launch', '--robot', 'cartpole', '--out',
                               str(Path(log.name).parent), *[f'--set={v}' for v in args.set]],
                              stdout=log, stderr=subprocess.STDOUT)
    rclpy.init()
    node = rclpy.create_node(f'soak_{os.getpid()}')
    got = {'cmds': 0, 'misses': 0, 'upright': 0, 'states': 0, 'last_cmd': None, 'max_gap': 0.0,
           'last_state': None, 'max_state_gap': 0.0}

    def arrived(last: str, gap: str):
        """Note an arrival: got[gap], the window's largest time between two, from got[last]."""
        now = time.monotonic()
        if got[last] is not None:
            got[gap] = max(got[gap], now - got[last])
        got[last] = now

    def on_command(m):
        arrived('last_cmd', 'max_gap')
        got['cmds'] += 1
    node.create_subscription(Float64MultiArray, '/effort_controller/commands', on_command, 10)

    def on_state(m):
        arrived('last_state', 'max_state_gap')   # (with the command gap: a stall of the simulator, or of this observer)
        theta = m.position[list(m.name).index('hinge')]
        got['states'] += 1
        got['upright'] += abs(math.remainder(theta - math.pi, 2 * math.pi)) < 0.3

    def on_diag(d):
        for s in d.status:
            if s.name == 'nmpc_node: control':
                got['misses'] += sum(int(kv.value) for kv in s.values if kv.key == 'deadline_misses')
    node.create_subscription(JointState, '/joint_states', on_state, 10)
    node.create_subscription(DiagnosticArray, '/diagnostics', on_diag, 50)
    push_pub = node.create_publisher(WrenchStamped, '/sim_node/push', 10)
    plan = node.create_client(PlanTrajectory, '/planner_node/plan_trajectory')
    plans = {'asked': 0, 'answered': 0, 'failed': 0, 'times': []}

    def spin_for(seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.01)

    deadline = time.monotonic() + 600.0
    while got['cmds'] == 0 and time.monotonic() < deadline and launch.poll() is None:
        spin_for(0.1)
    if got['cmds'] == 0:
        print('the controller never commanded; see', log.name, file=sys.stderr)
        return 1
    pids = {p: name_of(p) for p in [launch.pid] + children(launch.pid)}
    print(f'soak: {args.duration:.0f} s, {args.load} busy processes, nodes {sorted(pids.values())}, '
          f'before the start: {before}', flush=True)

    samples, start = [], time.monotonic()
    next_push, next_plan, next_sample, sign = start + PUSH_EVERY_S, start + PLAN_EVERY_S, start + args.sample, 1.0
    pending = None
    while time.monotonic() - start < args.duration:
        spin_for(0.05)
        now = time.monotonic()
        if now >= next_push:
            w = WrenchStamped()
            w.wrench.force.x, sign = sign * PUSH_N, -sign
            push_pub.publish(w)
            next_push += PUSH_EVERY_S
        if pending is not None and pending[0].done():
            res = pending[0].result()
            plans['answered' if res.success else 'failed'] += 1
            plans['times'].append(now - pending[1])
            pending = None
        if now >= next_plan:
            if pending is None and plan.service_is_ready():
                plans['asked'] += 1
                pending = (plan.call_async(PlanTrajectory.Request()), now)
            next_plan += PLAN_EVERY_S
        if now >= next_sample:
            rss = {pids[p]: rss_mb(p) for p in pids}
            samples.append({'t_s': round(now - start, 1), 'rss_mb': rss, 'misses': got['misses'],
                            'commands': got['cmds'], 'max_gap_s': round(got['max_gap'], 3),
                            'max_state_gap_s': round(got['max_state_gap'], 3),
                            'upright': got['upright'] / max(got['states'], 1),
                            'load': os.getloadavg()[0]})
            got.update(misses=0, cmds=0, upright=0, states=0, max_gap=0.0, max_state_gap=0.0)
            print(json.dumps(samples[-1]), flush=True)
            next_sample += args.sample
            if any(v is None for v in rss.values()):
                print('a node is gone', file=sys.stderr)
                break

    launch.send_signal(signal.SIGINT)
    code = launch.wait(30.0)
    node.destroy_node()
    rclpy.shutdown()
    for p in load:
        p.kill()
        p.wait()
    time.sleep(1.0)
    left = [f'{pids[p]} ({p})' for p in pids if rss_mb(p) is not None]
    leaked_shm = sorted(set(os.listdir(SHM)) - shm_before - mapped_shm())

    figures, ok = {'launch_exit_code': code, 'leaked_processes': left, 'leaked_shm': leaked_shm}, True
    q = max(1, len(samples) // 4)
    for name in sorted(set(pids.values())):
        series = [s['rss_mb'][name] for s in samples if s['rss_mb'].get(name) is not None]
        growth = float(np.median(series[-q:]) - np.median(series[:q]))
        figures[f'rss_{name}'] = {'first_mb': round(series[0], 1), 'last_mb': round(series[-1], 1),
                                  'max_mb': round(max(series), 1), 'growth_mb': round(growth, 1)}
        ok &= growth < RSS_BOUND_MB or name == 'nmpc-ros'
    per_min = [s['misses'] * 60.0 / args.sample for s in samples]
    figures['deadline_misses'] = {'total': int(sum(s['misses'] for s in samples)),
                                  'per_min_first_quarter': round(float(np.mean(per_min[:q])), 2),
                                  'per_min_last_quarter': round(float(np.mean(per_min[-q:])), 2),
                                  'trend_per_min_per_hour': round(trend_per_hour([s['t_s'] for s in samples],
                                                                                 per_min), 2)}
    figures['plans'] = {k: plans[k] for k in ('asked', 'answered', 'failed')}
    figures['plans']['median_answer_s'] = round(float(np.median(plans['times'])), 3) if plans['times'] else None
    figures['upright_share'] = round(float(np.mean([s['upright'] for s in samples])), 4)
    figures['commands_per_s'] = round(float(np.mean([s['commands'] for s in samples])) / args.sample, 1)
    figures['low_rate_windows'] = sum(s['commands'] < 0.5 * RATE_HZ * args.sample for s in samples)
    figures['max_command_gap_s'] = max(s['max_gap_s'] for s in samples)
    figures['stalled_windows'] = sum(s['max_gap_s'] > STALL_GAP_S for s in samples)
    figures['max_state_gap_s'] = max(s['max_state_gap_s'] for s in samples)   # /joint_states, for comparison
    figures['load_average_mean'] = round(float(np.mean([s['load'] for s in samples])), 2)
    ok &= not left and not leaked_shm and code == 0 and samples[-1]['upright'] > 0.5 and not figures['stalled_windows']
    print(json.dumps(figures, indent=1))
    if args.json:
        Path(args.json).write_text(json.dumps({'samples': samples, 'figures': figures}, indent=1))
    print('soak:', 'OK' if ok else 'FAILED (see the figures)', f'; after the end: {machine.state()}')
    return 0 if ok else 1


if __name__ == '__main__':
    sys.exit(main())
