"""Benchmark (issue 4, Acceptance: Benchmark, node level): sim_node and nmpc_node as real processes over DDS
(Fast DDS on loopback, a private ROS domain), 30 s of closed loop at 50 Hz from hanging rest (swing-up and
balancing). Reports the achieved control rate and deadline misses (nmpc_node's /diagnostics), the time
from a /joint_states stamp to the command's arrival, and the simulator's real-time factor.

    python bench/nmpc_node_rate.py [--duration S] [--runs R] [--params-file config/cartpole.yaml]
                                   [--rate HZ] [--solver NAME] [--sim-time] [--param NAME=VALUE ...]

--rate sets nmpc_node's control rate (the model's dt unchanged) and sim_node's /joint_states rate to it
when above the file's 100 Hz (the node steps once a period, control/pacing.py); --solver
nmpc_node's solver; --sim-time runs nmpc_node on sim_node's /clock, as `nmpc-ros launch` does (default: wall
time); --param another nmpc_node parameter (e.g. realtime_priority=0).

This process is the observer: a separate process like the sim, subscribing /joint_states,
/effort_controller/commands and /nmpc_node/predicted_trajectory. nmpc_node publishes its prediction right
after each command, stamped with the /joint_states stamp that step used; commands and predictions are paired
by arrival order, and latency = arrival of command k - arrival of the /joint_states message with prediction
k's stamp, both on this process's monotonic clock (callback entry, so its executor's dispatch is included;
the same from the middleware's receive timestamps is shown beside it).
Nodes are started with ``-p nmpc_node:min_subscribers:=2``: control starts once the sim and this observer
subscribe to the commands. Every process started is stopped by PID: SIGINT, then SIGTERM, then SIGKILL.
"""
import argparse
import fcntl
import math
import os
import shlex
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

# Domain ids whose DDS ports stay clear of Linux's ephemeral range, claimed through the same lock files as
# the test sessions (test/conftest.py), so that a test run beside this benchmark never shares its domain.
DOMAIN_IDS = [d for d in range(1, 102) if d != 17] + list(range(215, 233))
CONTROL = 'nmpc_node: control'
PAIR_GAP_S = 0.005  # a prediction is expected within this after its command [s] (more is counted)
START_TIMEOUT_S = 60.0
LEVELS = {b'\x00': 'OK', b'\x01': 'WARN', b'\x02': 'ERROR', b'\x03': 'STALE'}


def claim_domain_id():
    """(domain id, its lock file kept open until exit) that no test session or other run holds."""
    for k in range(len(DOMAIN_IDS)):
        domain = DOMAIN_IDS[(os.getpid() + k) % len(DOMAIN_IDS)]
        lock = open(os.path.join(tempfile.gettempdir(), f'nmpc_ros_test_domain_{domain}.lock'), 'w')
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
            return domain, lock
        except BlockingIOError:
            lock.close()
    raise SystemExit('bench: every ROS domain id is held')


DOMAIN, _LOCK = claim_domain_id()
os.environ.update(ROS_DOMAIN_ID=str(DOMAIN), AMENT_PREFIX_PATH=sys.prefix, PYTHONUNBUFFERED='1')
from bench import machine  # noqa: E402
from nmpc_ros import dds  # noqa: E402

dds.apply(os.environ)  # before rclpy: this observer on the nodes' DDS profile (loopback only), as under `make`
# a profile of the user's own: not with LOCALHOST (the rmw would add a transport on every interface)
os.environ.setdefault(dds.RANGE_ENV, 'SYSTEM_DEFAULT' if os.environ.get(dds.PROFILE_ENV) else 'LOCALHOST')

import numpy as np  # noqa: E402
import rclpy  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.qos import QoSProfile  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402
from trajectory_msgs.msg import JointTrajectory  # noqa: E402

from bench.peers.closed_loop import TOLERANCE, theta_error  # noqa: E402
from nmpc_ros.cli.processes import NodeProcess, node_argv  # noqa: E402
from nmpc_ros.closed_loop import settle_time  # noqa: E402

# Reliable and deep; a writer of depth 1 (the sim's) can still overwrite a sample before this observer takes
# it: such states are reported as stamps not seen.
QOS = QoSProfile(depth=200)


def stamp_us(stamp) -> int:
    """A header stamp as integer microseconds (the key pairing a prediction with its /joint_states)."""
    return stamp.sec * 1_000_000 + int(round(stamp.nanosec / 1e3))


