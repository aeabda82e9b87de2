"""One clock on every topic: with the simulator running, planner_node's ~/trajectory and every node's
/diagnostics carry sim time (the node clock under use_sim_time), like /joint_states and /clock.

Runs ``nmpc-ros launch`` (setpoint mode) and asks the planner for plans meanwhile (about 15 s in all).
"""
import bisect
import time

from diagnostic_msgs.msg import DiagnosticArray
from nmpc_interfaces.srv import PlanTrajectory
from rosgraph_msgs.msg import Clock
from trajectory_msgs.msg import JointTrajectory

from nmpc_ros.nodes.messages import seconds
from rosproc import cli

AHEAD_S = 0.5   # [s] a message stamped with a sim time may arrive this long before that /clock does


def test_trajectory_and_diagnostics_carry_sim_time(ros, spawn, tmp_path):
    clock, got = [(0.0, 0.0)], []   # clock: (arrival [s, monotonic], sim time [s]); got: (node, stamp [s], arrival)

    def keep(node_of):
        return lambda msg: got.append((node_of(msg), seconds(msg.header.stamp), time.monotonic()))

    def heard(arrival):   # the latest /clock [s] that had arrived by ``arrival``
        return clock[bisect.bisect_right(clock, (arrival, float('inf'))) - 1][1]

    subs = [ros.node.create_subscription(Clock, '/clock', lambda m: clock.append((time.monotonic(), seconds(m.clock))),
                                         10),
            ros.node.create_subscription(JointTrajectory, '/planner_node/trajectory', keep(lambda m: 'plan'), 10),
            ros.node.create_subscription(DiagnosticArray, '/diagnostics',
                                         keep(lambda m: m.status[0].name.split(':')[0]), 10)]
    client = ros.node.create_client(PlanTrajectory, '/planner_node/plan_trajectory')
    try:
        launcher = spawn(cli('launch', '--duration', '30', '--out', tmp_path))

        def counts():   # messages with a sim-time stamp, per source
            return {n: sum(1 for g in got if g[0] == n and g[1] > 0) for n in ('plan', 'planner_node', 'nmpc_node')}
        assert ros.spin_until(lambda: counts()['nmpc_node'] >= 5, 60.0), (counts(), launcher.output)
        # A plan request each second until the planner's answer carries its sim-time clock (its first
        # /clock may come late on a loaded machine: until then ROS time is 0).
        assert ros.spin_until(lambda: min(counts().values()) >= 1, 30.0, period=1.0, every=lambda: client.call_async(
            PlanTrajectory.Request(horizon=2.0, knots=20)) if client.service_is_ready() else None), \
            (counts(), launcher.output)
        checked_until = time.monotonic()
        ros.spin_for(AHEAD_S)   # the /clock after the last message checked
    finally:
        ros.node.destroy_client(client)
        for sub in subs:
            ros.node.destroy_subscription(sub)
    # Sim time starts at 0 with the launch (wall-clock stamps would be ~1.7e9 s); each stamp is not far
    # behind the sim time heard when it arrived, and not ahead of the sim time heard AHEAD_S later (plus
    # one /clock tick: /clock and the other topics are not ordered with each other, and on a loaded machine
    # a /clock message can arrive after a message stamped with it). Stamp 0 is ROS time before a node's
    # first /clock: allowed only until that node's first stamped message.
    for source in ('plan', 'planner_node', 'nmpc_node'):
        stamps = [g[1:] for g in got if g[0] == source and g[2] <= checked_until]
        first = next(k for k, (stamp, _) in enumerate(stamps) if stamp > 0)
        assert all(stamp == 0.0 for stamp, _ in stamps[:first]), (source, stamps)
        off = [(stamp, heard(arrival), heard(arrival + AHEAD_S)) for stamp, arrival in stamps[first:]
               if not stamp <= heard(arrival + AHEAD_S) + 0.01 or heard(arrival) - stamp > 1.5]
        assert not off, (source, off)
