"""Every shipped robot closes its loop over DDS: ``nmpc-ros launch`` with the real sim_node, planner_node
and nmpc_node, judged by the success criterion of the robot's own nmpc_ros_launch section (settled and
held, or landed at touchdown), with every command finite and within the actuator limits. The cart-pole
and the diff-drive have theirs in test_nmpc_node.py and test_diffdrive.py. About 25-40 s per robot. The
acrobot also on a mismatched plant with a push (the others' mismatch and push are core tests,
test_robot_control.py). Timing-sensitive: at a load average of ~8 on 2 cores states arrived later than
state_timeout (the safe, zero command: the flyers fall); at ~3-4 all passed."""
import json

import pytest

from rosproc import Process, cli

RUNS = {   # robot: launch duration [s] from the first command (its task, and time to show it held)
    'pendulum': 10,
    'quadrotor': 8,
    'lander': 7,
    'acrobot': 10,   # added by following docs/adding_a_robot.md
}


@pytest.mark.slow   # 15-17 s each: `make test-slow` (CI runs it); make test has the cart-pole's loops
@pytest.mark.parametrize('robot', sorted(RUNS))
def test_robot_closes_the_loop(tmp_path, robot, record_property):
    summary = tmp_path / 'summary.json'
    launch = Process(cli('launch', '--robot', robot, '--duration', RUNS[robot], '--out', tmp_path,
                         '--summary', summary))
    assert launch.wait(240.0) == 0, launch.output
    s = json.loads(summary.read_text())
    record_property('figure', f'{robot} {s["mode"]}: settled {s["settle_time_s"]} s, final error {s["final_error"]}, '
                              f'touchdown {s.get("touchdown")}, plan error {s.get("plan_error")}, fuel {s.get("fuel")}, '
                              f'min {s.get("minimum")}')
    assert s['success'], launch.output
    assert s['within_limits'] and not s['any_nan_command']
    assert (tmp_path / f'{robot}_{s["mode"]}.png').stat().st_size > 10_000
    if robot == 'quadrotor':   # the flip followed closely, never below the planner's floor
        assert s['plan_error']['rms'] < 0.1 and s['minimum']['z'] > 0.15, s
    if robot == 'lander':      # the feedback costs little fuel over the plan's optimum
        assert abs(s['fuel']['closed_loop'] / s['fuel']['plan'] - 1) < 0.1, s['fuel']


@pytest.mark.slow
@pytest.mark.parametrize('scale', [0.9, 1.1])
def test_acrobot_mismatch_and_push(tmp_path, scale, record_property):
    """The acrobot's configured controller over DDS with both links ``scale`` x the model's mass, pushed 6 s
    after its first command (2 N along x on link1 for 0.2 s, while balancing): upright again within 3 s of
    the push, and held."""
    summary = tmp_path / 'summary.json'
    launch = Process(cli('launch', '--robot', 'acrobot', '--duration', 11, '--push', '6:2', '--out', tmp_path,
                         '--summary', summary, *[a for link in ('link1', 'link2')
                                                 for a in ('--set', f'sim_node.body_mass_scale.{link}={scale}')]))
    assert launch.wait(240.0) == 0, launch.output
    s = json.loads(summary.read_text())
    record_property('figure', f'acrobot {s["mode"]}, links x{scale}, pushed at 6 s: settled {s["settle_time_s"]} s, '
                              f'held {s["held_s"]} s, solve {s["solve_time_ms"]} ms')
    assert s['within_limits'] and not s['any_nan_command']
    assert s['settle_time_s'] is not None and 6.0 < s['settle_time_s'] < 9.0 and s['held_s'] >= 2.0, s
