"""The differential-drive robot: wheel kinematics in the sim core, sim_node's /odom and /cmd_vel over DDS,
nmpc_node on /odom, and the figure-eight tracked in closed loop (sim + planner + NMPC, real processes)."""
import json
import math

import matplotlib.pyplot as plt
import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry
from nmpc_interfaces.srv import PlanTrajectory

from nmpc_ros.config import config_dir
from rosproc import QUERY_RESEND_S, Process, cli, node_argv, run
from sim_node.sim import CommandError, Simulator

YAML = config_dir() / 'diffdrive.yaml'
MJCF = config_dir() / 'models' / 'diffdrive.xml'


def yaw(q) -> float:
    return math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z))


# -- the sim core ----------------------------------------------------------------------------------
def test_twist_to_wheel_speeds_and_the_limit():
    sim = Simulator(MJCF, command_timeout=10.0)
    d = sim.drive
    assert (d.radius, d.track, d.wheel_speed_max) == (0.05, 0.3, 20.0)
    assert np.allclose(sim.set_twist(0.5, 1.0), [(0.5 - 0.15) / 0.05, (0.5 + 0.15) / 0.05])
    w = sim.set_twist(1.0, 4.0)   # 32 rad/s on the right wheel: both scaled by 20/32, curvature kept
    assert np.max(np.abs(w)) == pytest.approx(20.0) and (w[1] - w[0]) / (w[1] + w[0]) == pytest.approx(4.0 * 0.3 / 2)
    with pytest.raises(CommandError, match='not finite'):
        sim.set_twist(float('nan'), 0.0)
    assert np.allclose(sim.data.ctrl, w)   # the previous command stays
    with pytest.raises(CommandError, match='no diff-drive base'):
        Simulator(config_dir() / 'models' / 'cartpole.xml').set_twist(0.1, 0.0)


def test_the_base_drives_as_the_unicycle_within_slip():
    """2 s at v = 0.4 m/s from rest, then turning at omega = 1 rad/s: distance within 5 %, the yaw rate
    within 10 % (the wheels scrub and slip a little turning in place)."""
    sim = Simulator(MJCF, command_timeout=10.0, initial_pose=[0.5, -0.2, 0.3])
    sim.step(250)
    b0 = sim.base_state()
    assert np.allclose(b0.position[:2], [0.5, -0.2], atol=1e-3)
    sim.set_twist(0.4, 0.0)
    sim.step(1000)
    b1 = sim.base_state()
    travelled = np.linalg.norm(b1.position[:2] - b0.position[:2])
    assert travelled == pytest.approx(0.4 * 2.0, rel=0.05)
    heading = np.arctan2(*(b1.position[:2] - b0.position[:2])[::-1])
    assert heading == pytest.approx(0.3, abs=0.01) and b1.linear[0] == pytest.approx(0.4, rel=0.05)
    sim.set_twist(0.0, 1.0)
    sim.step(500)
    assert sim.base_state().angular[2] == pytest.approx(1.0, rel=0.1)


# -- sim_node over DDS -----------------------------------------------------------------------------
def twist(v, omega, frame='base_link'):
    msg = TwistStamped()
    msg.header.frame_id = frame
    msg.twist.linear.x, msg.twist.angular.z = float(v), float(omega)
    return msg


def drive(ros, msgs, seconds, topic_type=TwistStamped, topic='/cmd_vel'):
    """Publish ``msgs`` in turn at 50 Hz (the last one repeated) for ``seconds``; returns the /odom seen."""
    pub = ros.publisher(topic_type, topic)
    it = iter(msgs)
    with ros.record(Odometry, '/odom') as got:
        ros.spin_for(seconds, every=lambda: pub.publish(next(it, msgs[-1])))
    return [m for _, m in got]


def test_odom_frames_and_cmd_vel_rules(ros, spawn):
    sim = spawn(node_argv('sim_node', YAML, {'sim_node:command_timeout': 0.3}))
    odom = ros.messages(Odometry, '/odom', 1, timeout=20.0)[0]
    assert (odom.header.frame_id, odom.child_frame_id) == ('odom', 'base_link')
    assert yaw(odom.pose.pose.orientation) == pytest.approx(math.pi / 4, abs=1e-3)
    moving = drive(ros, [twist(0.3, 0.0)], 1.0)
    assert moving[-1].twist.twist.linear.x == pytest.approx(0.3, rel=0.1)
    # NaN and a wrong frame: rejected with a warning, the previous command (0.3 m/s) stays
    kept = drive(ros, [twist(float('nan'), 0.0), twist(0.0, 0.0, frame='map')], 0.25)
    assert kept[-1].twist.twist.linear.x == pytest.approx(0.3, rel=0.1)
    assert sim.wait_for_output(r"rejected /cmd_vel: twist is not finite", timeout=5.0)
    assert sim.wait_for_output(r"rejected /cmd_vel: frame 'map', expected 'base_link'", timeout=5.0)
    # stale: no command for longer than command_timeout (0.3 s) -> the wheels stop
    with ros.record(Odometry, '/odom') as got:
        ros.spin_for(1.5)
    assert abs(got[-1][1].twist.twist.linear.x) < 0.01 and sim.proc.poll() is None
    sim.stop()


