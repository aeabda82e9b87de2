"""nmpc_node as a real process: the main job's three modes end to end (sim, planner, controller over
DDS, through ``nmpc-ros launch``), and the faults the controller must survive."""
import itertools
import json
import os
import re
import signal
import sys
import time

import numpy as np
import pytest
from PIL import Image
from diagnostic_msgs.msg import DiagnosticArray
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from nmpc_ros.nodes.messages import duration_msg, time_msg
from rosproc import CARTPOLE_YAML, Process, cli, node_argv, run

COMMANDS = '/effort_controller/commands'


@pytest.mark.parametrize('mode', ['setpoint'] + [pytest.param(m, marks=pytest.mark.slow) for m in ('track', 'tvlqr')])
# (slow: `make test-slow`, CI runs it; make test has track mode's loop in the planner-query test below)
def test_closed_loop_swings_up_and_balances(ros, tmp_path, mode, record_property):
    """From hanging rest: |theta - pi| < 0.05 within 5 s of the first command and for >= 3 s after, with
    every command on the topic finite and within |u| <= 20 N; the whole final state at the goal (after
    the plan's end too: issue 7.2), and a normal start-up says nothing at ERROR level (7.10). The video
    is rendered without MUJOCO_GL set: the launcher picks EGL when there is no display (7.8)."""
    summary, video = tmp_path / 'summary.json', tmp_path / 'run.gif'
    extra = ['--video', video] if mode == 'tvlqr' else []  # the rendering flag, once
    env = {k: v for k, v in os.environ.items() if k != 'MUJOCO_GL'}
    with ros.record(Float64MultiArray, COMMANDS) as commands:
        launch = Process(cli('launch', '--robot', 'cartpole', '--mode', mode, '--duration', 12, '--out', tmp_path,
                             '--summary', summary, '--set', 'nmpc_node.min_subscribers=3', *extra), env=env)
        ros.spin_until(lambda: launch.proc.poll() is not None, 180.0)
    assert launch.wait(5.0) == 0, launch.output
    assert '[ERROR]' not in launch.output, launch.output
    s = json.loads(summary.read_text())
    assert s['final_state_error_norm'] < 0.05, s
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
    controller(mode='track', startup_grace=0.0)
    cmds, diags = drive(ros, good(300), 3.0)
    assert errors(diags, 'planner service /planner_node/plan_trajectory is not available'), \
        [s.message for s in diags]
    assert np.all(np.array(cmds) == 0.0)


def test_min_subscribers_holds_the_safe_command_and_says_why_in_the_log(ros, controller):
    proc = controller(min_subscribers=2)   # the test's subscription is one
    tipped = [joint_state(['slider', 'hinge'], [0.0, np.pi - 0.3], [0.0, 0.0]) for _ in range(400)]
    cmds, _ = drive(ros, tipped, 1.0)
    assert cmds and np.all(np.array(cmds) == 0.0)
    proc.wait_for_output(r'holding: /effort_controller/commands has 1 of the 2 subscribers it waits for')
    with ros.record(Float64MultiArray, COMMANDS):   # the second
        cmds, _ = drive(ros, tipped, 1.0)
    assert np.max(np.abs(cmds)) > 1.0


def test_bad_parameters_are_refused_at_start_up():
    r = run(node_argv('nmpc_node', CARTPOLE_YAML, {'nmpc_node:rate': -1.0}), timeout=60.0)
    assert r.returncode == 2 and 'rate: must be > 0' in r.stderr + r.stdout
    r = run(node_argv('nmpc_node', CARTPOLE_YAML, {'nmpc_node:wrap_angles': '[elbow]'}), timeout=60.0)
    assert r.returncode == 2 and 'wrap_angles: no state named elbow' in r.stderr + r.stdout
    r = run(node_argv('nmpc_node', CARTPOLE_YAML, {'nmpc_node:solver': 'ipopt',
                                                   'nmpc_node:solver_options.ipopt.ipopt.max_itr': 5}), timeout=60.0)
    assert r.returncode == 2 and 'solver_options.ipopt: No such IPOPT option: max_itr' in r.stderr + r.stdout
    assert 'Traceback' not in r.stderr + r.stdout, r.stderr + r.stdout
    r = run(node_argv('nmpc_node', CARTPOLE_YAML, {'nmpc_node:solver': 'fatrop', 'nmpc_node:solver_options.fatrop.jit': 'false',
                                                   'nmpc_node:solver_options.fatrop.fatrop.max_itr': 5}), timeout=60.0)
    assert r.returncode == 2 and 'solver_options.fatrop: Fatrop option not supported: max_itr' in r.stderr + r.stdout
    assert 'Traceback' not in r.stderr + r.stdout, r.stderr + r.stdout


