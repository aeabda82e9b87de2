"""Each robot's configured controller in the core (no ROS) on a mismatched plant (its mass 10-15 % off the
model's, sim_node's body_mass_scale) and after a push, judged by the robot's own nmpc_ros_launch criterion
(closed_loop.summarize / touchdown, as the launcher does). The cart-pole's are in test_control.py."""
import numpy as np
import pytest

from cases import planner_for, sim_loop
from nmpc_ros import config, problems
from nmpc_ros.closed_loop import control_integral, summarize, touchdown
from nmpc_ros.control import settings
from nmpc_ros.control.supervisor import ControlLoop


def criterion(robot) -> dict:
    return config.node_values(config.robot_file(robot), 'nmpc_ros_launch')


def run(robot, seconds, mode=None, mass=None, push=None):
    """The robot's controller (its configured mode, or ``mode``) closed around the MuJoCo plant; the plan
    modes follow the planner's configured plan. Returns (t, x, u, goal, loop)."""
    p = settings.configured(robot, **({'mode': mode} if mode else {}))
    loop = ControlLoop(problems.model_of(p), p)
    plan = None
    if loop.needs_plan:
        planned = planner_for(robot).plan(horizon=p['plan_horizon'] or None, dense_samples=201)
        assert planned.success, planned.message
        plan, goal = planned.dense, planned.dense[1][-1]
    else:
        goal = loop.setpoint.x_ref
    t, x, u = sim_loop(robot, loop, seconds, mass, plan, push, allow_errors=True)
    assert np.all(np.isfinite(u)) and np.all((u >= loop.u_lb - 1e-9) & (u <= loop.u_ub + 1e-9))
    return t, x, u, goal, loop


def settled(robot, t, x, u, goal, loop) -> dict:
    c, names = criterion(robot), loop.model.state_names
    s = summarize(t, x, t, u, goal, [names.index(n) for n in c['watch']], c['tolerance'], loop.angles)
    s['success'] = s['settle_time_s'] is not None and s['settle_time_s'] <= c['settle_within'] and \
        s['held_s'] >= c['hold']
    return s


def landed(t, x, u, goal, loop) -> dict:
    c, names = criterion('lander'), loop.model.state_names
    return touchdown(t, x, goal, names.index(c['touchdown']), c['touchdown_height'],
                     [names.index(n) for n in c['watch']], c['tolerance'], 0.0, loop.angles)


@pytest.mark.parametrize('robot, mode, mass, seconds', [
    ('pendulum', 'setpoint', {'pole': 0.85}, 8.0),   # NMPC swing-up; a 15 % heavier pole defeats it (README)
    ('pendulum', 'tvlqr', {'pole': 1.15}, 8.0),
    pytest.param('quadrotor', 'track', {'body': 1.15}, 5.0, marks=pytest.mark.slow),   # (~25 s each: make test-slow)
    ('quadrotor', 'tvlqr', {'body': 1.15}, 5.0),      # 15 % lighter: a 25 Hz limit cycle in pitch (README)
    pytest.param('acrobot', 'track', {'link1': 1.1, 'link2': 1.1}, 8.0, marks=pytest.mark.slow),  # its tvlqr loses
    ('acrobot', 'track', {'link1': 0.9, 'link2': 0.9}, 8.0),          # the swing on 0.9x, 0.85x
    ('acrobot', 'track', {'link1': 0.85, 'link2': 0.85}, 8.0),
])
def test_mismatched_plant_still_settles(robot, mode, mass, seconds, record_property):
    t, x, u, goal, loop = run(robot, seconds, mode, mass)
    s = settled(robot, t, x, u, goal, loop)
    record_property('figure', f'{robot} {mode}, mass x{mass}: settled {s["settle_time_s"]} s, '
                              f'final error {np.round(s["final_error"], 4).tolist()}')
    assert s['success'], s


@pytest.mark.parametrize('mode, scale', [('tvlqr', 0.9), ('tvlqr', 1.1), ('track', 0.9)])
def test_mismatched_lander_still_lands(mode, scale, record_property):
    """10 % off either way (heavier needs the thrust margin the plan leaves: control_upper 2.7 of 3 N). NMPC
    tracking lands a 10 % heavier lander too, but 0.107 rad from upright (tolerance 0.1): it reaches the pad
    earlier than the plan, in the middle of the plan's last attitude correction."""
    t, x, u, goal, loop = run('lander', 7.0, mode, {'body': scale})
    td = landed(t, x, u, goal, loop)
    record_property('figure', f'lander {mode}, body x{scale}: touchdown {td}')
    assert td and td['landed'], td


