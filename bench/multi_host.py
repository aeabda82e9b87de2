"""Benchmark (issue 13, Scale: Hosts): the cart-pole's closed loop across a network link. sim_node runs in
one Linux network namespace, planner_node and nmpc_node in another (each namespace a host of its own: its
own interfaces, addresses and ports), joined by a veth pair 10.77.0.1/24 -- 10.77.0.2/24; DDS discovers
across it by unicast only (Fast DDS initial peers, config/dds/link.xml: no multicast, no shared memory).

    .venv/bin/python bench/multi_host.py [--duration 30] [--one-host]    # as root

Needs root (ip netns, ip link): without it, or without ``ip``, it says "skipped" and exits 0. It creates
the namespaces and the link, runs the loop, and removes both again whatever happens (Ctrl-C included).
This process observes from the simulator's side (it moves into that namespace before starting ROS), with
the observer of bench/nmpc_node_rate.py: latency = arrival here of a /joint_states message to the arrival
of the command computed from it, so both crossings of the link are in it; the same figures as that
benchmark (the closed loop settled and its settle time, the controller's rate and deadline misses, CPU),
and the packets that crossed the link and the multicast groups joined on it (none expected).
``--one-host`` runs all three nodes in the simulator's namespace instead, with the same profile and
settings: the same measurement without the link, for comparison.
"""
import argparse
import ctypes
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'bench'))

SIM_NS, CTL_NS = f'nmpc_sim_{os.getpid()}', f'nmpc_ctl_{os.getpid()}'
SIM_IF, CTL_IF = f'nmpcs{os.getpid() % 100000}', f'nmpcc{os.getpid() % 100000}'   # interface names <= 15 chars
SIM_ADDR, CTL_ADDR = '10.77.0.1', '10.77.0.2'   # the addresses config/dds/link.xml names
PROFILE = ROOT / 'config' / 'dds' / 'link.xml'
CLONE_NEWNET = 0x40000000


def ip(*args, check=True):
    return subprocess.run(['ip', *args], check=check, capture_output=True, text=True)


def create_link():
    """Two network namespaces, a veth pair between them, the addresses, every interface up."""
    ip('netns', 'add', SIM_NS)
    ip('netns', 'add', CTL_NS)
    ip('link', 'add', SIM_IF, 'type', 'veth', 'peer', 'name', CTL_IF)
    for ns, dev, addr in ((SIM_NS, SIM_IF, SIM_ADDR), (CTL_NS, CTL_IF, CTL_ADDR)):
        ip('link', 'set', dev, 'netns', ns)
        ip('-n', ns, 'addr', 'add', f'{addr}/24', 'dev', dev)
        ip('-n', ns, 'link', 'set', dev, 'up')
        ip('-n', ns, 'link', 'set', 'lo', 'up')
    # Fast DDS filters out interfaces that are not running yet: wait for both ends' carrier (the kernel
    # reports it with a delay of up to a second)
    deadline = time.monotonic() + 10.0
    while not all(json.loads(ip('-n', ns, '-j', 'link', 'show', 'dev', dev).stdout)[0]['operstate'] == 'UP'
                  for ns, dev in ((SIM_NS, SIM_IF), (CTL_NS, CTL_IF))):
        if time.monotonic() > deadline:
            raise RuntimeError('the veth link did not come up within 10 s')
        time.sleep(0.05)


def remove_link():
    """Delete both namespaces (the veth pair goes with them); quiet about what is already gone."""
    for ns in (SIM_NS, CTL_NS):
        ip('netns', 'del', ns, check=False)


def enter(ns: str):
    """Move this process's main thread (and every thread it starts later: DDS's) into namespace ``ns``."""
    libc = ctypes.CDLL(None, use_errno=True)
    with open(f'/var/run/netns/{ns}') as f:
        if libc.setns(f.fileno(), CLONE_NEWNET) != 0:
            raise OSError(ctypes.get_errno(), f'setns into {ns}')


def link_counters() -> dict:
    """Bytes and packets the simulator's end of the link has sent and received so far."""
    stats = json.loads(ip('-n', SIM_NS, '-s', '-j', 'link', 'show', 'dev', SIM_IF).stdout)[0]['stats64']
    return {f'{d}_{k}': stats[d][k] for d in ('rx', 'tx') for k in ('bytes', 'packets')}


