"""The MJCF models in MuJoCo agree with their equations of motion under the same control sequence.

The cart-pole is checked against the textbook equations (Kelly 2017, point-mass pole) fed with the
textbook numbers, so the check does not depend on what nmpc_ros reads from the MJCF file; the equations
describe the free slider, so the check runs on the MJCF without its end stops. The other
robots are checked against the CasADi models that nmpc_ros.models builds from their MJCF files.
"""
import xml.etree.ElementTree as ET
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from nmpc_ros import models
from nmpc_ros.models import cartpole
from sim_node.sim import Simulator

MODELS = Path(__file__).resolve().parents[1] / 'config' / 'models'
TEXTBOOK = dict(m_cart=1.0, m_pole=0.3, length=0.5, g=9.81)   # Kelly (2017), section 6 / appendix E
DURATION, HOLD, DT = 2.0, 0.01, 0.001                         # horizon, ZOH period, RK4 step [s]
CARTPOLE_TOL = 1e-3      # point-mass pole vs MuJoCo's 1e-7 kg m^2 pole inertia, over 2 s
SAME_MODEL_TOL = 1e-9    # same equations on both sides: only round-off differs
CARTPOLE_STARTS = [[0.0, 0.0, 0.0, 0.0],       # hanging at rest
                   [0.0, 0.5, 0.0, 0.0],       # released from 0.5 rad
                   [0.2, 3.0, 0.5, -1.0],      # near upright, moving
                   [-0.3, -1.2, -0.4, 2.0]]    # swinging the other way


def rk4(f, x, u, h):
    k1 = f(x, u)
    k2 = f(x + h / 2 * k1, u)
    k3 = f(x + h / 2 * k2, u)
    k4 = f(x + h * k3, u)
    return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def controls(lo, hi, seed=0) -> np.ndarray:
    """A random zero-order-hold control sequence within [lo, hi], one row per HOLD period."""
    return np.random.default_rng(seed).uniform(lo, hi, (round(DURATION / HOLD), len(lo)))


def max_deviation(mjcf, f, x0, us) -> float:
    """Max |MuJoCo state - RK4(f) state| over the run, sampled at every control change."""
    nq = len(x0) // 2
    sim = Simulator(mjcf, x0[:nq], x0[nq:])
    assert sim.timestep == pytest.approx(DT)
    x, worst = np.array(x0, dtype=float), 0.0
    for u in us:
        sim.set_command(u)
        sim.step(round(HOLD / DT))
        for _ in range(round(HOLD / DT)):
            x = rk4(f, x, u, DT)
        s = sim.state()
        worst = max(worst, float(np.max(np.abs(np.concatenate([s.position, s.velocity]) - x))))
    assert sim.time == pytest.approx(DURATION)
    return worst


def numeric(expr_of) -> callable:
    """A numpy function (x, u) -> x' from a CasADi expression builder ``expr_of(x, u)``."""
    x, u = ca.SX.sym('x', 4), ca.SX.sym('u', 1)
    fn = ca.Function('f', [x, u], [expr_of(x, u)])
    return lambda xv, uv: np.asarray(fn(xv, uv)).reshape(-1)


def free_slider(tmp_path) -> Path:
    """config/models/cartpole.xml without the slider's end stops, which the textbook equations leave out."""
    tree = ET.parse(MODELS / 'cartpole.xml')
    slider = tree.find(".//joint[@name='slider']")
    assert slider.attrib.pop('range') and slider.attrib.pop('limited') == 'true'
    tree.write(tmp_path / 'cartpole_free.xml')
    return tmp_path / 'cartpole_free.xml'


def test_mjcf_cartpole_matches_kelly_equations(tmp_path, record_property):
    f = numeric(lambda x, u: cartpole.dynamics(x, u, **TEXTBOOK))
    us = controls([-15.0], [15.0])
    errors = [max_deviation(free_slider(tmp_path), f, x0, us) for x0 in CARTPOLE_STARTS]
    figure = (f'cart-pole MJCF vs Kelly (2017) equations, {len(CARTPOLE_STARTS)} starts, {DURATION:g} s: '
              f'max |state error| {max(errors):.2e} (per start {", ".join(f"{e:.1e}" for e in errors)}; '
              f'tolerance {CARTPOLE_TOL:g})')
    print(figure)
    record_property('figure', figure)
    assert max(errors) < CARTPOLE_TOL
    # The comparison must see motion to mean anything: the controls move the cart by far more than the tolerance.
    assert max_deviation(free_slider(tmp_path), lambda x, u: np.zeros(4), CARTPOLE_STARTS[0], us) > 100 * CARTPOLE_TOL


def test_cartpole_model_reads_reference_numbers_from_mjcf():
    m = models.load('cartpole', MODELS / 'cartpole.xml')
    assert m.joint_names == ('slider', 'hinge') and m.control_names == ('cart_force',)
    assert m.params['m_cart'] == pytest.approx(1.0)
    assert m.params['m_pole'] == pytest.approx(0.3)
    assert m.params['length'] == pytest.approx(0.5)
    assert m.params['g'] == pytest.approx(9.81)
    np.testing.assert_array_equal(m.u_min, [-20.0])
    np.testing.assert_array_equal(m.u_max, [20.0])
    x, u = [0.1, 2.0, -0.3, 0.7], [4.0]
    np.testing.assert_allclose(m.xdot(x, u), numeric(lambda x, u: cartpole.dynamics(x, u, **TEXTBOOK))(x, u),
                               rtol=1e-12)


@pytest.mark.parametrize('robot, x0', [('pendulum', [0.3, -1.0]),
                                       ('acrobot', [0.4, -0.8, 1.0, -2.0]),
                                       ('quadrotor', [0.0, 1.0, 0.1, 0.2, 0.0, -0.5]),
                                       ('lander', [0.0, 10.0, -0.2, 1.0, -1.0, 0.1])])
def test_mjcf_matches_casadi_model(robot, x0, record_property):
    path = MODELS / f'{robot}.xml'
    m = models.load(robot, path)
    assert len(x0) == m.nx
    us = controls(m.u_min, m.u_max, seed=len(robot))
    error = max_deviation(path, m.xdot, x0, us)
    figure = f'{robot} MJCF vs nmpc_ros.models.load({robot!r}), {DURATION:g} s: max |state error| {error:.1e}'
    print(figure)
    record_property('figure', figure)
    assert error < SAME_MODEL_TOL