@dataclass
class Msg:
    """One received message: ``mono`` = time.monotonic() at callback entry [s] (the figure asked for),
    ``dds`` = the middleware's receive timestamp [s] (system clock; not delayed by this executor's dispatch
    order), ``value``: the stamp [us] of a prediction, the command [N], the hinge angle [rad] of a state."""

    mono: float
    dds: float
    value: float


class Observer(Node):
    """Records every message of interest as a Msg."""

    def __init__(self):
        super().__init__('nmpc_bench_observer')
        self.states = {}        # stamp [us] -> Msg (value: hinge angle)
        self.commands = []      # Msg (value: u [N])
        self.predictions = []   # Msg (value: stamp [us] of the state the step used)
        self.reports = []       # (arrival [s], level, message, values)
        self.create_subscription(JointState, '/joint_states', self.on_state, QOS)
        self.create_subscription(Float64MultiArray, '/effort_controller/commands', self.on_command, QOS)
        self.create_subscription(JointTrajectory, '/nmpc_node/predicted_trajectory', self.on_prediction, QOS)
        self.create_subscription(DiagnosticArray, '/diagnostics', self.on_diagnostics, QOS)

    @staticmethod
    def msg(info, value) -> Msg:
        return Msg(time.monotonic(), info['received_timestamp'] * 1e-9, value)

    def on_state(self, msg, info):
        hinge = msg.position[list(msg.name).index('hinge')] if 'hinge' in msg.name else math.nan
        self.states[stamp_us(msg.header.stamp)] = self.msg(info, hinge)

    def on_command(self, msg, info):
        self.commands.append(self.msg(info, msg.data[0] if len(msg.data) else math.nan))

    def on_prediction(self, msg, info):
        self.predictions.append(self.msg(info, stamp_us(msg.header.stamp)))

    def on_diagnostics(self, msg):
        now = time.monotonic()
        for s in msg.status:
            if s.name == CONTROL:
                self.reports.append((now, s.level, s.message, {kv.key: kv.value for kv in s.values}))


class QuietNode(NodeProcess):
    """A node process whose output is kept (shown only if it fails) rather than copied to stdout."""

    def __init__(self, name: str, argv: list):
        self.lines, self.argv = [], argv
        super().__init__(name, argv)

    def _copy(self):
        for line in self.proc.stdout:
            self.lines.append(line.rstrip())


def start_nodes(params_file: Path, nmpc_params: dict, sim_params: dict) -> list:
    return [QuietNode('sim_node', node_argv('sim_node', [params_file], sim_params)),
            QuietNode('nmpc_node', node_argv('nmpc_node', [params_file], {'min_subscribers': 2, **nmpc_params}))]


def stop_nodes(procs: list) -> dict:
    """SIGINT each by PID, then (NodeProcess.wait) SIGTERM and SIGKILL after the grace period; exit codes."""
    for p in procs:
        p.stop()
    deadline = time.monotonic() + 5.0
    return {p.name: p.wait(deadline) for p in procs}


def cpu_seconds(pid: int = None) -> float:
    """CPU time [s] (user + system) a process has used so far (None: this one)."""
    if pid is None:
        t = os.times()
        return t.user + t.system
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def cpu_use(procs: list) -> dict:
    """name -> CPU seconds so far, for the nodes and this observer."""
    use = {'observer': cpu_seconds()}
    for p in procs:
        try:
            use[p.name] = cpu_seconds(p.proc.pid)
        except (FileNotFoundError, IndexError):
            use[p.name] = math.nan
    return use


def spin_until(executor, procs, done, timeout: float) -> bool:
    """Spin until done() (True) or timeout / a node died (False)."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.01)
        if done():
            return True
        if any(p.died() for p in procs):
            return False
    return False


def pair(obs: Observer, t0: float, t1: float):
    """(pairs [(command, prediction)], commands, predictions, by_order) of the predictions that arrived in
    [t0, t1] and the commands from the one just before the first prediction to the last prediction (receive
    order). Command k goes with prediction k when the counts match and each prediction comes between its
    command and the next (by_order); otherwise each prediction goes with the last command before it, and the
    commands left over are the node's commands without a prediction (fallback or safe commands)."""
    preds = [p for p in obs.predictions if t0 <= p.mono <= t1]
    first = max(i for i, c in enumerate(obs.commands) if c.dds <= preds[0].dds)
    cmds = [c for c in obs.commands[first:] if c.dds <= preds[-1].dds]
    nxt = [c.dds for c in cmds[1:]] + [math.inf]
    by_order = len(cmds) == len(preds) and all(c.dds <= p.dds < n for c, p, n in zip(cmds, preds, nxt))
    if by_order:
        return list(zip(cmds, preds)), cmds, preds, True
    times = np.array([c.dds for c in cmds])
    return [(cmds[int(np.searchsorted(times, p.dds, 'right')) - 1], p) for p in preds], cmds, preds, False