@pytest.mark.parametrize('robot, push, seconds', [
    ('pendulum', (5.0, 'pole', [8.0, 0, 0]), 10.0),        # balancing upright: 8 N on the bob for 0.1 s
    ('quadrotor', (3.0, 'body', [3.0, 0, 0]), 6.0),        # hovering at the goal: 3 N sideways for 0.1 s
    ('acrobot', (5.0, 'link2', [3.0, 0, 0]), 10.0),        # balancing upright: 3 N on the second link
])
def test_push_is_rejected(robot, push, seconds):
    t, x, u, goal, loop = run(robot, seconds, push=push)
    after = t > push[0]
    err = np.abs(x[after][:, 0] - goal[0])
    assert np.max((err + np.pi) % (2 * np.pi) - np.pi if robot == 'pendulum' else err) > 0.05  # it did move
    s = settled(robot, t, x, u, goal, loop)
    assert s['settle_time_s'] is not None and s['held_s'] >= 1.5, s


@pytest.mark.parametrize('mass', [None, {'body': 0.9}])   # the 10 % heavier one pushed does not (README)
def test_lander_pushed_during_descent_still_lands(mass, record_property):
    t, x, u, goal, loop = run('lander', 7.0, mass=mass, push=(1.5, 'body', [1.0, 0, 0]))   # 1 N sideways, 0.1 s
    td = landed(t, x, u, goal, loop)
    record_property('figure', f'lander tvlqr, mass x{mass}, pushed 1 N at 1.5 s: touchdown {td}')
    assert td and td['landed'], td


def test_touchdown_and_fuel_figures_against_hand_values():
    """A body falling at 1 m/s from z = 10 m while its engine holds 2 N: it comes within 0.5 m of the ground
    at t = 9.5 s; ∫ 2 N dt from the first command (t = 1 s) to then is 17 N s."""
    t = np.arange(0.0, 12.0, 0.01)
    x = np.stack([0.1 * np.ones_like(t), 10.0 - t, np.zeros_like(t), np.zeros_like(t), -np.ones_like(t),
                  np.zeros_like(t)], axis=1)
    td = touchdown(t, x, np.zeros(6), 1, 0.5, [0, 4], [0.2, 0.5], 1.0)
    assert td['time_s'] == pytest.approx(8.5) and td['error'] == pytest.approx([0.1, 1.0]) and not td['landed']
    u = np.stack([2.0 * np.ones_like(t), np.zeros_like(t)], axis=1)
    assert control_integral(t, u, [1.0, 0.0], 1.0, 1.0 + td['time_s']) == pytest.approx(17.0)
    assert touchdown(t, x + [0, 20, 0, 0, 0, 0], np.zeros(6), 1, 0.5, [0], [0.2], 0.0) is None


def test_settling_after_a_goal_change_counts_from_the_change():
    """A setpoint set live at 4 s: the run is judged against it from then on (hand values)."""
    t = np.arange(0.0, 10.0, 0.5)
    x = np.where(t < 6.0, 0.0, 1.0)[:, None]   # at 0 until 6 s, then at the new goal 1
    u = np.where(t >= 1.0, 1.0, 0.0)[:, None]  # control from 1 s on
    before = summarize(t, x, t, u, np.array([0.0]), [0], [0.1])
    assert before['settle_time_s'] is None and before['judged_from_s'] == 1.0
    after = summarize(t, x, t, u, np.array([1.0]), [0], [0.1], since=4.0)
    assert after['judged_from_s'] == 4.0 and after['settle_time_s'] == pytest.approx(2.0)
    assert after['held_s'] == pytest.approx(3.5) and after['final_error'] == [0.0]
    assert summarize(t, x, t, u, np.array([1.0]), [0], [0.1], since=0.5)['judged_from_s'] == 1.0


def test_the_summary_says_from_when_it_judged_a_live_setpoint():
    """nmpc-ros launch's summary line: the settle time counts from the last live setpoint, or from the first
    command when the setpoint was set before it."""
    from types import SimpleNamespace
    from nmpc_ros.cli.launch import format_summary
    t = np.arange(0.0, 10.0, 0.5)
    x, u = np.where(t < 6.0, 0.0, 1.0)[:, None], np.where(t >= 1.0, 1.0, 0.0)[:, None]
    sec, model = {'watch': ['x'], 'tolerance': [0.1], 'touchdown': ''}, SimpleNamespace(u_min=[-1.0], u_max=[1.0])
    extra = dict(robot='toy', mode='setpoint', solve_time_ms={'median': None}, rate_hz=50.0, deadline_misses=0,
                 plot='toy.png', success=True, watched={'x': 0.1})
    changes = [{'time_s': 3.0, 'setpoint': [2.0]}, {'time_s': 4.0, 'setpoint': [1.0]}]
    late = dict(summarize(t, x, t, u, np.array([1.0]), [0], [0.1], since=4.0), **extra, setpoint_changes=changes)
    assert '2.00 s after the setpoint set live at 4.00 s of sim time (the last of 2 changes)' in \
        format_summary(late, sec, model)
    early = dict(summarize(t, x, t, u, np.array([1.0]), [0], [0.1], since=0.5), **extra, setpoint_changes=changes[1:])
    assert '5.00 s after the first command (the setpoint was set live before it)' in format_summary(early, sec, model)
    plain = dict(summarize(t, x, t, u, np.array([1.0]), [0], [0.1]), **extra, setpoint_changes=[])
    assert '5.00 s after the first command (held' in format_summary(plain, sec, model)
    late['settle_time_s'] = None
    assert 'settled (|x - goal| < 0.1): never after the setpoint set live at 4.00 s' in format_summary(late, sec, model)