def test_a_malformed_plan_is_rejected_and_the_node_keeps_running(ros, controller):
    proc = controller(mode='track')
    bad = JointTrajectory(joint_names=['slider', 'hinge'], points=[
        JointTrajectoryPoint(positions=[0.0, 0.0], velocities=[0.0, 0.0], effort=[0.0]),
        JointTrajectoryPoint(positions=[0.0, 0.0], velocities=[0.0], effort=[0.0])])
    pub = ros.node.create_publisher(JointTrajectory, '/nmpc_node/plan', 10)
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
    # a setpoint message outside setpoint mode is refused with the reason too (no one listened before)
    ros.publisher(JointState, '/nmpc_node/setpoint').publish(joint_state(['slider', 'hinge'], [0.5, np.pi], [0.0, 0.0]))
    proc.wait_for_output(r'rejected setpoint: .*the setpoint is used in setpoint mode only \(this controller runs '
                         r'track\)', timeout=10.0)


@pytest.mark.parametrize('sim_time', [False, True])
def test_the_loop_keeps_commanding_while_a_plans_gains_are_built(ros, controller, sim_time):
    """tvlqr mode handed a 10 s plan on ~/plan (hanging rest: its TVLQR gains take about a second to build):
    the states are stepped meanwhile, no gap between commands reaches the state timeout (0.2 s) and nothing
    reports a stale state or a stalled loop; then the plan is followed. (A fresh-clone CI saw the loop stall
    for 0.28 s on a 2 s plan's gains, built under the loop's lock, with both ERRORs.) With sim time, as
    beside the simulator, /clock goes on meanwhile too: the gains are not built on the executor's thread,
    which advances the node's clock (built there, the clock stood still and, once it caught up, the states
    looked 0.3-0.5 s old: a stale-state ERROR at each plan's arrival in the launch's tvlqr mode)."""
    proc = controller(mode='tvlqr', startup_grace=0.0, **({'use_sim_time': 'true'} if sim_time else {}))
    states, count = ros.publisher(JointState, '/joint_states', timeout=30.0), itertools.count()
    clock = ros.publisher(Clock, '/clock') if sim_time else None

    def rest():   # stamped 10 ms apart, as a simulator's (unstamped states are stepped by the timer only)
        msg = joint_state(['slider', 'hinge'], [0.0, 0.0], [0.0, 0.0])
        msg.header.stamp = time_msg(0.01 * next(count))
        if clock:
            clock.publish(Clock(clock=msg.header.stamp))
        states.publish(msg)
    plan = JointTrajectory(joint_names=['slider', 'hinge'])
    for k in range(1001):
        plan.points.append(JointTrajectoryPoint(positions=[0.0, 0.0], velocities=[0.0, 0.0], effort=[0.0],
                                                time_from_start=duration_msg(0.01 * k)))   # 10 ms apart
    plans = ros.publisher(JointTrajectory, '/nmpc_node/plan', timeout=30.0)
    ros.spin_for(1.0, every=rest, period=0.01)
    with ros.record(Float64MultiArray, COMMANDS) as cmds, ros.record(DiagnosticArray, '/diagnostics') as got:
        plans.publish(plan)
        ros.spin_until(lambda: proc.has_output('following a plan of 1001 points'), 30.0,
                       every=rest, period=0.01)
        ros.spin_for(0.5, every=rest, period=0.01)
    assert proc.has_output('following a plan of 1001 points'), proc.output
    gaps = np.diff([t for t, _ in cmds])
    messages = [st.message for _, d in got for st in d.status if st.level == b'\x02']
    print(f'\n{len(cmds)} commands, largest gap {1e3 * gaps.max():.0f} ms')
    assert len(cmds) > 20 and gaps.max() < 0.2, (len(cmds), gaps.max())   # (50 Hz over the build and 0.5 s)
    assert not [m for m in messages if 'stale state' in m or 'stalled' in m], messages