def latency_figures(obs: Observer, t0: float, t1: float) -> dict:
    """Stamp-to-command-arrival latency per step (monotonic at callback entry, and by receive timestamps)
    and the pairing check."""
    pairs, cmds, preds, by_order = pair(obs, t0, t1)
    found = [(c, p, obs.states[p.value]) for c, p in pairs if p.value in obs.states]
    gaps = np.array([p.dds - c.dds for c, p in pairs])
    received = np.sort([m.dds for m in obs.states.values()])
    newer = [np.sum((received > st.dds) & (received < c.dds)) for c, _, st in found]
    return {'steps': len(pairs), 'commands': len(cmds), 'predictions': len(preds), 'by_order': by_order,
            'unpaired': len(cmds) - len({id(c) for c, _ in pairs}), 'late': int(np.sum(gaps > PAIR_GAP_S)),
            'gap_max_ms': 1e3 * float(gaps.max()), 'gap_min_ms': 1e3 * float(gaps.min()),
            'missing_state': len(pairs) - len(found), 'newer': np.array(newer),
            'lat_ms': 1e3 * np.array([c.mono - st.mono for c, _, st in found]),
            'lat_dds_ms': 1e3 * np.array([c.dds - st.dds for c, _, st in found]),
            'period_ms': 1e3 * np.diff([p.dds for p in preds])}


def node_figures(obs: Observer, t0: float, t1: float) -> dict:
    """nmpc_node's own /diagnostics summaries that arrived in (t0, t1]: rate, misses, solve times."""
    reps = [r for r in obs.reports if t0 < r[0] <= t1 and 'rate_hz' in r[3]]
    windows = [np.array([float(v) for v in r[3].get('solve_times_ms', '').split()]) for r in reps]
    misses = [int(r[3]['deadline_misses']) for r in reps]
    paths = [(float(r[3]['command_path_median_ms']), float(r[3]['command_path_max_ms'])) for r in reps
             if 'command_path_median_ms' in r[3]]
    return {'windows': len(reps), 'rate': [float(r[3]['rate_hz']) for r in reps], 'misses': sum(misses),
            'path_ms': np.array(paths).reshape(-1, 2),
            'solve_ms': np.concatenate(windows) if windows else np.zeros(0),
            'first_solve_ms': windows[0][0] if windows and windows[0].size else math.nan,
            'miss_windows': [(i, m, int(np.sum(w > 20.0))) for i, (m, w) in enumerate(zip(misses, windows)) if m],
            'levels': sorted({(r[1], r[2]) for r in obs.reports if t0 < r[0] <= t1}, key=str)}


def sim_figures(obs: Observer, t0: float, t1: float, start_stamp: int) -> dict:
    """Real-time factor (sim seconds per observer second) and the swing-up seen in /joint_states."""
    items = sorted((s, m.mono, m.value) for s, m in obs.states.items() if t0 <= m.mono <= t1)
    stamps, arrivals, theta = (np.array(v, float) for v in zip(*items))
    t = (stamps - start_stamp) * 1e-6
    err = theta_error(np.column_stack([np.zeros_like(theta), theta]))
    after = t >= 0
    return {'rtf': (stamps[-1] - stamps[0]) * 1e-6 / (arrivals[-1] - arrivals[0]), 'samples': len(stamps),
            'settle_s': settle_time(t[after], err[after], TOLERANCE), 'final_err': float(err[-1])}


def ms(v, q=None) -> str:
    v = np.asarray(v, float)
    if v.size == 0:
        return '-'
    return f'{(np.median(v) if q is None else (v.max() if q == 100 else np.percentile(v, q))):.2f}'


