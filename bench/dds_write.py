"""Benchmark (issue 13, target 2): what one publish costs the publishing thread. A Float64MultiArray of one
value (nmpc_node's command) is published PUBLISHES times, PERIOD_S apart, to R reader processes (R = 1, 2:
nmpc_node's command has the simulator and, in bench/nmpc_node_rate.py, the observer), over nmpc_ros's
loopback DDS profile; reports the median and p90 / p99 of Publisher.publish's wall time, then, in
GIL_PUBLISHES more beside a thread spinning in Python, how far that thread got during a publish (0: the
publish held the GIL throughout, so no other thread of the node ran Python meanwhile).

    python bench/dds_write.py [--readers 1 2] [--publishes 1000]
"""
import argparse
import os
import shlex
import sys
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench import machine, nmpc_node_rate as rate  # noqa: E402  (claims a private ROS domain on import)
from nmpc_ros import dds  # noqa: E402

dds.apply(os.environ)   # the nodes' loopback profile, for this process and the readers it starts
import numpy as np  # noqa: E402
import rclpy  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402

TOPIC = '/dds_write_bench'
PERIOD_S = 0.005
GIL_PUBLISHES = 100   # publishes beside the spinning thread (not timed)


def reader(domain: str):
    """A reader process in ROS domain ``domain``: subscribes and takes every message until stopped."""
    os.environ['ROS_DOMAIN_ID'] = domain   # (importing nmpc_node_rate claimed one of its own)
    rclpy.init()
    node = rclpy.create_node(f'dds_write_reader_{os.getpid()}')
    node.create_subscription(Float64MultiArray, TOPIC, lambda _: None, 10)
    print('ready', flush=True)
    rclpy.spin(node)


def measure(node, readers: int, publishes: int) -> tuple:
    """(publish wall times [s], the spinning thread's increments during each) with ``readers`` reader processes."""
    procs = [rate.QuietNode('reader', [sys.executable, __file__, '--reader', str(rate.DOMAIN)]) for _ in range(readers)]
    pub = node.create_publisher(Float64MultiArray, TOPIC, 10)
    count, stop = [0], threading.Event()

    def spin():
        while not stop.is_set():
            count[0] += 1
    try:
        deadline = time.monotonic() + rate.START_TIMEOUT_S
        while pub.get_subscription_count() < readers:
            if time.monotonic() > deadline or any(p.died() for p in procs):
                raise SystemExit('bench: the readers did not come up')
            time.sleep(0.05)
        time.sleep(1.0)   # (discovery's traffic settles)
        msg, times, progress = Float64MultiArray(data=[0.0]), [], []
        for _ in range(publishes):
            t0 = time.perf_counter()
            pub.publish(msg)
            times.append(time.perf_counter() - t0)
            time.sleep(PERIOD_S)
        spinner = threading.Thread(target=spin, daemon=True)   # then, apart (it takes a core): the GIL
        spinner.start()
        for _ in range(GIL_PUBLISHES):
            before = count[0]
            pub.publish(msg)
            progress.append(count[0] - before)
            time.sleep(PERIOD_S)
        stop.set()
        spinner.join()
        return np.array(times), np.array(progress)
    finally:
        node.destroy_publisher(pub)
        rate.stop_nodes(procs)


def main():
    if sys.argv[1:2] == ['--reader']:
        return reader(sys.argv[2])
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--readers', type=int, nargs='+', default=[1, 2])
    ap.add_argument('--publishes', type=int, default=1000)
    args = ap.parse_args()
    print(f'command: {shlex.join([Path(sys.executable).name, *sys.argv])}   (ROS_DOMAIN_ID {rate.DOMAIN}; '
          f'{machine.state()})')
    rclpy.init()
    node = rclpy.create_node('dds_write_bench')
    try:
        for readers in args.readers:
            times, progress = measure(node, readers, args.publishes)
            us = 1e6 * times
            print(f'{readers} reader process{"es" if readers > 1 else ""}: publish median {np.median(us):.0f} us, '
                  f'p90 {np.percentile(us, 90):.0f}, p99 {np.percentile(us, 99):.0f}; a spinning thread advanced '
                  f'{np.median(progress):g} (median) during a publish')
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    print(f'at the end: {machine.state()}')


if __name__ == '__main__':
    main()