def test_with_sim_time_the_clock_follows_clock_and_use_sim_time_is_fixed(ros, spawn):
    """With use_sim_time the node's clock follows /clock (served by a thread of its own, not by the executor):
    /diagnostics is stamped in the time the test publishes, which starts at 100 s. Switching use_sim_time
    while the node runs is refused with the reason, and the node stays on sim time."""
    spawn(node_argv('nmpc_node', CARTPOLE_YAML, {'nmpc_node:use_sim_time': 'true', 'nmpc_node:solver': 'rti_split'}))
    states, count = ros.publisher(JointState, '/joint_states', timeout=30.0), itertools.count()
    clock = ros.publisher(Clock, '/clock', timeout=30.0)

    def tick():   # a simulator's 10 ms tick from t = 100 s: its clock, then its state
        stamp = time_msg(100.0 + 0.01 * next(count))
        clock.publish(Clock(clock=stamp))
        msg = joint_state(['slider', 'hinge'], [0.0, np.pi], [0.0, 0.0])
        msg.header.stamp = stamp
        states.publish(msg)

    def stamps(diags):
        return [d.header.stamp.sec + 1e-9 * d.header.stamp.nanosec for _, d in diags]
    with ros.record(Float64MultiArray, COMMANDS) as cmds:
        ros.spin_until(lambda: len(cmds) > 10, 60.0, every=tick, period=0.01)
    with ros.record(DiagnosticArray, '/diagnostics') as before:
        ros.spin_for(1.5, every=tick, period=0.01)
    refused = set_parameter(ros, 'use_sim_time', False)
    assert not refused.successful and 'use_sim_time is read-only while nmpc_node runs' in refused.reason, refused
    with ros.record(DiagnosticArray, '/diagnostics') as after:
        ros.spin_for(1.5, every=tick, period=0.01)
    now = 100.0 + 0.01 * next(count)
    for got in (stamps(before), stamps(after)):
        assert got and all(100.0 < t <= now for t in got), (got, now)


def test_launch_refuses_bad_overrides_before_starting_anything(tmp_path):
    r = run(cli('launch', '--robot', 'cartpole', '--set', 'nmpc_node.wrap_angles=[elbow]', '--duration', 5),
            cwd=tmp_path, timeout=60.0)
    assert r.returncode == 2 and 'wrap_angles: no state named elbow' in r.stderr
    assert '[sim_node]' not in r.stdout


def upright_near(msg, x_goal, tol=0.05):
    x = dict(zip(msg.name, msg.position))
    v = dict(zip(msg.name, msg.velocity))
    return (abs(x['slider'] - x_goal) < tol and abs((x['hinge'] - np.pi + np.pi) % (2 * np.pi) - np.pi) < tol
            and abs(v['slider']) < 0.1 and abs(v['hinge']) < 0.1)


