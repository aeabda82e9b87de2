"""Free final time: the 1-D minimum-fuel soft landing against its known bang-bang optimum."""
import numpy as np
import pytest

from cases import soft_landing, solve
from nmpc_ros import transcription


@pytest.mark.parametrize('method', list(transcription.METHODS))
def test_soft_landing_is_free_fall_then_full_thrust(method):
    ocp, case, exact = soft_landing()
    N = 40
    sol = solve(ocp, case, method, N)
    assert sol.success, sol.status
    h = sol.T / N
    t = np.linspace(0, sol.T, 4001)
    x, u = sol.sample(t)
    switch = t[np.argmax(u[:, 0] > exact['u_max'] / 2)]
    print(f'\n{method}: T = {sol.T:.4f} s (exact {exact["T"]:.4f}), switch {switch:.4f} s '
          f'(exact {exact["t1"]:.4f}), fuel {sol.cost:.4f} (exact {exact["fuel"]:.4f})')
    assert sol.T == pytest.approx(exact['T'], rel=5e-3)
    assert sol.cost == pytest.approx(exact['fuel'], rel=5e-3)
    assert abs(switch - exact['t1']) <= h
    # one switch: off well before it, full thrust well after it
    before, after = sol.t < exact['t1'] - 1.5 * h, sol.t > exact['t1'] + 1.5 * h
    assert np.all(sol.u[before, 0] < 0.05 * exact['u_max'])
    assert np.all(sol.u[after, 0] > 0.95 * exact['u_max'])
    assert np.allclose(sol.x[-1], [0, 0], atol=1e-6) and np.all(x[:, 0] > -1e-6)
