"""The MuJoCo simulation core without ROS: stepping, state, commands, timeout, reset, mass scale, push, pacing."""
import math
import time
from pathlib import Path

import numpy as np
import pytest

from sim_node.sim import CommandError, Pacer, Simulator

MODELS = Path(__file__).resolve().parents[1] / 'config' / 'models'
CARTPOLE = MODELS / 'cartpole.xml'


def cartpole(**kwargs) -> Simulator:
    return Simulator(CARTPOLE, **kwargs)


def momentum_x(sim: Simulator) -> float:
    """Horizontal momentum of cart and point-mass pole [kg m/s] (pole mass at x + l sin(theta))."""
    m = sim.model
    m_cart, m_pole = m.body('cart').mass[0], m.body('pole').mass[0]
    length = -m.body('pole').ipos[2]
    s = sim.state()
    x_dot, theta, theta_dot = s.velocity[0], s.position[1], s.velocity[1]
    return m_cart * x_dot + m_pole * (x_dot + length * math.cos(theta) * theta_dot)


def test_step_advances_time_by_timestep():
    sim = cartpole()
    assert sim.timestep == pytest.approx(0.001)
    t0 = sim.time
    sim.step()
    assert sim.time == pytest.approx(t0 + sim.timestep)
    sim.step(250)
    assert sim.time == pytest.approx(t0 + 251 * sim.timestep)


def test_state_names_positions_velocities():
    sim = cartpole(initial_qpos=[0.25, -0.5], initial_qvel=[1.5, 2.0])
    s = sim.state()
    assert s.names == ('slider', 'hinge')
    assert sim.actuator_names == ('cart_force',)
    np.testing.assert_array_equal(s.position, [0.25, -0.5])
    np.testing.assert_array_equal(s.velocity, [1.5, 2.0])
    np.testing.assert_array_equal(s.effort, [0.0, 0.0])
    sim.step(10)
    moved = sim.state()
    assert moved.t == pytest.approx(0.01)
    assert moved.position[0] == pytest.approx(0.25 + 1.5 * 0.01, abs=1e-3)


def test_bad_initial_state_and_joint_types_are_refused(tmp_path):
    with pytest.raises(ValueError, match='initial_qpos: need 2 finite values'):
        cartpole(initial_qpos=[0.0])
    with pytest.raises(ValueError, match='initial_qvel'):
        cartpole(initial_qvel=[0.0, float('nan')])
    ball = tmp_path / 'ball.xml'
    ball.write_text('<mujoco><worldbody><body><joint type="ball"/><geom size="0.1"/></body></worldbody></mujoco>')
    with pytest.raises(ValueError, match='only slide and hinge joints and one free joint'):
        Simulator(ball)
    with pytest.raises(ValueError, match='initial_pose: needs a free-floating base'):
        cartpole(initial_pose=[0.0, 0.0, 0.0])


def test_set_command_applies_and_clips_to_ctrlrange():
    sim = cartpole()
    np.testing.assert_array_equal(sim.set_command([7.5]), [7.5])
    sim.step()
    assert sim.state().effort[0] == pytest.approx(7.5)
    assert sim.state().velocity[0] > 0
    np.testing.assert_array_equal(sim.set_command([100.0]), [20.0])
    sim.step()
    assert sim.state().effort[0] == pytest.approx(20.0)
    np.testing.assert_array_equal(sim.set_command([-1e6]), [-20.0])


@pytest.mark.parametrize('bad, problem', [([1.0, 2.0], 'command has 2 values, the model has 1 actuators'),
                                          ([], 'command has 0 values'),
                                          ([float('nan')], 'not finite for cart_force'),
                                          ([float('inf')], 'not finite for cart_force')])
def test_bad_command_raises_and_keeps_previous(bad, problem):
    sim = cartpole()
    sim.set_command([3.0])
    with pytest.raises(CommandError, match=problem):
        sim.set_command(bad)
    sim.step()
    assert sim.state().effort[0] == pytest.approx(3.0)


def test_command_timeout_drops_effort_to_zero():
    sim = cartpole(command_timeout=0.1)
    sim.set_command([5.0])
    sim.step(90)
    assert sim.state().effort[0] == pytest.approx(5.0)
    sim.step(20)
    assert sim.state().effort[0] == 0.0
    sim.set_command([5.0])
    sim.step()
    assert sim.state().effort[0] == pytest.approx(5.0)