def test_a_planner_query_never_moves_the_robot(ros, tmp_path):
    """Issue 7.1: while track mode balances the cart at its goal, asking the planner for a plan is only
    a question (the cart stays put); a plan handed to the controller that starts elsewhere is refused with
    the reason (exit 1), and one planned from where the robot is (--execute's default) is followed."""
    summary = tmp_path / 'summary.json'
    launch = Process(cli('launch', '--robot', 'cartpole', '--mode', 'track', '--duration', 120, '--out', tmp_path,
                         '--summary', summary))
    try:
        ros.messages(JointState, '/joint_states', 1, timeout=180.0, where=lambda m: upright_near(m, 1.0))
        def cli_run(*args):  # the test keeps spinning meanwhile: every command is recorded
            p = Process(cli('plan', '--robot', 'cartpole', '--service', '--wait', 30, *args))
            ros.spin_until(lambda: p.proc.poll() is not None, 120.0)
            return p.wait(5.0), p.output
        with ros.record(Float64MultiArray, COMMANDS) as commands:
            asked = cli_run()
            far = cli_run('--execute', '--start', 0, 0, 0, 0)
            here = cli_run('--execute')
            ros.spin_for(3.0)
        assert asked[0] == 0 and 'hermite_simpson' in asked[1], asked
        assert far[0] == 1 and 'rejected plan: it starts' in far[1], far
        assert here[0] == 0 and '/nmpc_node: following a plan' in here[1], here
        u = np.array([m.data for _, m in commands])
        assert len(u) > 100 and np.max(np.abs(u)) < 2.0, np.max(np.abs(u))
        assert ros.messages(JointState, '/joint_states', 1, timeout=5.0, where=lambda m: upright_near(m, 1.0))
    finally:
        assert launch.interrupt(timeout=60.0) == 0, launch.output  # Ctrl-C: the run ends with its summary
    s = json.loads(summary.read_text())
    assert s['final_state_error_norm'] < 0.05, s


@pytest.mark.slow   # `make test-slow` (CI runs it)
def test_the_summary_judges_a_run_against_the_setpoint_set_live(ros, tmp_path):
    """Setpoint mode: once the pole is up, the setpoint moves the cart 0.5 m (ros2 param set). The launch's
    summary judges the run against that setpoint, from when it was set, and says so (it judged the
    configured one: a whole-state error of 0.5), on the cart's position as well as the pole's angle."""
    summary = tmp_path / 'summary.json'
    launch = Process(cli('launch', '--robot', 'cartpole', '--mode', 'setpoint', '--duration', 20, '--out', tmp_path,
                         '--summary', summary))
    ros.messages(JointState, '/joint_states', 1, timeout=180.0, where=lambda m: upright_near(m, 0.0))
    assert set_parameter(ros, 'setpoint', [0.5, np.pi, 0.0, 0.0]).successful
    ros.spin_until(lambda: launch.proc.poll() is not None, 60.0)
    assert launch.wait(5.0) == 0, launch.output
    s = json.loads(summary.read_text())
    assert s['goal'] == pytest.approx([0.5, np.pi, 0.0, 0.0]) and len(s['setpoint_changes']) == 1, s
    changed = s['setpoint_changes'][0]['time_s']
    assert s['judged_from_s'] == changed and changed > s['control_start_s'], s
    assert s['success'] and s['final_state_error_norm'] < 0.05, s
    assert 'after the setpoint set live at' in launch.output, launch.output
    assert s['watched'] == {'hinge': 0.05, 'slider': pytest.approx(0.025)}, s   # the cart it moved, too
    assert "slider: 5% of the live setpoint's step" in launch.output, launch.output


def set_parameter(ros, name, value):
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter
    res = ros.call(SetParameters, '/nmpc_node/set_parameters',
                   SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()]))
    return res.results[0]


def horizon_end(ros, states):
    """The slider position at the end of the controller's next predicted horizon, while ``states`` play."""
    pub = ros.publisher(JointState, '/joint_states')
    it = iter(states)
    with ros.record(JointTrajectory, '/nmpc_node/predicted_trajectory') as got:
        ros.spin_until(lambda: len(got) > 20, 10.0, every=lambda: pub.publish(next(it)), period=0.01)
    return got[-1][1].points[-1].positions[0]


def horizon_stamps(ros, seconds: float) -> list:
    """Publish states stamped 10 ms apart (from now) at 100 Hz for ``seconds``; the stamps [s] of the predicted
    horizons that came, in arrival order (a horizon is stamped with the state it was computed from)."""
    pub, t0, count = ros.publisher(JointState, '/joint_states'), time.time(), itertools.count()

    def publish():
        msg = joint_state(['slider', 'hinge'], [0.0, np.pi - 0.1], [0.0, 0.0])
        stamp = t0 + 0.01 * next(count)
        msg.header.stamp.sec, msg.header.stamp.nanosec = int(stamp), int(round(stamp % 1 * 1e9)) % 1000000000
        pub.publish(msg)
    with ros.record(JointTrajectory, '/nmpc_node/predicted_trajectory') as got:
        ros.spin_for(seconds, every=publish, period=0.01)
    return [m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for _, m in got]