def report(lat: dict, node: dict, sim: dict, u: np.ndarray, duration: float, cpu: dict, rate: float = 50.0):
    per = lat['period_ms']
    missing = f'; {lat["missing_state"]} stamps not seen on /joint_states' if lat['missing_state'] else ''
    print(f'closed loop: {duration:.1f} s on the observer clock from the first prediction; {lat["steps"]} steps '
          f'(expected {duration * rate:.0f} at {rate:g} Hz)')
    how = ('paired by arrival order (same count, each prediction between its command and the next)' if lat['by_order']
           else f'NOT paired by order: each prediction taken with the last command before it; {lat["unpaired"]} '
                f'commands without a prediction (the node\'s fallback or safe commands)')
    print(f'pairing: {lat["commands"]} commands, {lat["predictions"]} predictions: {how}; predictions '
          f'{lat["gap_min_ms"]:.2f}..{lat["gap_max_ms"]:.2f} ms after their command, {lat["late"]} more than '
          f'{PAIR_GAP_S * 1e3:g} ms after{missing}')
    print(f'latency /joint_states stamp -> command arrival, as a subscriber like the sim sees it (the state\'s '
          f'arrival at this observer to the command\'s, monotonic clock at callback entry): median '
          f'{ms(lat["lat_ms"])} ms, p99 {ms(lat["lat_ms"], 99)} ms, max {ms(lat["lat_ms"], 100)} ms over '
          f'{lat["lat_ms"].size} steps')
    print(f'  the same by the middleware\'s receive timestamps: median {ms(lat["lat_dds_ms"])} ms, p99 '
          f'{ms(lat["lat_dds_ms"], 99)} ms, max {ms(lat["lat_dds_ms"], 100)} ms')
    print(f'  /joint_states newer than the one used had arrived before the command in '
          f'{100 * np.mean(lat["newer"] > 0):.0f}% of steps (median {np.median(lat["newer"]):.0f} per step): the node '
          f'steps once a period (control/pacing.py); a newer one came while it computed')
    late = 1.5e3 / rate
    print(f'achieved rate (observer, prediction receive times): {1e3 / np.mean(per):.2f} Hz; period median '
          f'{ms(per)} ms, p99 {ms(per, 99)} ms, max {ms(per, 100)} ms; periods > {late:g} ms: '
          f'{int(np.sum(per > late))}')
    rates = node['rate']
    print(f"nmpc_node /diagnostics ({node['windows']} windows at 2 Hz): rate median "
          f"{np.median(rates) if rates else math.nan:.2f} Hz (min {min(rates) if rates else math.nan:.2f}), "
          f"deadline misses {node['misses']}, solve time median {ms(node['solve_ms'])} / p95 "
          f"{ms(node['solve_ms'], 95)} / max {ms(node['solve_ms'], 100)} ms over {node['solve_ms'].size} steps")
    if node['path_ms'].size:
        print(f"  nmpc_node's own path, the state callback's entry -> the command's publish: median of the windows' "
              f"medians {np.median(node['path_ms'][:, 0]):.3f} ms, max {node['path_ms'][:, 1].max():.3f} ms")
    slow = sum(n for _, _, n in node['miss_windows'])
    print(f"  first step's solve (cold guess) {node['first_solve_ms']:.1f} ms; of the {node['misses']} misses, {slow} "
          f"are steps whose solve alone took > 20 ms; windows with misses (index 0.5 s each: misses, solves > 20 ms): "
          + (', '.join(f'{i}: {m}, {n}' for i, m, n in node['miss_windows'][:12]) or 'none')
          + (' ...' if len(node['miss_windows']) > 12 else ''))
    for level, message in node['levels']:
        print(f'  /diagnostics {LEVELS.get(level, level)}: {message}')
    settle = 'never' if sim['settle_s'] is None else f'{sim["settle_s"]:.2f} s'
    print(f"sim: real-time factor {sim['rtf']:.3f} ({sim['samples']} /joint_states); |theta - pi| < "
          f"{TOLERANCE} for good from {settle} after the first command, final {sim['final_err']:.1e} rad; "
          f"max |u| {np.max(np.abs(u)):.2f} N, NaN commands: {int(np.sum(~np.isfinite(u)))}")
    print('CPU use over the run (1.0 = one core of ' + f'{os.cpu_count()}): ' +
          ', '.join(f'{n} {v:.2f}' for n, v in cpu.items()))


def measure(executor, obs, procs, duration: float):
    """Wait for the first prediction, then record ``duration`` s; the figures (or None if it failed)."""
    if not spin_until(executor, procs, lambda: obs.predictions, START_TIMEOUT_S):
        return None
    t0, start_stamp = obs.predictions[0].mono, obs.predictions[0].value
    cpu0 = cpu_use(procs)
    spin_until(executor, procs, lambda: time.monotonic() - t0 >= duration, duration + 1.0)
    t1 = time.monotonic()
    cpu = {n: (v - cpu0[n]) / (t1 - t0) for n, v in cpu_use(procs).items()}
    executor.spin_once(timeout_sec=0.05)  # the last command's prediction
    u = np.array([c.value for c in obs.commands if t0 - 0.1 <= c.mono <= t1])
    return (latency_figures(obs, t0, t1), node_figures(obs, t0, t1), sim_figures(obs, t0, t1, start_stamp), u,
            t1 - t0, cpu)


