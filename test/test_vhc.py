"""Virtual holonomic constraints on the cart-pole (nmpc_ros/vhc): the reduced dynamics against the
Lagrangian's unactuated equation, the integral of motion along the orbit, and the transverse LQR on the
MuJoCo cart-pole (nominal and a 20 % heavier pole). ~15 s."""
import json

import numpy as np
import pytest

from nmpc_ros import config, problems
from nmpc_ros.control import settings
from nmpc_ros.control.supervisor import ControlLoop
from nmpc_ros.vhc.portrait import main as portrait, plot, run
from nmpc_ros.vhc.reduced import Constraint, integral_of_motion, oscillation
from nmpc_ros.vhc.transverse import TransverseLQR
from sim_node.sim import Simulator

MODEL = problems.model_of(settings.configured('cartpole'))
AMPLITUDE = 0.3


@pytest.fixture(scope='module')
def setup():
    con = Constraint(MODEL, [0.0, 1.0])
    orbit = oscillation(con, AMPLITUDE)
    return con, orbit, TransverseLQR(con, orbit, AMPLITUDE)


def test_reduced_dynamics_are_the_lagrangian_unactuated_equation():
    # point-mass pole: cos θ ẍ + l θ̈ + g sin θ = 0, so (α, β, γ) ∝ (Φ' cos θ + l, Φ'' cos θ, g sin θ)
    coefficients = [0.1, 1.2, -0.4, 0.3]
    con, l, g = Constraint(MODEL, coefficients), MODEL.params['length'], MODEL.params['g']
    for th in np.random.default_rng(3).uniform(np.pi - 1, np.pi + 1, 20):
        _, d1, d2 = (float(v) for v in con.phi(th))
        expected = np.array([d1 * np.cos(th) + l, d2 * np.cos(th), g * np.sin(th)])
        got = np.array([float(v) for v in con.abg(th)])
        scale = got[0] / expected[0]
        assert np.allclose(got, scale * expected, rtol=1e-10, atol=1e-12)


def test_the_integral_of_motion_is_zero_along_the_orbit(setup):
    con, orbit, _ = setup
    I = [integral_of_motion(con, th, w, orbit.theta0, 0.0, points=1001) for th, w in   # (max |I| 4.0e-7 with
         zip(orbit.theta[::20], orbit.dtheta[::20])]                                    # 501, 1001 and 4001 nodes)
    off = integral_of_motion(con, orbit.theta[5], 1.1 * orbit.dtheta[5], orbit.theta0, 0.0)
    print(f'\nmax |I| on the orbit {np.max(np.abs(I)):.1e} (θ̇_max² {np.max(orbit.dtheta ** 2):.2f}); period '
          f'{orbit.period:.4f} s (linearized: {2 * np.pi * np.sqrt((1.0 - MODEL.params["length"]) / 9.81):.4f} s)')
    assert np.max(np.abs(I)) < 1e-6 and abs(off) > 1e-3
    assert np.allclose(orbit.theta.max() - np.pi, AMPLITUDE, atol=1e-3)


def test_a_constraint_singular_within_the_amplitude_is_refused():
    with pytest.raises(ValueError, match='singular'):
        oscillation(Constraint(MODEL, [0.0, 1.0]), 1.2)  # α = cos θ + l vanishes at |θ - π| = 60°


@pytest.mark.parametrize('robot, bad', [('cartpole', {'vhc_amplitude': 1.2}), ('cartpole', {'vhc_Q': [1.0, 2.0]}),
                                        ('cartpole', {'vhc_coefficients': []}),
                                        ('pendulum', {'setpoint': [3.14, 0.0]})])
def test_vhc_parameters_that_cannot_work_are_refused(robot, bad):
    p = settings.configured(robot, mode='vhc', **bad)
    with pytest.raises(config.ParameterError, match='vhc'):
        ControlLoop(problems.model_of(p), p)


def test_vhc_parameters_set_for_another_mode_are_refused():
    """Nothing silently ignored: a vhc parameter set in another mode is refused with the reason (as a tree_file
    is); left at its default, it is no setting."""
    p = settings.configured('cartpole', mode='setpoint', vhc_amplitude=0.2, vhc_R=0.5)
    with pytest.raises(config.ParameterError, match='vhc_amplitude, vhc_R: only used in vhc mode, the mode is setpoint'):
        ControlLoop(problems.model_of(p), p)
    p = settings.configured('cartpole', mode='setpoint', vhc_amplitude=0.3)   # (the default)
    assert ControlLoop(problems.model_of(p), p).mode == 'setpoint'


