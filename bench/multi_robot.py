"""Benchmark (issue 13, Scale: Robots): K cart-poles on this machine at once, each its own sim_node and
nmpc_node (50 Hz, setpoint mode: swing-up and balance) under a namespace of its own, started with
``nmpc-ros launch --namespace robotI --nodes sim nmpc`` (so each launcher also records its robot).

    python bench/multi_robot.py [--robots 1 2 4 8] [--duration 15] [--solver NAME] [--json FILE]

For each K, the K launches start together, and their controllers hold the safe command until this process
subscribes to their command topics (``min_subscribers`` 3: the sim, the recorder and this observer),
which it does once every controller is ready: the K swing-ups start within one period. Then, over the
window in which all K command, per robot: the commands' arrival rate here (wall clock), the deadline
misses and solve times nmpc_node reports on /diagnostics (status /robotI/nmpc_node: control), its sim's
real-time factor (that status's sim-time stamps against their arrival), and the CPU time of its sim_node,
nmpc_node and launcher processes (/proc); after the run, whether the pole settled (the launch's summary).
A K holds when every pole settled, every robot's command rate and real-time factor are within 5 % of
nominal and at most 2 % of the steps missed their deadline; the table names the first K that does not.
Once a K loses a pole the larger ones are not tried (``--all`` tries them).
"""
import argparse
import json
import math
import os
import signal
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'bench'))
import machine  # noqa: E402
import nmpc_node_rate as node_rate  # noqa: E402  (also for its side effect: a private ROS domain, the ROS environment)
from nmpc_ros import dds  # noqa: E402

dds.apply(os.environ)  # before rclpy: loopback only, like the nodes

import numpy as np  # noqa: E402
import rclpy  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402

from nmpc_ros.nodes.messages import seconds, status_name  # noqa: E402

BIN = Path(sys.executable).parent
RATE_HZ = 50.0
TOLERANCE = 0.05          # rate and real-time factor within 5 % of nominal
MISS_SHARE = 0.02         # at most 2 % of the steps late
READY_TIMEOUT_S = 300.0   # K controllers loading their solvers on 2 cores
NODES = ('sim_node', 'nmpc_node')
LAUNCH_GRACE_S = 30.0     # a launch asked to stop: its nodes' grace (5 s each, one at a time), its summary and plot


class Observer(Node):
    """Hears every robot's controller status on /diagnostics and, once subscribed (``listen``), the
    arrival times of its commands."""

    def __init__(self, robots: list):
        super().__init__('nmpc_bench_multi_robot')
        self.robots = robots
        self.status = {status_name(f'/{r}', 'nmpc_node', 'control'): r for r in robots}
        self.reports = {r: [] for r in robots}    # (arrival [s, monotonic], stamp [s, sim time], message, values)
        self.commands = {r: [] for r in robots}   # (arrival [s, monotonic], any non-zero value)
        self.create_subscription(DiagnosticArray, '/diagnostics', self.on_diagnostics, 100)

    def on_diagnostics(self, msg):
        now = time.monotonic()
        for s in msg.status:
            if s.name in self.status:
                self.reports[self.status[s.name]].append(
                    (now, seconds(msg.header.stamp), s.message, {kv.key: kv.value for kv in s.values}))

    def ready(self) -> bool:
        """Every controller is active and holding for want of subscribers (its solver is loaded)."""
        return all(any(m.startswith('holding:') for _, _, m, _ in self.reports[r][-3:]) for r in self.robots)

    def listen(self):
        for r in self.robots:
            self.create_subscription(Float64MultiArray, f'/{r}/effort_controller/commands',
                                     lambda msg, r=r: self.commands[r].append((time.monotonic(), any(msg.data))),
                                     10)

    def acting_since(self, robot: str):
        """Arrival time of the robot's first non-zero command, or None."""
        return next((t for t, nonzero in self.commands[robot] if nonzero), None)


def process_tree(pid: int) -> dict:
    """{'launcher': pid, 'sim_node': pid, 'nmpc_node': pid} of a launch and the nodes it started (a node's
    command line is the interpreter, then its script)."""
    tree = {'launcher': pid}
    for task in Path(f'/proc/{pid}/task').iterdir():
        for child in (task / 'children').read_text().split():
            argv = Path(f'/proc/{child}/cmdline').read_bytes().decode().split('\0')
            tree[next(Path(a).name for a in argv if Path(a).name in NODES)] = int(child)
    return tree


def node_alive(pid: int, name: str) -> bool:
    """Whether ``pid`` is still a running ``name`` node (not a zombie, not a reused PID)."""
    try:
        state = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()[0]
        return state != 'Z' and name in Path(f'/proc/{pid}/cmdline').read_bytes().decode()
    except (FileNotFoundError, IndexError):
        return False