def test_plain_twist_when_configured(ros, spawn):
    """cmd_vel_stamped false: geometry_msgs/Twist (here remapped, as any topic can be)."""
    p = spawn(node_argv('sim_node', YAML, {'sim_node:cmd_vel_stamped': False}, '-r', '/cmd_vel:=/cmd_vel_plain'))
    ros.messages(Odometry, '/odom', 1, timeout=20.0)
    msg = Twist()
    msg.linear.x = 0.25
    seen = drive(ros, [msg], 1.0, topic_type=Twist, topic='/cmd_vel_plain')
    assert seen[-1].twist.twist.linear.x == pytest.approx(0.25, rel=0.1)
    p.stop()


# -- planner_node ----------------------------------------------------------------------------------
def test_planner_service_plans_by_flatness_and_refuses_bad_routes(ros, spawn):
    spawn(node_argv('planner_node', YAML))
    ok = ros.call(PlanTrajectory, '/planner_node/plan_trajectory', PlanTrajectory.Request(), timeout=30.0,
                  resend=QUERY_RESEND_S)
    assert ok.success and ok.message.startswith('flatness: figure_eight'), ok.message
    assert ok.iterations == 0 and len(ok.trajectory.points) == 201
    assert ok.trajectory.joint_names == ['x', 'y', 'theta'] and len(ok.trajectory.points[0].velocities) == 0
    bad = ros.call(PlanTrajectory, '/planner_node/plan_trajectory',
                   PlanTrajectory.Request(goal=[2.0, 1.0, 0.0, 1.0, 4.0, 1.0, 0.0, 2.0], method='flatness'),
                   timeout=30.0, resend=QUERY_RESEND_S)
    assert not bad.success and 'waypoint 2 at [1.0, 0.0] coincides with waypoint 1' in bad.message


def test_the_plan_plot_has_no_velocity_panel_for_the_kinematic_base(tmp_path):
    """`nmpc-ros plan --plot`: positions and controls for the diff-drive (its states are all positions; the
    velocity panel was drawn empty), positions, velocities and controls for the cart-pole."""
    for robot, height in (('diffdrive', 586), ('cartpole', 880)):   # [px]: 2 or 3 panels of 8/3 in at 110 dpi
        png = tmp_path / f'{robot}.png'
        r = run(cli('plan', '--robot', robot, '--plot', png), timeout=120.0)
        assert r.returncode == 0, r.stderr
        assert plt.imread(png).shape[:2] == (height, 880), (robot, plt.imread(png).shape)


# -- nmpc_node on /odom ----------------------------------------------------------------------------
def test_stale_odom_gives_zero_twist_and_error(ros, spawn):
    """nmpc_node alone (the test plays the base): a second of /odom, then silence."""
    spawn(node_argv('nmpc_node', YAML, {'nmpc_node:mode': 'setpoint', 'nmpc_node:setpoint': '[0.5, 0.0, 0.0]'}))
    ros.messages(TwistStamped, '/cmd_vel', 1, timeout=30.0)
    pub = ros.publisher(Odometry, '/odom')
    n = [0]

    def publish():
        if n[0] < 50:
            msg = Odometry()
            msg.header.stamp = ros.node.get_clock().now().to_msg()
            msg.pose.pose.orientation.w = 1.0
            pub.publish(msg)
        n[0] += 1

    with ros.record(TwistStamped, '/cmd_vel') as cmds, ros.record(DiagnosticArray, '/diagnostics') as diags:
        ros.spin_for(3.0, every=publish)
    twists = [(m.twist.linear.x, m.twist.angular.z) for _, m in cmds]
    assert any(v > 0.05 for v, _ in twists)                               # driving towards x = 0.5
    assert all(v == 0.0 and w == 0.0 for v, w in twists[-10:])            # then stopped
    assert all(m.header.frame_id == 'base_link' for _, m in cmds) and np.all(np.isfinite(twists))
    stale = [s for _, d in diags for s in d.status if s.level == b'\x02' and 'stale state' in s.message]
    assert stale


# -- the closed loop -------------------------------------------------------------------------------
@pytest.mark.slow   # `make test-slow` (CI runs it)
def test_figure_eight_tracked_in_mujoco(tmp_path, record_property):
    """sim_node + planner_node (flatness) + nmpc_node (track, /odom -> /cmd_vel): the 20 s 2 m x 1 m
    figure-eight at <= 0.5 m/s with RMS position error < 5 cm. Costs about 35 s."""
    summary = tmp_path / 'summary.json'
    launch = Process(cli('launch', '--robot', 'diffdrive', '--duration', 26, '--out', tmp_path, '--summary', summary))
    assert launch.wait(120.0) == 0, launch.output
    s = json.loads(summary.read_text())
    e = s['tracking']
    record_property('figure', f'diffdrive figure-eight: position error RMS {100 * e["position_error_rms_m"]:.2f} cm, '
                              f'max {100 * e["position_error_max_m"]:.2f} cm, heading RMS {e["heading_error_rms_rad"]:.3f} '
                              f'rad, max {e["heading_error_max_rad"]:.3f} rad over {e["tracked_s"]:.1f} s; rate '
                              f'{s["rate_hz"]} Hz, solve median {s["solve_time_ms"]["median"]:.2f} ms')
    assert e['tracked_s'] > 19.5 and e['position_error_rms_m'] < 0.05
    assert not s['any_nan_command'] and s['max_abs_u'][0] <= 1.0 + 1e-9
    assert (tmp_path / 'diffdrive_track.png').stat().st_size > 10_000