def test_reset_returns_to_initial_state_while_time_runs_on():
    sim = cartpole(initial_qpos=[0.1, 0.2], initial_qvel=[0.0, -0.3])
    sim.set_command([10.0])
    sim.push('pole', [0.0, 0.0, 5.0])
    sim.step(300)
    t_before = sim.time
    assert not np.allclose(sim.state().position, [0.1, 0.2])
    sim.reset()
    s = sim.state()
    np.testing.assert_array_equal(s.position, [0.1, 0.2])
    np.testing.assert_array_equal(s.velocity, [0.0, -0.3])
    assert s.t == pytest.approx(t_before)
    sim.step()
    assert sim.state().effort[0] == 0.0
    assert not sim.data.xfrc_applied.any()


def test_body_mass_scale_changes_mass_and_motion():
    plain, heavy = cartpole(), cartpole(body_mass_scale={'cart': 2.0, 'pole': 3.0})
    assert heavy.model.body('cart').mass[0] == pytest.approx(2.0)
    assert heavy.model.body('pole').mass[0] == pytest.approx(0.9)
    for sim in (plain, heavy):
        sim.set_command([10.0])
        sim.step(200)
    assert 0 < heavy.state().position[0] < plain.state().position[0]
    with pytest.raises(ValueError, match="no body named 'wheel'"):
        cartpole(body_mass_scale={'wheel': 2.0})
    with pytest.raises(ValueError, match='must be > 0'):
        cartpole(body_mass_scale={'cart': 0.0})


def test_push_applies_force_for_its_duration():
    sim = cartpole()
    force, duration = 10.0, 0.1
    sim.push('cart', [force, 0.0, 0.0], duration=duration)
    sim.step(50)
    assert sim.data.xfrc_applied[sim.model.body('cart').id, 0] == force
    sim.step(60)
    assert not sim.data.xfrc_applied.any()
    impulse = momentum_x(sim)
    assert impulse == pytest.approx(force * duration, rel=0.02)
    sim.step(500)
    assert momentum_x(sim) == pytest.approx(impulse, rel=1e-6)   # no force acts once the push ended
    assert sim.state().position[0] > 0.3
    for body, f in (('world', [1.0, 0, 0]), ('wheel', [1.0, 0, 0]), ('cart', [float('nan'), 0, 0])):
        with pytest.raises(ValueError):
            sim.push(body, f)


def test_a_push_too_strong_for_the_model_restarts_it_from_the_initial_state_and_is_counted():
    """MuJoCo resets an unstable model to its reference pose with its clock at 0; the simulator restarts
    from its initial state instead, its clock running on (a controller would see time go back)."""
    sim = cartpole(initial_qpos=[0.3, 0.5])
    sim.step(100)
    t = sim.time
    sim.push('cart', [1e12, 0.0, 0.0])
    sim.step(5)
    assert sim.instabilities == 1 and sim.time == pytest.approx(t + 5 * sim.timestep)
    assert sim.state().position.tolist() == pytest.approx([0.3, 0.5], abs=1e-3)
    sim.step(100)
    assert sim.instabilities == 1 and np.all(np.isfinite(sim.state().position))
    sim.push('cart', [1e9, 0.0, 0.0])   # (MuJoCo's BADQVEL, not BADQACC)
    sim.step(5)
    assert sim.instabilities == 2 and sim.state().position.tolist() == pytest.approx([0.3, 0.5], abs=1e-3)


@pytest.mark.parametrize('factor', [1.0, 2.0])
def test_pacer_keeps_sim_time_at_wall_time(factor):
    sim, pacer = cartpole(), Pacer(factor)
    sim_seconds = 0.4
    pacer.restart(sim.time)
    start = time.monotonic()
    while sim.time < sim_seconds - 1e-9:
        sim.step(2)
        pacer.wait(sim.time)
        lag = sim.time / factor - (time.monotonic() - start)
        assert lag < 0.005          # never ahead of the wall clock
    elapsed = time.monotonic() - start
    assert sim_seconds / factor <= elapsed + 0.005
    assert elapsed < sim_seconds / factor + 0.1


def test_pacer_factor_zero_runs_as_fast_as_possible():
    sim, pacer = cartpole(), Pacer(0.0)
    start = time.monotonic()
    while sim.time < 1.0 - 1e-9:
        sim.step(2)
        pacer.wait(sim.time)
    assert time.monotonic() - start < 0.5
    with pytest.raises(ValueError):
        Pacer(-1.0)


def test_cart_stops_at_the_end_of_the_rail():
    """The slider's end stops (range +-2.2 m): a cart started at 3 m/s with nothing commanded would be ~7 m
    out after 3 s on a free slider; it reaches the stop and goes no further (the swinging pole may then
    pull it back: a stop only pushes)."""
    for v in (3.0, -3.0):
        sim = cartpole(initial_qvel=[v, 0.0])
        reach = 0.0
        for _ in range(300):
            sim.step(10)
            reach = max(reach, np.sign(v) * sim.state().position[0])
        assert 2.19 < reach < 2.23, reach