def stop_launches(launches: dict, trees: dict) -> dict:
    """Ask every launch to stop (SIGINT: it stops its nodes), kill one not done within LAUNCH_GRACE_S,
    then kill any node of them still running (by PID); exit codes."""
    for p in launches.values():
        p.stop()
    deadline = time.monotonic() + LAUNCH_GRACE_S
    codes = {r: p.wait(deadline) for r, p in launches.items()}
    for tree in trees.values():
        for name, pid in tree.items():
            if name != 'launcher' and node_alive(pid, name):
                print(f'killing {name} (pid {pid}), left running by its launch')
                os.kill(pid, signal.SIGKILL)
    return codes


def cpu_of(trees: dict) -> dict:
    """{robot: {process: CPU seconds so far}}."""
    return {r: {name: node_rate.cpu_seconds(pid) for name, pid in tree.items()} for r, tree in trees.items()}


def window_figures(obs: Observer, robot: str, t0: float, t1: float) -> dict:
    """One robot's figures over [t0, t1] (monotonic s)."""
    arrivals = np.array([t for t, _ in obs.commands[robot] if t0 <= t <= t1])
    reps = [(a, st, v) for a, st, m, v in obs.reports[robot] if t0 < a <= t1 and 'rate_hz' in v]
    solves = np.concatenate([np.array(v['solve_times_ms'].split(), float) for _, _, v in reps]) if reps else np.zeros(0)
    arrived, stamps = np.array([a for a, _, _ in reps]), np.array([st for _, st, _ in reps])
    return {'rate_hz': (len(arrivals) - 1) / (arrivals[-1] - arrivals[0]) if len(arrivals) > 1 else 0.0,
            'steps': int(solves.size), 'misses': sum(int(v['deadline_misses']) for _, _, v in reps),
            'solve_p95_ms': float(np.percentile(solves, 95)) if solves.size else math.nan,
            'rtf': float(np.polyfit(arrived, stamps, 1)[0]) if len(reps) > 2 else math.nan}


def run_k(executor, k: int, duration: float, folder: Path, solver: str = None) -> dict:
    """K robots at once (``solver``: nmpc_node's, None: the configuration's); the row of the table (or a
    failure's reason in 'error')."""
    robots = [f'robot{i + 1}' for i in range(k)]
    obs = Observer(robots)
    executor.add_node(obs)
    load_before = os.getloadavg()
    launches = {r: node_rate.QuietNode(r, [str(BIN / 'nmpc-ros'), 'launch', '--namespace', r, '--nodes', 'sim', 'nmpc',
                                           '--duration', str(duration), '--set', 'nmpc_node.min_subscribers=3',
                                           *(['--set', f'nmpc_node.solver={solver}'] if solver else []),
                                           '--summary', str(folder / f'{r}.json'), '--out', str(folder)])
                for r in robots}
    row, trees = {'K': k, 'load_before': load_before}, {}
    try:
        started = time.monotonic()
        ready = node_rate.spin_until(executor, list(launches.values()), obs.ready, READY_TIMEOUT_S)
        trees = {r: process_tree(p.proc.pid) for r, p in launches.items() if p.proc.poll() is None}
        if not ready:
            row['error'] = f'not every controller ready within {READY_TIMEOUT_S:.0f} s'
            return row
        row['ready_s'] = time.monotonic() - started
        obs.listen()
        node_rate.spin_until(executor, [], lambda: all(obs.acting_since(r) for r in robots), 10.0)
        t0, cpu0 = time.monotonic(), cpu_of(trees)
        # every launch stops `duration` s after its own first command: measure until just before the first does
        end = min(obs.acting_since(r) or t0 for r in robots) + duration - 0.5
        node_rate.spin_until(executor, list(launches.values()), lambda: time.monotonic() >= end, duration + 5.0)
        t1, cpu1 = time.monotonic(), cpu_of(trees)
        row['load_during'] = os.getloadavg()
        row['window_s'] = t1 - t0
        row['robots'] = {r: window_figures(obs, r, t0, t1) for r in robots}
        for r in robots:
            row['robots'][r]['cpu'] = {n: (cpu1[r][n] - cpu0[r][n]) / (t1 - t0) for n in cpu0[r]}
        codes = {r: p.wait(time.monotonic() + LAUNCH_GRACE_S) for r, p in launches.items()}
        for r in robots:
            path = folder / f'{r}.json'
            summary = json.loads(path.read_text()) if path.is_file() else {}
            row['robots'][r].update(exit_code=codes[r], settled=bool(summary.get('success')),
                                    settle_s=summary.get('settle_time_s'))
    finally:
        stop_launches(launches, trees)
        executor.remove_node(obs)
        obs.destroy_node()
    for r, p in launches.items():
        if 'error' in row or row['robots'][r]['exit_code'] != 0:
            print(f'--- {r}: its last output\n' + '\n'.join(p.lines[-20:]))
    return row