def test_the_loop_steps_at_its_rate_on_a_grid_of_the_states_time(ros, controller):
    """rate 60 Hz on states stamped 10 ms apart: a step is due a period after the last one's due time, so 6 of
    every 10 states are stepped (60 Hz); stepping only a whole period after the last step's state would step
    every second one (50 Hz), as it did: a simulator in 2 ms ticks at 200 Hz (states 4 and 6 ms apart) was
    stepped at 100 Hz."""
    controller(rate=60.0, solver='rti_split')
    with ros.record(DiagnosticArray, '/diagnostics') as diags:
        stamps = np.unique(horizon_stamps(ros, 4.0))
    assert not [s for _, d in diags for s in d.status if s.name == 'nmpc_node: rate']  # (below the states' rate)
    stamps = stamps[stamps > stamps[0] + 1.0]  # after a second of warm-up
    rate = (len(stamps) - 1) / (stamps[-1] - stamps[0])
    assert 55.0 < rate < 61.0, rate
    # every step on the first state that was due, 10 or 20 ms apart, but for a late step under load (one 40 ms gap
    # in 1 of 7 runs and in a fresh-clone CI run on a slow machine: a state skipped, not a slower grid)
    late = np.diff(stamps) >= 0.0205
    assert late.sum() <= 2, np.diff(stamps)[late]


def test_a_rate_above_the_states_rate_steps_each_state_once(ros, controller):
    """rate 200 Hz on states 10 ms apart: each state is stepped once (100 Hz); the no-state timer does not step
    a state again before the next one comes (it did: 236 steps on 187 states here, and `nmpc-ros launch` at rate
    200 on the sim's 100 Hz reported 139 Hz). Only a gap of 30 ms in this test's publishing lets it."""
    controller(rate=200.0, solver='rti_split')
    with ros.record(DiagnosticArray, '/diagnostics') as diags:
        stamps = horizon_stamps(ros, 3.0)[50:]  # after the warm-up
    again = len(stamps) - len(set(stamps))  # (a state stepped again: the timer's, when none came for 30 ms)
    assert len(stamps) > 100 and again <= 0.03 * len(stamps), again
    # nothing silently ignored: the rate asked for is not the one run, and /diagnostics says so
    warned = [s.message for _, d in diags for s in d.status if s.name == 'nmpc_node: rate' and s.level == b'\x01']
    assert warned and 'rate 200 Hz is above the rate of the states on /joint_states (100 Hz)' in warned[-1], warned


