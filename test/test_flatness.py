"""Differential flatness: planned controls reproduce the planned flat outputs when the model is
integrated (RK4, fine step, independent of the flat formulas), rests and cusps, limits, bad requests."""
import casadi as ca
import numpy as np
import pytest

from cases import planner_for
from nmpc_ros import planner
from nmpc_ros.flatness.unicycle import Turn

STEP = 1e-3   # [s] RK4 step (aligned with the plan's phases)


def rk4_step(model) -> ca.Function:
    """One RK4 step of the model's CasADi f: (x, u at the start, middle and end of the step, h) -> x."""
    x, u0, um, u1, h = (ca.SX.sym(n, k) for n, k in (('x', model.nx), ('u0', model.nu), ('um', model.nu),
                                                      ('u1', model.nu), ('h', 1)))
    k1 = model.f(x, u0)
    k2 = model.f(x + h / 2 * k1, um)
    k3 = model.f(x + h / 2 * k2, um)
    k4 = model.f(x + h * k3, u1)
    return ca.Function('rk4', [x, u0, um, u1, h], [x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)])


def rk4_along(model, path, start):
    """Integrate the CasADi model from ``start`` under the plan's controls; returns (t, x) at the steps."""
    edges = np.concatenate([[0.0], path.ends])
    ts = [np.linspace(a, b, max(2, int(np.ceil((b - a) / STEP)) + 1)) for a, b in zip(edges[:-1], edges[1:])]
    t = np.unique(np.concatenate(ts))
    mids = (t[:-1] + t[1:]) / 2
    u_mid = path.sample(mids)[1]
    # the plan's control just inside each step (a turn in place may start with a jump in omega)
    u_in = path.sample(np.minimum(t[:-1] + 1e-12, t[1:]))[1]
    u_out = path.sample(np.maximum(t[1:] - 1e-12, t[:-1]))[1]
    step = rk4_step(model)
    x = [np.asarray(start, float)]
    for k in range(len(t) - 1):
        x.append(np.asarray(step(x[-1], u_in[k], u_mid[k], u_out[k], t[k + 1] - t[k])).reshape(-1))
    return t, np.array(x)


@pytest.fixture(scope='module')
def diffdrive():
    return planner_for('diffdrive')


def test_figure_eight_is_flown_by_its_own_v_and_omega(diffdrive, record_property):
    plan = diffdrive.plan()
    assert plan.success, plan.message
    tr, path = plan.trajectory, plan.trajectory.transcription.path
    t, x = rk4_along(diffdrive.model, path, tr.x[0])
    ref = path.sample(t)[0]
    err = np.max(np.linalg.norm(x[:, :2] - ref[:, :2], axis=1))
    record_property('figure', f'figure-eight, T = {tr.T:.2f} s: RK4 (h = {STEP} s) vs planned x, y: max '
                              f'{err:.2e} m, theta max {np.max(np.abs(x[:, 2] - ref[:, 2])):.2e} rad')
    assert err < 1e-8 and np.max(np.abs(x[:, 2] - ref[:, 2])) < 1e-8
    # the shipped defaults: 2 m x 1 m, within |v| <= 0.5 m/s, from rest to rest, theta continuous
    assert np.ptp(ref[:, 0]) == pytest.approx(2.0, abs=0.02) and np.ptp(ref[:, 1]) == pytest.approx(1.0, abs=0.02)
    assert np.max(np.abs(tr.u[:, 0])) <= 0.5 + 1e-9 and np.allclose(tr.u[[0, -1], 0], 0.0, atol=1e-12)
    assert np.max(np.abs(np.diff(ref[:, 2]))) < 0.01
    assert tr.iterations == 0   # nothing was optimized