def run_once(executor, params_file: Path, duration: float, nmpc_params=None, sim_params=None):
    """Start the nodes (nmpc_node with ``nmpc_params``, sim_node with ``sim_params`` {name: value} over the
    file's), record ``duration`` s with a fresh observer, stop them; the figures, or None."""
    obs = Observer()
    executor.add_node(obs)
    procs = start_nodes(params_file, nmpc_params or {}, sim_params or {})
    for p in procs:
        print(f'  {p.name} (pid {p.proc.pid}): {shlex.join(p.argv)}')
    try:
        figures = measure(executor, obs, procs, duration)
    finally:
        codes = stop_nodes(procs)
        executor.remove_node(obs)
        obs.destroy_node()
    print(f'node exit codes: {codes}')
    for p in procs:
        if figures is None or codes[p.name] != 0:
            print(f'--- {p.name} (exit code {codes[p.name]}), its last output:\n' + '\n'.join(p.lines[-30:]))
    return figures


def print_summary(runs: list):
    """One line per figure across the runs (each run restarts the nodes: a new timer/publishing phase)."""
    def each(fn, spec='.1f'):
        return ' '.join(format(fn(*r), spec) for r in runs)
    print(f'\nover {len(runs)} runs: latency median [ms] {each(lambda lat, *_: np.median(lat["lat_ms"]))}; '
          f'p99 [ms] {each(lambda lat, *_: np.percentile(lat["lat_ms"], 99))}; '
          f'deadline misses {each(lambda lat, node, *_: node["misses"], "d")}; '
          f'node rate min [Hz] {each(lambda lat, node, *_: min(node["rate"]))}; '
          f'steps {each(lambda lat, *_: lat["steps"], "d")}')


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--duration', type=float, default=30.0, help='seconds of closed loop to record')
    ap.add_argument('--runs', type=int, default=1, help='closed loops, each with freshly started nodes')
    ap.add_argument('--params-file', type=Path, default=ROOT / 'config' / 'cartpole.yaml')
    ap.add_argument('--rate', type=float, default=50.0, help='nmpc_node control rate [Hz]')
    ap.add_argument('--solver', default='', help='nmpc_node solver ("" = the file\'s)')
    ap.add_argument('--sim-time', action='store_true', help="nmpc_node on sim_node's /clock (use_sim_time)")
    ap.add_argument('--param', action='append', default=[], metavar='NAME=VALUE',
                    help='another nmpc_node parameter, e.g. realtime_priority=0 (repeatable)')
    args = ap.parse_args()
    if any('=' not in a for a in args.param):
        ap.error(f'--param takes NAME=VALUE, not {next(a for a in args.param if "=" not in a)!r}')
    extra = dict(a.split('=', 1) for a in args.param)
    taken = extra.keys() & {'rate', 'solver', 'use_sim_time', 'min_subscribers'}
    if taken:
        ap.error(f'--param {", ".join(sorted(taken))}: set by this benchmark (--rate, --solver, --sim-time)')
    nmpc_params = {'rate': args.rate, **({'solver': args.solver} if args.solver else {}),
                   **({'use_sim_time': 'true'} if args.sim_time else {}), **extra}
    sim_params = {'publish_rate': args.rate} if args.rate > 100.0 else {}
    started = time.perf_counter()
    print(f'command: {shlex.join([Path(sys.executable).name, *sys.argv])}   (ROS_DOMAIN_ID {DOMAIN}, DDS profile '
          f'{os.environ.get(dds.PROFILE_ENV) or "none"}; {machine.state()})')
    rclpy.init()
    executor = SingleThreadedExecutor()
    runs = []
    try:
        for k in range(args.runs):
            print(f'\n--- run {k + 1} of {args.runs}')
            figures = run_once(executor, args.params_file, args.duration, nmpc_params, sim_params)
            if figures is None:
                raise SystemExit('bench: the closed loop did not start (no prediction) or a node died')
            report(*figures, rate=args.rate)
            runs.append(figures)
    finally:
        executor.shutdown()
        rclpy.try_shutdown()
    if len(runs) > 1:
        print_summary(runs)
    print(f'at end: {machine.state()}; total benchmark time {time.perf_counter() - started:.0f} s')


if __name__ == '__main__':
    main()