@pytest.mark.parametrize('solver', ['rti_split', 'fatrop'])
def test_live_parameters_take_effect_or_are_refused_with_a_reason(ros, controller, solver):
    """Issue 8.4: setpoint and weights change while running (no recompile); everything else is refused.
    fatrop's iteration limit is live with fatrop; with rti_split (one iteration a step) it is refused. A
    setpoint message without velocities is one at rest; warnings of different kinds within a second are all said,
    one kind (whatever its numbers) once a second."""
    proc = controller(solver=solver)
    upright = [joint_state(['slider', 'hinge'], [0.0, np.pi], [0.0, 0.0]) for _ in range(2000)]
    assert abs(horizon_end(ros, upright)) < 0.05
    assert set_parameter(ros, 'setpoint', [0.5, np.pi, 0.0, 0.0]).successful
    assert horizon_end(ros, upright) == pytest.approx(0.5, abs=0.1)
    assert set_parameter(ros, 'R', [0.5]).successful
    # a parameter whose default is [] is declared too (ros2 param list shows it), and [] sets it back
    assert ros.parameters('nmpc_node', ['fuel']) == {'fuel': []}
    assert set_parameter(ros, 'fuel', [0.1]).successful and set_parameter(ros, 'fuel', []).successful
    assert set_parameter(ros, 'R', []).successful   # (R from the robot's file: [] = zeros too)
    assert set_parameter(ros, 'R', [0.5]).successful
    refused = set_parameter(ros, 'rate', 10.0)
    assert not refused.successful and 'rate is read-only' in refused.reason and 'setpoint' in refused.reason
    wrong = set_parameter(ros, 'Q', [1.0])
    assert not wrong.successful and 'needs 4 values' in wrong.reason
    max_iter = set_parameter(ros, 'solver_options.fatrop.fatrop.max_iter', 30)
    assert max_iter.successful == (solver == 'fatrop'), max_iter.reason
    assert solver == 'fatrop' or 'read-only' in max_iter.reason
    tol = set_parameter(ros, 'solver_options.fatrop.fatrop.tol', 1e-3)
    assert not tol.successful and 'read-only' in tol.reason
    setpoint = JointState(name=['hinge', 'slider'], position=[np.pi, -0.4], velocity=[0.0, 0.0])
    ros.publisher(JointState, '/nmpc_node/setpoint').publish(setpoint)
    assert horizon_end(ros, upright) == pytest.approx(-0.4, abs=0.1)
    extra = JointState(name=['hinge', 'slider', 'slidr'], position=[np.pi, 0.3, 0.0], velocity=[0.0] * 3)
    ros.publisher(JointState, '/nmpc_node/setpoint').publish(extra)   # taken, the extra joint named
    assert horizon_end(ros, upright) == pytest.approx(0.3, abs=0.1)
    proc.wait_for_output(r'setpoint: joint slidr ignored: cartpole has slider, hinge')
    setpoints = ros.publisher(JointState, '/nmpc_node/setpoint')
    setpoints.publish(JointState(name=['slider', 'hinge'], position=[0.2, np.pi]))   # no velocities: at rest
    assert horizon_end(ros, upright) == pytest.approx(0.2, abs=0.1)
    proc.wait_for_output(r'new setpoint \[0\.2, 3\.141593, 0\.0, 0\.0\]')
    assert set_parameter(ros, 'setpoint', [0.2, np.pi, 0.0, 0.0]).successful
    proc.wait_for_output(r'setpoint already in effect \[0\.2, 3\.141593, 0\.0, 0\.0\]')
    bad = [(['slider'], [0.0]), (['slider', 'hinge'], [5.0, np.pi]), (['slider', 'hinge'], [-3.0, np.pi]),
           (['slider', 'slider', 'hinge'], [0.1, 0.2, np.pi]), (['slider', 'hinge'], [0.1, np.pi, 7.0]),
           (['slider', 'hinge', 'elbow'], [0.1, np.pi, 0.0]), (['slider', 'hinge', 'wrist'], [0.1, np.pi, 0.0])]
    since = len(proc.output)
    for names, positions in bad:   # (all within a second)
        setpoints.publish(JointState(name=names, position=positions))
    for said in (r'rejected setpoint: joint hinge missing', r'joint slider given more than once',
                 r'2 names but 3 positions and 0 velocities', r'setpoint: joint elbow ignored',
                 r'setpoint: joint wrist ignored', r'rejected setpoint: outside the state bounds .*: slider 5 not in'):
        proc.wait_for_output(said, since=since)   # every kind said at once
    proc.wait_for_output(r'new setpoint \[0\.1, 3\.141593', since=since)   # (the extra joints' setpoint taken)
    # the same kind again within the second, whatever its numbers (a stream of setpoints just out of bounds)
    assert 'slider -3 not in' not in proc.output[since:], proc.output[since:]