def test_reverse_and_a_stop_in_the_middle(diffdrive, record_property):
    """Forwards to (1, 0) and rest (a cusp), backwards along a curve through (0.5, 0.3) to (0, 0.5);
    then a corner with a stop and no reversal, which needs a turn in place."""
    start = [0.0, 0.0, 0.0]
    plan = diffdrive.plan(start=start, goal=[4, 1.0, 0.0, 2, 7, 0.5, 0.3, -1, 10, 0.0, 0.5, -2], horizon=0.0)
    assert plan.success, plan.message
    path = plan.trajectory.transcription.path
    legs = path.legs
    assert [leg.eta for leg in legs] == [1, -1]
    cusp, mid = legs[0].t1, (legs[1].t0 + legs[1].t1) / 2
    x_c, u_c = path.sample([cusp - 1e-3, cusp, legs[1].t0 + 1e-3])
    assert u_c[0, 0] > 0 and abs(u_c[1, 0]) < 1e-12 and u_c[2, 0] < 0      # forwards, at rest, backwards
    x_m, u_m = path.sample([mid])
    velocity = legs[1].piece([mid - legs[1].t0], 1)[0]                     # backwards: facing against the motion
    assert u_m[0, 0] == pytest.approx(-np.linalg.norm(velocity))
    assert np.cos(x_m[0, 2]) * velocity[0] + np.sin(x_m[0, 2]) * velocity[1] == pytest.approx(u_m[0, 0])
    t, x = rk4_along(diffdrive.model, path, start)
    err = np.max(np.linalg.norm(x[:, :2] - path.sample(t)[0][:, :2], axis=1))
    # a corner at a rest: a turn in place (v = 0, omega != 0) between two forward legs
    corner = diffdrive.plan(start=start, goal=[4, 1.0, 0.0, 2, 8, 1.0, 1.0, 2], horizon=0.0)
    path2 = corner.trajectory.transcription.path
    turns = [ph for ph in path2.phases if isinstance(ph, Turn)]
    assert corner.success and len(turns) == 1 and turns[0].th1 - turns[0].th0 == pytest.approx(np.pi / 2, abs=1e-6)
    xt, ut = path2.sample([(turns[0].t0 + turns[0].t1) / 2])
    assert ut[0, 0] == 0 and ut[0, 1] > 0 and np.allclose(xt[0, :2], [1, 0])
    t2, x2 = rk4_along(diffdrive.model, path2, start)
    err2 = np.max(np.linalg.norm(x2[:, :2] - path2.sample(t2)[0][:, :2], axis=1))
    record_property('figure', f'cusp route: RK4 vs planned max {err:.2e} m; corner with a turn in place {err2:.2e} m')
    assert err < 1e-8 and err2 < 1e-8


def test_at_rest_heading_and_yaw_rate_are_the_limits_of_motion(diffdrive):
    """theta and omega at a rest (0/0 in the formulas) match their values just after it / just before."""
    path = diffdrive.plan(start=[0.0, 0.0, 0.0], goal=[3, 1.0, 0.3, 2, 6, 1.5, -0.2, -2], horizon=0.0).trajectory \
        .transcription.path
    for leg in path.legs:
        for rest, near in ((leg.t0, leg.t0 + 0.02), (leg.t1, leg.t1 - 0.02)):
            x_r, u_r = path.sample([rest])
            x_n, u_n = path.sample([near])
            assert abs(u_r[0, 0]) < 1e-12 and abs(u_n[0, 0]) < 1e-3
            assert x_r[0, 2] == pytest.approx(x_n[0, 2], abs=2e-3) and u_r[0, 1] == pytest.approx(u_n[0, 1], abs=0.05)


def test_limits_by_time_scaling(diffdrive):
    fast = diffdrive.plan(horizon=5.0)   # 4x too fast for |v| <= 0.5
    assert fast.success and 'slowed down' in fast.message and fast.trajectory.T > 19.0
    assert np.max(np.abs(fast.trajectory.dense(4001)[2][:, 0])) <= 0.5 + 1e-6
    strict = planner.Planner(planner.configured('diffdrive', time_scaling=False))
    refused = strict.plan(horizon=5.0)
    assert not refused.success and 'cannot be flown' in refused.message and 'time_scaling is off' in refused.message
    no_reverse = planner.Planner(planner.configured('diffdrive', control_lower=[0.0, -2.5]))
    r = no_reverse.plan(start=[0, 0, 0], goal=[4, 1.0, 0.0, 2, 9, 0.0, 0.5, -2], horizon=0.0)
    assert not r.success and 'sign its bounds exclude' in r.message


