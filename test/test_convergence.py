"""Each transcription against analytic optimal solutions: errors, convergence orders as N doubles, and
the accuracy of its interpolated trajectory against a fine integration of the dynamics."""
import dataclasses

import numpy as np
import pytest

from nmpc_ros import transcription
from nmpc_ros.accuracy import dynamics_error
from nmpc_ros.ocp import PathConstraint
from cases import block_move, cartpole_planner, lq_decay, solve  # noqa: F401 (fixture)

NS = [5, 10, 20, 40]
METHODS = list(transcription.METHODS)
# The order each method should reach in the state at the knots (and in the cost): shooting with a
# piecewise-constant control is limited to 2 by the control, trapezoidal is 2, Hermite-Simpson 4,
# Radau of degree d is 2d - 1 = 5.
EXPECTED_ORDER = {'single_shooting': 2, 'multiple_shooting': 2, 'trapezoidal': 2, 'hermite_simpson': 4,
                  'radau': 5}


def errors(problem, method, Ns):
    ocp, case, exact = problem()
    out = []
    for N in Ns:
        sol = solve(ocp, case, method, N)
        assert sol.success, (method, N, sol.status)
        out.append((np.max(np.abs(sol.x[:, 0] - exact['x'](sol.t))), abs(sol.cost - exact['J'])))
    return np.array(out)


def orders(e):
    return np.log2(e[:-1] / e[1:])


@pytest.mark.parametrize('method', METHODS)
def test_block_move(method):
    e = errors(block_move, method, NS)
    print(f'\n{method} block move: state error {e[:, 0]}, cost error {e[:, 1]}')
    if method in ('hermite_simpson', 'radau'):
        # The exact solution (cubic state, linear control) lies in these methods' polynomial spaces.
        assert np.all(e < 1e-9), e
    else:
        print(f'  orders: state {orders(e[:, 0]).round(2)}, cost {orders(e[:, 1]).round(2)}')
        assert np.all(e[-1] < e[0] / 10)
        assert orders(e[:, 0])[-1] >= EXPECTED_ORDER[method] - 0.35
        assert orders(e[:, 1])[-1] >= EXPECTED_ORDER[method] - 0.35


@pytest.mark.parametrize('method', METHODS)
def test_order_on_a_smooth_non_polynomial_solution(method):
    e = errors(lq_decay, method, [4, 8, 16])
    p_state, p_cost = orders(e[:, 0]), orders(e[:, 1])
    print(f'\n{method} lq decay: state error {e[:, 0]}, orders {p_state.round(2)}; cost orders {p_cost.round(2)}')
    assert p_state[-1] >= EXPECTED_ORDER[method] - 0.35
    assert p_cost[-1] >= EXPECTED_ORDER[method] - 0.35


@pytest.mark.parametrize('method', METHODS)
def test_interpolation_passes_through_the_knots(method):
    ocp, case, _ = lq_decay()
    sol = solve(ocp, case, method, 8)
    x, u = sol.sample(sol.t)
    assert np.allclose(x, sol.x, atol=1e-9)
    if method not in ('single_shooting', 'multiple_shooting'):  # shooting: u_N repeats u_{N-1} by definition
        assert np.allclose(u, sol.u, atol=1e-9)


def test_hermite_simpson_follows_the_dynamics_far_better_than_trapezoidal(cartpole_planner):
    """Cart-pole swing-up: the interpolated trajectory against a fine (0.1 ms RK4) integration under
    the interpolated control. Kelly (2017) predicts O(h³) vs O(h⁵) local errors."""
    err = {(m, N): dynamics_error(cartpole_planner.plan(method=m, knots=N).trajectory, cartpole_planner.model)
           for m in ('trapezoidal', 'hermite_simpson') for N in (25, 50)}
    print('\ndynamics error [max |x_fine - x_interp|]:', {k: f'{v:.3e}' for k, v in err.items()})
    for N in (25, 50):
        assert err['hermite_simpson', N] < err['trapezoidal', N] / 20
    assert err['hermite_simpson', 50] < err['hermite_simpson', 25] / 8  # converges at least like h³


@pytest.mark.parametrize('method', METHODS)
def test_path_constraints_hold_at_every_knot(method):
    """The block move with its speed limited to 1.2 (the unconstrained optimum peaks at 1.5): the limit
    is active, held at every knot, and costs more than the free optimum."""
    ocp, case, exact = block_move()
    limited = dataclasses.replace(ocp, path=[PathConstraint(lambda x, u: x[1], np.array([-1.2]), np.array([1.2]))])
    sol = solve(limited, case, method, 20)
    assert sol.success, sol.status
    assert np.all(np.abs(sol.x[:, 1]) <= 1.2 + 1e-7) and np.max(sol.x[:, 1]) > 1.2 - 1e-4
    assert sol.cost > exact['J'] + 0.1