def test_a_live_setpoint_is_judged_on_the_states_it_moved_too():
    """Moving the cart 0.5 m live: the cart's position is watched too, within 5 % of the step (0.025 m),
    beside the configured pole angle, also when a later change moves only the pole; the settle time then
    waits for the cart (hand values)."""
    from nmpc_ros.cli.launch import settle_criteria
    goal = np.array([0.0, np.pi, 0.0, 0.0])
    what = {'watch': [1], 'section': {'tolerance': [0.05]}, 'goal': goal, 'touchdown': None}
    moved = [(3.0, np.array([0.5, np.pi, 0.0, 0.0]))]
    assert settle_criteria(what, []) == ([1], [0.05])
    watch, tol = settle_criteria(what, moved)
    assert watch == [1, 0] and tol == pytest.approx([0.05, 0.025])
    again = moved + [(5.0, np.array([0.3, np.pi, 0.0, 0.0]))]   # the last step counts: 0.2 m
    assert settle_criteria(what, again)[1] == pytest.approx([0.05, 0.01])
    pole = moved + [(3.1, np.array([0.5, np.pi - 1e-3, 0.0, 0.0]))]   # the cart still on its way: still watched
    assert settle_criteria(what, pole) == ([1, 0], pytest.approx([0.05, 0.025]))
    tiny = [(3.0, np.array([1e-7, np.pi, 0.0, 0.0]))]
    assert settle_criteria(what, tiny)[1] == pytest.approx([0.05, 1e-3])   # (MIN_BAND)
    assert settle_criteria(dict(what, touchdown=1), moved) == ([1], [0.05])   # (judged by its touchdown)
    t = np.arange(0.0, 10.0, 0.5)
    x = np.stack([np.where(t < 6.0, 0.0, 0.5), np.full_like(t, np.pi), 0 * t, 0 * t], axis=1)   # there at 6 s
    u = np.where(t >= 1.0, 1.0, 0.0)[:, None]
    assert summarize(t, x, t, u, moved[0][1], [1], [0.05], since=3.0)['settle_time_s'] == 0.0   # the pole alone
    assert summarize(t, x, t, u, moved[0][1], watch, tol, since=3.0)['settle_time_s'] == pytest.approx(3.0)


def test_a_setpoint_set_to_the_value_in_effect_is_no_change():
    from nmpc_ros.cli.launch import changed
    a, b = np.array([0.0, 1.0]), np.array([0.5, 1.0])
    sets = [(1.0, a.copy()), (2.0, b), (3.0, b.copy()), (4.0, a.copy())]
    assert [t for t, _ in changed(sets, a)] == [2.0, 4.0]
    assert changed([(1.0, a.copy())], a) == []


def test_a_failed_run_says_which_criterion_it_missed():
    from types import SimpleNamespace
    from nmpc_ros.cli.launch import judge
    t = np.arange(0.0, 10.0, 0.5)
    x, u = np.where(t < 8.0, 0.0, 1.0)[:, None], np.where(t >= 1.0, 0.5, 0.0)[:, None]
    what = {'section': {'settle_within': 5.0, 'hold': 3.0, 'fuel': [], 'tolerance': [0.1]}, 'touchdown': None,
            'model': SimpleNamespace(u_min=[-1.0], u_max=[1.0], state_names=['x']), 'nmpc': {'mode': 'setpoint'},
            'minimum': [], 'track': [], 'watch': [0], 'angles': []}
    s = summarize(t, x, t, u, np.array([1.0]), [0], [0.1])
    judge(s, what, t, x, t, u, None, None)
    assert not s['success'] and s['failed'] == ['settled after 7.00 s, beyond settle_within 5 s',
                                                'held 1.50 s, under hold 3 s'], s['failed']
    s = summarize(t, x, t, 2 * u, np.array([0.0]), [0], [2.0])   # within 2 of 0 throughout; |u| = 1 at the limit
    judge(s, what, t, x, t, 2 * u, None, None)
    assert s['success'] and s['failed'] == []
    judge(s, what, t, x, t, 3 * u, None, None)
    assert s['failed'] == ['a command outside the actuator limits']