@pytest.mark.parametrize('goal, words', [
    ([2, 1.0, 0.0, 1, 4, 1.0, 0.0, 2], 'waypoint 2 at [1.0, 0.0] coincides with waypoint 1'),
    ([2, 0.0, 0.0, 2], 'coincides with the start'),
    ([2, 1.0, 0.0, 1, 2, 2.0, 0.0, 2], 'times must increase'),
    ([0, 1.0, 0.0, 2], 'times must increase from 0 s'),
    ([2, 1.0, np.nan, 2], 'must be finite'),
    ([2, 1.0, 0.0, 1, 4, 0.0, 0.0, -2], 'the direction changes at waypoint 1 without a rest'),
    ([2, 1.0, 0.0, 3], 'mode must be one of'),
    ([2, 1.0, 0.0, 2, 4], 'rows of 4 numbers'),
])
def test_bad_routes_are_refused_clearly(diffdrive, goal, words):
    with pytest.raises(planner.PlanRequestError, match=words.replace('[', r'\[').replace(']', r'\]')):
        diffdrive.plan(start=[0, 0, 0], goal=goal, horizon=0.0)


def test_quadrotor_thrusts_fly_its_flat_output(record_property):
    pl = planner.Planner(planner.configured('quadrotor', method='flatness'))
    start = [0.0, 1.0, 0.0, 0.0, 0.0, 0.0]
    figures = []
    for goal, horizon in (([1.0, 1.5, 0.0, 0.0, 0.0, 0.0], 2.0), ([1.0, 0.5, 1.5, 1, 2.0, 1.0, 1.0, 2], 0.0)):
        plan = pl.plan(start=start, goal=goal, horizon=horizon)
        assert plan.success, plan.message
        path = plan.trajectory.transcription.path
        t, x = rk4_along(pl.model, path, start)
        ref = path.sample(t)[0]
        err = np.max(np.abs(x[:, :2] - ref[:, :2]))
        figures.append(f'{err:.2e} m (theta {np.max(np.abs(x[:, 2] - ref[:, 2])):.2e} rad)')
        assert err < 1e-7 and np.max(np.abs(x[:, 2] - ref[:, 2])) < 1e-6
        assert np.all(plan.trajectory.u >= pl.model.u_min - 1e-9) and np.all(plan.trajectory.u <= pl.model.u_max + 1e-9)
        assert np.allclose(x[-1], [*ref[-1, :2], 0, 0, 0, 0], atol=1e-6)   # at rest, hovering, at the end
    record_property('figure', 'quadrotor RK4 vs planned x, z: rest to rest ' + figures[0] + ', 2 waypoints ' + figures[1])
    with pytest.raises(planner.PlanRequestError, match='a flip needs an optimizing method'):
        pl.plan()   # the shipped goal is a full flip
    with pytest.raises(planner.PlanRequestError, match='driving backwards'):
        pl.plan(start=start, goal=[1, 1.0, 1.0, -2], horizon=0.0)
    fast = pl.plan(start=start, goal=[1.0, 1.5, 0.0, 0.0, 0.0, 0.0], horizon=0.3)
    assert fast.success and 'slowed down' in fast.message and fast.trajectory.T > 0.3


def test_the_curve_has_the_least_snap_among_interpolants():
    """Against an independent interpolant with the same points, times and rest conditions (a degree-9
    spline, which also has zero snap at the ends); the snap energy checked by fine quadrature."""
    from scipy.interpolate import make_interp_spline
    from nmpc_ros.flatness.curve import Piece
    t = np.array([0.0, 1.0, 2.5, 3.0, 4.5])
    p = np.array([[0, 0], [1, 0.5], [1.5, -0.2], [2.0, 0.3], [3.0, 0.0]], float)
    piece = Piece(t, p)
    rest = [(k, np.zeros(2)) for k in (1, 2, 3, 4)]
    other = make_interp_spline(t, p, k=9, bc_type=(rest, rest), axis=0)
    fine = np.linspace(0, t[-1], 200001)
    snap = lambda f: float(np.sum(np.sum(f(fine) ** 2, axis=1)) * (fine[1] - fine[0]))  # noqa: E731
    assert piece.snap_energy() == pytest.approx(snap(lambda s: piece(s, 4)), rel=1e-4)
    assert snap(other.derivative(4)) > 1.05 * piece.snap_energy()   # (measured: 1.58x)
    assert np.allclose(piece(t), p, atol=1e-12) and np.allclose(piece(t[[0, -1]], 1), 0, atol=1e-12)
