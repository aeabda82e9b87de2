"""Regions of attraction of the saturated goal LQR: the interval enclosures, the certificate against the
sampled Lyapunov condition and MuJoCo simulations, and the ``nmpc-ros roa`` command line. ~15 s."""
import json

import casadi as ca
import numpy as np
import pytest

from nmpc_ros import config, problems
from nmpc_ros.verification import roa, settings, simulation
from nmpc_ros.verification.interval import IntervalFunction
from rosproc import cli, run


@pytest.fixture(scope='module')
def pendulum():
    p = settings.configured('pendulum')
    model = problems.model_of(p)
    lqr = settings.goal_controller(model, p)
    return p, model, lqr, roa.certify(model, lqr)


def test_interval_enclosure_contains_every_sampled_value():
    x = ca.SX.sym('x', 2)
    expr = (ca.sin(3 * x[0]) * ca.cos(x[1]) / (2 + x[0] ** 2) + ca.if_else(x[1] > 0.3, x[0] ** 3, -x[1])
            + ca.sqrt(x[1] ** 2))
    f = ca.Function('f', [x], [expr])
    F = IntervalFunction(f)
    rng = np.random.default_rng(1)
    lo = rng.uniform(-3, 3, (500, 2))
    hi = lo + rng.uniform(0, 2, (500, 2))
    blo, bhi = F(lo, hi)
    for _ in range(20):
        pts = lo + (hi - lo) * rng.random((500, 2))
        v = np.array(f.map(500)(pts.T)).ravel()
        assert np.all(blo.ravel() <= v) and np.all(v <= bhi.ravel())
    assert np.median(bhi - blo) < 10  # and it is not trivially wide


def test_certificate_is_positive_and_holds_on_the_sampled_lyapunov_condition(pendulum):
    p, model, lqr, cert = pendulum
    assert cert.rho > 0 and cert.rho_inner > 0
    rng = np.random.default_rng(2)
    x = roa.sample_level_set(lqr, roa.angle_cap(lqr), 100_000, rng)
    u = lqr.command(x)
    xdot = np.array(model.f.map(len(x))(x.T, u.T)).T
    vdot = 2 * np.einsum('bi,ij,bj->b', lqr.error(x), lqr.S, xdot)
    V = lqr.V(x)
    below = V <= cert.rho
    assert np.all(vdot[below & (V > 1e-12)] < 0)  # sound: no sampled violation inside
    first_violation = V[vdot >= 0].min()
    assert cert.rho <= first_violation < 1.05 * cert.rho  # and tight: within 5 % of the sampled boundary


@pytest.mark.slow   # 10-16 s: `make test-slow` (CI runs it)
def test_starts_inside_the_certified_set_converge_on_mujoco(pendulum):
    """400 starts here (the CLI runs 10 000)."""
    p, model, lqr, cert = pendulum
    starts = roa.sample_level_set(lqr, cert.rho, 400, np.random.default_rng(3))
    xs = simulation.mujoco_closed_loop(config.resolve(p['mjcf']), lambda t, x: lqr.command(x), starts,
                                       p['settle_time'], p['control_dt'])
    assert np.all(roa.converged(lqr, xs[-1], p['tolerance']))
    assert np.all(np.diff(lqr.V(xs.reshape(-1, 2)).reshape(xs.shape[:2]), axis=0) < 1e-9)  # V decreases


def test_mujoco_and_casadi_closed_loops_agree(pendulum):
    p, model, lqr, cert = pendulum
    starts = roa.sample_level_set(lqr, cert.rho, 20, np.random.default_rng(4))
    policy = lambda t, x: lqr.command(x)  # noqa: E731
    a = simulation.mujoco_closed_loop(config.resolve(p['mjcf']), policy, starts, 1.0, p['control_dt'])
    b = simulation.model_closed_loop(model, policy, starts, 1.0, p['control_dt'], substeps=5)
    assert np.max(np.abs(a - b)) < 1e-3


def test_goal_lqr_refuses_a_state_that_is_not_an_equilibrium(pendulum):
    _, model, _, _ = pendulum
    with pytest.raises(ValueError, match='not an equilibrium'):
        roa.goal_lqr(model, [1.0, 0.0], [1, 1], [1])


def test_cli_writes_the_json_keys_and_the_plot(tmp_path):
    out, png = tmp_path / 'roa.json', tmp_path / 'roa.png'
    r = run(cli('roa', '--robot', 'pendulum', '--samples', '100', '--verify', '100', '--json', out, '--plot', png),
            timeout=300)
    assert r.returncode == 0, r.stderr
    d = json.loads(out.read_text())
    for key in ('x_goal', 'u_goal', 'S', 'K', 'rho_certified', 'rho_simulated', 'method'):
        assert key in d
    assert np.array(d['S']).shape == (2, 2) and np.array(d['K']).shape == (1, 2)
    assert 0 < d['rho_certified'] <= d['rho_simulated'] and d['verify_converged'] == 100
    assert png.stat().st_size > 10_000


@pytest.mark.parametrize('argv, message', [
    (('roa', '--robot', 'nosuchrobot'), 'unknown robot'),
    (('roa', '--robot', 'quadrotor'), 'no nmpc_ros_verification section'),
    (('lqr-tree', '--robot', 'pendulum', '--out', '/tmp/x.npz', '--coverage', '2'), '--coverage'),
])
def test_cli_bad_input_is_a_clear_error(argv, message):
    r = run(cli(*argv), timeout=60)
    assert r.returncode == 2 and message in r.stderr, r.stderr