def multicast_groups() -> list:
    """IPv4 multicast groups joined on each end of the link (/proc/net/igmp of its namespace)."""
    groups = []
    for ns, dev in ((SIM_NS, SIM_IF), (CTL_NS, CTL_IF)):
        text = subprocess.run(['ip', 'netns', 'exec', ns, 'cat', '/proc/net/igmp'], capture_output=True,
                              text=True, check=True).stdout
        current = None
        for line in text.splitlines()[1:]:
            fields = line.split()
            if not line.startswith('\t'):
                current = fields[1]
            elif current == dev:   # group address as little-endian hex
                groups.append(f'{dev}: ' + '.'.join(str(b) for b in bytes.fromhex(fields[0])[::-1]))
    return groups


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--duration', type=float, default=30.0, help='seconds of closed loop to record')
    ap.add_argument('--one-host', action='store_true', help='every node on the simulator\'s side (no link crossed)')
    args = ap.parse_args()
    if os.geteuid() != 0 or not shutil.which('ip'):
        print('multi_host: skipped (needs root and iproute2\'s ip: it creates network namespaces)')
        return 0
    import machine
    import nmpc_node_rate as node_rate   # a private ROS domain and the ROS environment (rclpy not started yet)
    os.environ.update(FASTRTPS_DEFAULT_PROFILES_FILE=str(PROFILE), ROS_AUTOMATIC_DISCOVERY_RANGE='SYSTEM_DEFAULT')
    print(f'command: {Path(sys.executable).name} {" ".join(sys.argv)}   (ROS_DOMAIN_ID {node_rate.DOMAIN}, '
          f'{PROFILE.relative_to(ROOT)}; {machine.state()})')
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(1))   # cleanup below on SIGTERM too
    procs, code = [], 1
    try:
        create_link()
        print(f'link: {SIM_NS} {SIM_IF} {SIM_ADDR}/24 <-> {CTL_NS} {CTL_IF} {CTL_ADDR}/24 (veth)')
        enter(SIM_NS)
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        rclpy.init()
        executor = SingleThreadedExecutor()
        obs = node_rate.Observer()
        executor.add_node(obs)
        params = ROOT / 'config' / 'cartpole.yaml'
        ctl = SIM_NS if args.one_host else CTL_NS
        where = {'sim_node': SIM_NS, 'planner_node': ctl, 'nmpc_node': ctl}
        settings = {'sim_node': {}, 'planner_node': {'use_sim_time': 'true'},
                    'nmpc_node': {'use_sim_time': 'true', 'min_subscribers': 2}}
        before = link_counters()
        for name, ns in where.items():
            argv = ['ip', 'netns', 'exec', ns] + node_rate.node_argv(name, [params], settings[name])
            procs.append(node_rate.QuietNode(name, argv))   # ip execs the node: the same PID
            print(f'  {name} in {ns} (pid {procs[-1].proc.pid})')
        started = time.monotonic()
        figures = node_rate.measure(executor, obs, procs, args.duration)
        ready = obs.predictions[0].mono if obs.predictions else started
        if figures is None:
            print('multi_host: the closed loop did not start (no prediction across the link) or a node died')
        else:
            after = link_counters()
            print(f'closed loop {"on one side" if args.one_host else "across the link"} (the first prediction came {ready - started:.1f} s after the nodes '
                  'started):')
            node_rate.report(*figures)
            print('link (simulator end) during the run: ' + ', '.join(f'{k} {after[k] - before[k]}' for k in after))
            groups = multicast_groups()
            print(f'IPv4 multicast groups joined on the link: {", ".join(groups) or "none"} '
                  '(224.0.0.1, all hosts, is the kernel\'s own)')
            code = 0
        executor.remove_node(obs)
        obs.destroy_node()
        executor.shutdown()
        rclpy.try_shutdown()
    finally:
        codes = node_rate.stop_nodes(procs)
        remove_link()
        left = [ns for ns in (SIM_NS, CTL_NS) if ns in ip('netns', 'list').stdout]
        print(f'node exit codes: {codes}; namespaces removed: {"no, left: " + " ".join(left) if left else "yes"}')
        for p in procs:
            if code or codes.get(p.name):
                print(f'--- {p.name}, its last output:\n' + '\n'.join(p.lines[-30:]))
    print(f'at end: {machine.state()}')
    return code


if __name__ == '__main__':
    sys.exit(main())