@pytest.mark.parametrize('pole_mass_scale, tolerance', [(1.0, 0.02), (1.2, 0.06)])
def test_the_transverse_lqr_converges_to_the_orbit_in_mujoco(setup, pole_mass_scale, tolerance, tmp_path):
    con, orbit, lqr = setup
    sim = Simulator(config.config_dir() / 'models' / 'cartpole.xml', initial_qpos=[0.05, np.pi + 0.2],
                    command_timeout=1.0, body_mass_scale={'pole': pole_mass_scale})
    t, x, z = run(sim, lqr, 8.0, MODEL.u_min[0], MODEL.u_max[0])
    first, last = t < 1.0, t >= 6.0
    envelope = {k: (np.abs(z[first, i]).max(), np.abs(z[last, i]).max()) for i, k in enumerate(('I', 'y', 'dy'))}
    amplitude = 0.5 * (x[last, 1].max() - x[last, 1].min())
    print(f'\npole x{pole_mass_scale}: max |I| {envelope["I"][0]:.3f} -> {envelope["I"][1]:.3f}, max |y| '
          f'{envelope["y"][0]:.4f} -> {envelope["y"][1]:.4f} m (first s -> last 2 s); amplitude {amplitude:.4f} rad')
    assert envelope['I'][1] < 0.2 * envelope['I'][0] and envelope['y'][1] < 0.05 * envelope['y'][0]
    assert abs(amplitude - AMPLITUDE) < tolerance * AMPLITUDE
    plot(tmp_path / 'portrait.png', con, orbit, (x[:, 1], x[:, 3]))
    assert (tmp_path / 'portrait.png').stat().st_size > 10000


@pytest.mark.slow   # `make test-slow` (CI runs it)
def test_nmpc_node_vhc_mode_over_dds(ros, tmp_path):
    """`nmpc-ros launch --mode vhc`: sim_node starts upright on the constraint, nmpc_node (vhc) pumps the
    pole out to the orbit over DDS; the last 3 s oscillate with the configured amplitude on x ≈ Φ(θ), every
    command finite and within |u| <= 20 N. ~30 s."""
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray
    from rosproc import Process, cli
    with ros.record(JointState, '/joint_states') as states, \
            ros.record(Float64MultiArray, '/effort_controller/commands') as commands:
        launch = Process(cli('launch', '--robot', 'cartpole', '--mode', 'vhc', '--duration', 10, '--out', tmp_path,
                             '--summary', tmp_path / 'summary.json', '--set', 'nmpc_node.min_subscribers=3'))
        ros.spin_until(lambda: launch.proc.poll() is not None, 180.0)
    assert launch.wait(5.0) == 0, launch.output
    assert '[ERROR]' not in launch.output, launch.output
    t = np.array([m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for _, m in states])
    q = np.array([dict(zip(m.name, m.position)) for _, m in states])
    x, theta = np.array([s['slider'] for s in q]), np.array([s['hinge'] for s in q])
    last = t >= t[-1] - 3.0
    amplitude = 0.5 * (theta[last].max() - theta[last].min())
    error = np.abs(x[last] - (theta[last] - np.pi))  # the default constraint x = θ - π
    u = np.array([m.data for _, m in commands])
    print(f'\nvhc over DDS: amplitude {amplitude:.4f} rad (configured {AMPLITUDE}), max |x - Φ(θ)| '
          f'{error.max():.4f} m over the last 3 s; max |u| {np.abs(u).max():.2f} N')
    assert abs(amplitude - AMPLITUDE) < 0.06 * AMPLITUDE and error.max() < 0.03
    assert len(u) > 300 and np.all(np.isfinite(u)) and np.abs(u).max() <= 20.0
    summary = json.loads((tmp_path / 'summary.json').read_text())   # judged on the orbit, as here
    assert summary['success'] and summary['orbit']['on_orbit'], summary['orbit']
    assert summary['orbit']['amplitude'] == pytest.approx(amplitude, abs=0.02)


@pytest.mark.parametrize('args, problem', [(['--amplitude', 'nan'], '--amplitude: must be finite and > 0, got nan'),
                                           (['--amplitude', '1.2'], 'the constraint is singular there'),
                                           (['--seconds', 'inf'], '--seconds: must be finite and > 0'),
                                           (['--out', 'nodir/v.png'], '--out: no folder')])
def test_the_portrait_refuses_what_it_cannot_draw_before_simulating(args, problem, tmp_path, capsys):
    with pytest.raises(SystemExit) as exit:
        portrait(['--out', str(tmp_path / 'v.png'), *args])
    assert exit.value.code == 2 and problem in capsys.readouterr().err