@pytest.mark.slow   # `make test-slow` (CI runs it)
def test_setpoint_swing_up_holds_under_cpu_load(ros, spawn, tmp_path, record_property):
    """Issue 7.4: with one of the two cores kept busy, the setpoint swing-up still settles within 5 s,
    keeps the cart within its bound |x| <= 2 m, swings the same way as without load (up through +pi:
    the cold start's guess decides it, not timing), and starts without a stale-state error."""
    burner = spawn([sys.executable, '-c', 'while True: pass'])
    summary = tmp_path / 'summary.json'
    with ros.record(JointState, '/joint_states') as states:
        launch = Process(cli('launch', '--robot', 'cartpole', '--mode', 'setpoint', '--duration', 10,
                             '--out', tmp_path, '--summary', summary))
        ros.spin_until(lambda: launch.proc.poll() is not None, 180.0)
    burner.stop()
    assert launch.wait(5.0) == 0, launch.output
    s = json.loads(summary.read_text())
    x = np.array([dict(zip(m.name, m.position))['slider'] for _, m in states])
    hinge = np.array([dict(zip(m.name, m.position))['hinge'] for _, m in states])
    record_property('figure', f'setpoint under CPU load: settled {s["settle_time_s"]} s, max |x| '
                              f'{np.abs(x).max():.3f} m, deadline misses {s["deadline_misses"]}, final hinge '
                              f'{hinge[-1]:.3f} rad')
    assert s['settle_time_s'] is not None and s['settle_time_s'] < 5.0 and s['held_s'] >= 3.0, s
    assert np.abs(x).max() <= 2.05 and hinge[-1] == pytest.approx(np.pi, abs=0.05)
    assert '[ERROR]' not in launch.output, launch.output


@pytest.mark.slow   # (a compile: ~30 s)
def test_launch_waits_for_a_controller_that_is_still_compiling(ros, tmp_path):
    """Issue 7.5: a new problem (an empty solver cache) is compiled with progress on the output, and
    --duration counts from the first command, so the run is not cut short while the solver compiles."""
    summary = tmp_path / 'summary.json'
    env = dict(os.environ, NMPC_ROS_CACHE=str(tmp_path / 'cache'))
    launch = Process(cli('launch', '--robot', 'cartpole', '--duration', 3, '--out', tmp_path, '--summary', summary,
                         '--set', 'nmpc_node.horizon_steps=12', '--set', 'nmpc_node.solver=fatrop'),
                     env=env)  # fatrop: a compile of ~20 s
    ros.spin_until(lambda: launch.proc.poll() is not None, 300.0)
    assert launch.wait(5.0) == 0, launch.output
    assert '[nmpc_ros] compiling multiple_shooting_fatrop' in launch.output and 'compiled' in launch.output
    s = json.loads(summary.read_text())
    assert s['duration_s'] > 2.5 and s['solve_time_ms']['steps'] > 100, s
    assert not list((tmp_path / 'cache').glob('*.build-*'))


def lifecycle(ros, transition=None):
    """The node's lifecycle state label, after ``transition`` (a lifecycle_msgs Transition id) if given."""
    from lifecycle_msgs.msg import Transition
    from lifecycle_msgs.srv import ChangeState, GetState
    if transition is not None:
        res = ros.call(ChangeState, '/nmpc_node/change_state',
                       ChangeState.Request(transition=Transition(id=transition)), timeout=120.0)
        assert res.success
    return ros.call(GetState, '/nmpc_node/get_state', timeout=30.0, resend=1.0).current_state.label


def test_a_launch_beside_another_controller_of_the_same_name_stops_and_says_so(ros, spawn, tmp_path):
    """A second launch in one ROS domain (e.g. make run twice) meets the first one's active /nmpc_node: it
    does not drive that node's lifecycle, and it names the clash instead of 'refused to configure'."""
    other = spawn(node_argv('nmpc_node', CARTPOLE_YAML))
    ros.messages(Float64MultiArray, COMMANDS, 1, timeout=30.0)
    r = run(cli('launch', '--robot', 'cartpole', '--duration', 2, '--out', tmp_path), timeout=120.0)
    assert r.returncode == 1 and re.search(r'/nmpc_node is active before this launch configured it: another node of '
                                           r'that name runs in ROS domain \d+', r.stderr), r.stderr
    assert 'refused to configure' not in r.stderr and other.proc.poll() is None