def verdict(row: dict) -> str:
    """'' if the K held, else what broke."""
    if 'error' in row:
        return row['error']
    rs = row['robots'].values()
    broken = [f'{sum(not r["settled"] for r in rs)} not settled' if not all(r['settled'] for r in rs) else '',
              'rate' if min(r['rate_hz'] for r in rs) < (1 - TOLERANCE) * RATE_HZ else '',
              'real-time factor' if min(r['rtf'] for r in rs) < 1 - TOLERANCE else '',
              'deadline misses' if sum(r['misses'] for r in rs) > MISS_SHARE * max(1, sum(r['steps'] for r in rs)) else '']
    return ', '.join(b for b in broken if b)


def print_table(rows: list):
    print('\n| K | settled | settle time max [s] | command rate min / median [Hz] | real-time factor min | '
          'deadline misses (share of steps) | solve p95 max [ms] | CPU per robot: sim / nmpc / launcher [cores] | '
          'CPU all [cores] | load average (1 min) during | holds |')
    print('|---|---|---|---|---|---|---|---|---|---|---|')
    for row in rows:
        if 'error' in row:
            print(f'| {row["K"]} | | | | | | | | | | no: {row["error"]} |')
            continue
        rs = list(row['robots'].values())
        settle = [r['settle_s'] for r in rs if r['settle_s'] is not None]
        rates = [r['rate_hz'] for r in rs]
        misses, steps = sum(r['misses'] for r in rs), sum(r['steps'] for r in rs)
        cpu = {n: np.mean([r['cpu'][n] for r in rs]) for n in NODES + ('launcher',)}
        total = sum(sum(r['cpu'].values()) for r in rs)
        why = verdict(row)
        print(f'| {row["K"]} | {sum(r["settled"] for r in rs)}/{len(rs)} | {max(settle) if settle else math.nan:.2f} | '
              f'{min(rates):.1f} / {np.median(rates):.1f} | {min(r["rtf"] for r in rs):.3f} | '
              f'{misses} ({100 * misses / max(1, steps):.1f} %) | {max(r["solve_p95_ms"] for r in rs):.1f} | '
              f'{" / ".join(f"{v:.2f}" for v in cpu.values())} | {total:.2f} | {row["load_during"][0]:.2f} | '
              f'{"yes" if not why else "no: " + why} |')
    broken = next((row['K'] for row in rows if verdict(row)), None)
    print(f'\nbreaks at K = {broken}' if broken else f'\nheld up to K = {rows[-1]["K"]} (the largest tried)')


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--robots', type=int, nargs='+', default=[1, 2, 4, 8], help='the K to try, in order')
    ap.add_argument('--duration', type=float, default=15.0, help='seconds of closed loop per robot')
    ap.add_argument('--json', type=Path, help='also write the rows as JSON')
    ap.add_argument('--solver', help="nmpc_node's solver (default: config/cartpole.yaml's)")
    ap.add_argument('--all', action='store_true', help='try every K even after one lost a pole (by default the '
                    'larger K are skipped then: they only load the machine more)')
    args = ap.parse_args()
    print(f'command: {Path(sys.executable).name} {" ".join(sys.argv)}   (ROS_DOMAIN_ID {node_rate.DOMAIN}; '
          f'{machine.state()})', flush=True)
    rclpy.init()
    executor = SingleThreadedExecutor()
    rows = []
    try:
        for k in args.robots:
            with tempfile.TemporaryDirectory(prefix=f'nmpc_multi_robot_{k}_') as folder:
                rows.append(run_k(executor, k, args.duration, Path(folder), args.solver))
            print(f'K = {k}: {json.dumps(rows[-1], default=float)}', flush=True)
            lost = 'error' in rows[-1] or not all(r['settled'] for r in rows[-1]['robots'].values())
            if lost and not args.all and k != args.robots[-1]:
                print(f'K = {k} lost control: the larger K are skipped (--all tries them)')
                break
    finally:
        executor.shutdown()
        rclpy.try_shutdown()
    print_table(rows)
    print(f'at end: {machine.state()}')
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1, default=float))


if __name__ == '__main__':
    main()
