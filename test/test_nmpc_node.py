"""nmpc_node as a real process: the main job's three modes end to end (sim, planner, controller over
DDS, through ``nmpc-ros launch``), and the faults the controller must survive."""
import json

import numpy as np
import pytest
from PIL import Image
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import JointState
from rclpy.qos import DurabilityPolicy, QoSProfile
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from rosproc import CARTPOLE_YAML, Process, cli, node_argv, run

COMMANDS = '/effort_controller/commands'


@pytest.mark.parametrize('mode', ['setpoint', 'track', 'tvlqr'])
def test_closed_loop_swings_up_and_balances(ros, tmp_path, mode, record_property):
    """From hanging rest: |theta - pi| < 0.05 within 5 s of the first command and for >= 3 s after, with
    every command on the topic finite and within |u| <= 20 N."""
    summary, video = tmp_path / 'summary.json', tmp_path / 'run.gif'
    extra = ['--video', video] if mode == 'tvlqr' else []  # the rendering flag, once
    with ros.record(Float64MultiArray, COMMANDS) as commands:
        launch = Process(cli('launch', '--robot', 'cartpole', '--mode', mode, '--duration', 12, '--out', tmp_path,
                             '--summary', summary, '--set', 'nmpc_node.min_subscribers=3', *extra))
        ros.spin_until(lambda: launch.proc.poll() is not None, 120.0)
    assert launch.wait(5.0) == 0, launch.output
    s = json.loads(summary.read_text())
    u = np.array([m.data for _, m in commands])
    record_property('figure', f'{mode}: settled {s["settle_time_s"]} s after the first command, held '
                              f'{s["held_s"]} s, max |u| {np.abs(u).max():.2f} N, solve median '
                              f'{s["solve_time_ms"]["median"]} ms, rate {s["rate_hz"]} Hz')
    assert s['settle_time_s'] is not None and s['settle_time_s'] < 5.0 and s['held_s'] >= 3.0, s
    assert len(u) > 300 and np.all(np.isfinite(u)) and np.max(np.abs(u)) <= 20.0
    assert (tmp_path / f'cartpole_{mode}.png').stat().st_size > 10_000
    if extra:
        gif = Image.open(video)
        play_ms = 0
        for i in range(gif.n_frames):  # identical frames (the pole at rest) are merged: add up their durations
            gif.seek(i)
            play_ms += gif.info['duration']
        assert play_ms == pytest.approx(1000 * s['duration_s'], rel=0.05)


def joint_state(names, position, velocity):
    return JointState(name=names, position=position, velocity=velocity)


def drive(ros, states, seconds, every_state=True):
    """Publish each of ``states`` in turn at 100 Hz for ``seconds``; returns (commands, diagnostics)."""
    pub = ros.publisher(JointState, '/joint_states')
    it = iter(states)
    with ros.record(Float64MultiArray, COMMANDS) as cmds, ros.record(DiagnosticArray, '/diagnostics') as diags:
        ros.spin_for(seconds, every=lambda: (lambda m: m and pub.publish(m))(next(it, None)), period=0.01)
    return [m.data for _, m in cmds], [s for _, d in diags for s in d.status if s.name == 'nmpc_node: control']


@pytest.fixture
def controller(ros, spawn):
    """nmpc_node alone (the test plays the simulator); returns a starter taking extra -p overrides."""
    def start(**params):
        p = spawn(node_argv('nmpc_node', CARTPOLE_YAML, {f'nmpc_node:{k}': v for k, v in params.items()}))
        ros.messages(Float64MultiArray, COMMANDS, 1, timeout=30.0)
        return p
    return start


def good(n):
    return [joint_state(['hinge', 'slider'], [0.0, 0.0], [0.0, 0.0]) for _ in range(n)]  # any joint order


def errors(diags, words):
    return [s for s in diags if s.level == b'\x02' and words in s.message]


def test_stale_state_gives_zero_effort_and_error(ros, controller):
    controller()
    cmds, diags = drive(ros, good(100), 2.5)  # 1 s of states, then silence
    assert errors(diags, 'stale state'), [s.message for s in diags]
    assert np.all(np.isfinite(cmds)) and np.all(np.array(cmds[-20:]) == 0.0)


@pytest.mark.parametrize('bad, words', [
    (joint_state(['slider', 'hinge'], [0.0, float('nan')], [0.0, 0.0]), 'non-finite hinge'),
    (joint_state(['slider'], [0.0], [0.0]), 'joint hinge missing'),
])
def test_bad_states_are_rejected(ros, controller, bad, words):
    proc = controller()
    cmds, diags = drive(ros, [bad] * 200, 2.0)
    assert errors(diags, words), [s.message for s in diags]
    assert np.all(np.array(cmds) == 0.0)
    assert proc.proc.poll() is None and proc.has_output(words)


def test_track_mode_without_a_planner_holds_safe_and_says_why(ros, controller):
    controller(mode='track')
    cmds, diags = drive(ros, good(300), 3.0)
    assert errors(diags, 'planner service /planner_node/plan_trajectory is not available'), \
        [s.message for s in diags]
    assert np.all(np.array(cmds) == 0.0)


def test_bad_parameters_are_refused_at_start_up():
    r = run(node_argv('nmpc_node', CARTPOLE_YAML, {'nmpc_node:rate': -1.0}), timeout=60.0)
    assert r.returncode == 2 and 'rate: must be > 0' in r.stderr + r.stdout
    r = run(node_argv('nmpc_node', CARTPOLE_YAML, {'nmpc_node:wrap_angles': '[elbow]'}), timeout=60.0)
    assert r.returncode == 2 and 'wrap_angles: no state named elbow' in r.stderr + r.stdout


def test_a_malformed_plan_is_rejected_and_the_node_keeps_running(ros, controller):
    proc = controller(mode='track')
    bad = JointTrajectory(joint_names=['slider', 'hinge'], points=[
        JointTrajectoryPoint(positions=[0.0, 0.0], velocities=[0.0, 0.0], effort=[0.0]),
        JointTrajectoryPoint(positions=[0.0, 0.0], velocities=[0.0], effort=[0.0])])
    pub = ros.node.create_publisher(JointTrajectory, '/planner_node/trajectory',
                                    QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    try:
        assert ros.spin_until(lambda: pub.get_subscription_count() > 0, 20.0)
        with ros.record(DiagnosticArray, '/diagnostics') as got:
            pub.publish(bad)
            drive(ros, good(150), 1.5)
    finally:
        ros.node.destroy_publisher(pub)
    diags = [s for _, d in got for s in d.status]
    assert errors(diags, 'rejected plan: trajectory points need 2 positions'), [s.message for s in diags]
    assert proc.proc.poll() is None


def test_launch_refuses_bad_overrides_before_starting_anything(tmp_path):
    r = run(cli('launch', '--robot', 'cartpole', '--set', 'nmpc_node.wrap_angles=[elbow]', '--duration', 5),
            cwd=tmp_path, timeout=60.0)
    assert r.returncode == 2 and 'wrap_angles: no state named elbow' in r.stderr
    assert '[sim_node]' not in r.stdout