def test_nmpc_node_is_a_lifecycle_node(ros, spawn):
    """Issue 8: with autostart false it waits unconfigured (publishing nothing), answers a transition
    invalid from there (by id) success: false, commands the safe value while inactive, commands once
    active, and the safe value again after deactivate."""
    from lifecycle_msgs.msg import Transition
    from lifecycle_msgs.srv import ChangeState
    spawn(node_argv('nmpc_node', CARTPOLE_YAML, {'nmpc_node:autostart': 'false'}))
    assert ros.spin_until(lambda: ros.node.count_publishers(COMMANDS) == 0 and
                          lifecycle(ros) == 'unconfigured', 30.0)
    invalid = ChangeState.Request(transition=Transition(id=Transition.TRANSITION_ACTIVATE))
    assert not ros.call(ChangeState, '/nmpc_node/change_state', invalid, timeout=30.0).success
    assert lifecycle(ros) == 'unconfigured'
    tipped = [joint_state(['slider', 'hinge'], [0.0, np.pi - 0.3], [0.0, 0.0]) for _ in range(400)]
    assert lifecycle(ros, Transition.TRANSITION_CONFIGURE) == 'inactive'
    cmds, _ = drive(ros, tipped, 1.0)
    assert cmds and np.all(np.array(cmds) == 0.0)
    assert lifecycle(ros, Transition.TRANSITION_ACTIVATE) == 'active'
    cmds, _ = drive(ros, tipped, 1.0)
    assert np.max(np.abs(cmds)) > 1.0
    assert lifecycle(ros, Transition.TRANSITION_DEACTIVATE) == 'inactive'
    cmds, _ = drive(ros, tipped, 1.0)
    assert np.all(np.array(cmds[-20:]) == 0.0)


def test_a_signal_during_a_lifecycle_configure_stops_the_node_cleanly_once_configured(ros, spawn):
    """Ctrl-C while configure builds the controller (rti_split: over a second, from the cache) is not a stuck
    callback: the node finishes configuring, then stops in order with exit code 0 (a fresh-clone CI saw the
    runner cut it short, exit code 1, and close() fail on the half-made node)."""
    from lifecycle_msgs.msg import Transition
    from lifecycle_msgs.srv import ChangeState
    nmpc = spawn(node_argv('nmpc_node', CARTPOLE_YAML, {'nmpc_node:autostart': 'false',
                                                        'nmpc_node:solver': 'rti_split'}))
    assert ros.spin_until(lambda: lifecycle(ros) == 'unconfigured', 30.0)
    client = ros.node.create_client(ChangeState, '/nmpc_node/change_state')
    assert ros.spin_until(client.service_is_ready, 10.0)
    client.call_async(ChangeState.Request(transition=Transition(id=Transition.TRANSITION_CONFIGURE)))
    ros.spin_for(0.3)
    assert not nmpc.has_output('mode at'), nmpc.output  # still configuring
    started = time.monotonic()
    nmpc.proc.send_signal(signal.SIGINT)   # spinning meanwhile: the configure's response reaches the client (else
    ros.spin_until(lambda: nmpc.proc.poll() is not None, 60.0)   # rclpy: 'failed to send response (timeout)')
    code = nmpc.wait(5.0)
    print(f'\nexit code {code} {time.monotonic() - started:.2f} s after SIGINT')
    assert code == 0, nmpc.output
    assert nmpc.has_output('mode at'), nmpc.output  # configured, then stopped
    # (the node's own failures; rclpy may warn that the configure's response, sent as the node stops, 'failed
    # to send response (timeout)': a fresh-clone CI saw it twice, the test spinning or not)
    assert 'configure failed' not in nmpc.output and 'close failed' not in nmpc.output, nmpc.output
    assert 'Traceback' not in nmpc.output, nmpc.output


def test_a_setpoint_warnings_kind_is_its_text_without_its_numbers():
    """The throttle's key (nmpc_node._warn_setpoint): numbers go, names with digits in them stay."""
    from nmpc_ros.nodes.nmpc_node import NUMBER
    assert NUMBER.sub('#', 'slider 2.01 not in [-2, 2.5e+00], nan, inf') == 'slider # not in [#, #], #, #'
    assert NUMBER.sub('#', 'joint link1 missing (got link2); non-finite x') == 'joint link1 missing (got link2); non-finite x'
