"""nmpc_ros.buffered: functions called on numpy arrays through CasADi's buffers."""
import threading

import casadi as ca
import numpy as np

import pytest

from nmpc_ros.buffered import Buffered, NamedCall, densified


def test_densified_calls_the_function_it_wraps_instead_of_inlining_it():
    """An MX function (a map, as rti_split's compiled phases) with a sparse output: the dense wrapper calls
    it (one call node: a jit-compiled function keeps its machine code), with the same values."""
    x, y = ca.SX.sym('x', 2), ca.SX(2, 1)
    y[0] = x[0] * x[1]                                              # y[1]: a structural zero
    X = ca.MX.sym('X', 2, 5)
    f = ca.Function('f', [X], [ca.Function('body', [x], [y]).map(5)(X)])
    assert not f.sparsity_out(0).is_dense()
    wrapper = densified(f)
    called = [wrapper.instruction_MX(k).which_function().name() for k in range(wrapper.n_instructions())
              if wrapper.instruction_id(k) == ca.OP_CALL]
    assert called == ['f']   # not its map, inlined: f's own (compiled) code runs
    a = np.arange(10.0).reshape(2, 5, order='F')
    out = Buffered(f, dense=True)(a)[0]
    assert out.shape == (2, 5) and np.array_equal(out, np.vstack([a[0] * a[1], np.zeros(5)]))


def test_a_named_call_through_buffers_answers_as_the_dict_call():
    """An nlpsol called by input name through its buffers (NamedCall, as OCPSolver and the solver process
    call theirs): the dict call's outputs and stats (an input not given takes its default, as there: lbx
    -inf); an unknown name is refused, not dropped."""
    x, p = ca.SX.sym('x', 2), ca.SX.sym('p')
    solver = ca.nlpsol('s', 'ipopt', {'x': x, 'p': p, 'f': (x[0] - p) ** 2 + (x[1] - 2) ** 2, 'g': x[0] + x[1]},
                       {'print_time': False, 'ipopt': {'print_level': 0, 'sb': 'yes'}})
    call = NamedCall(solver)
    with pytest.raises(RuntimeError, match='no call yet'):
        call.stats()
    for bounds in ({'ubg': 10.0}, {'ubg': 1.0}):   # inactive, then active: other iterations
        args = dict(p=3.0, lbg=-10.0, **bounds)
        expected, out = solver(**args), call(**args)
        assert set(out) == set(expected)
        assert all(np.allclose(np.ravel(out[k]), np.ravel(expected[k].full()), atol=1e-12) for k in out)
        assert call.stats()['iter_count'] == solver.stats()['iter_count'] and call.stats()['success']
    with pytest.raises(ValueError, match='no input lbz'):
        call(lbz=0.0)
    with pytest.raises(ValueError, match='input lbx needs 2 values, got 3'):
        call(p=3.0, lbx=[0.0, 0.0, 0.0])
    # one set of buffers for every thread: a call on another thread is the one stats() reports here
    assert call.stats()['success']
    worker = threading.Thread(target=lambda: call(p=3.0, lbx=[0.0, 0.0], ubx=[1.0, 1.0], lbg=100.0, ubg=100.0))
    worker.start()
    worker.join()   # (infeasible: x <= 1 and x0 + x1 = 100)
    assert not call.stats()['success'] and 'nfeasible' in call.stats()['return_status'], call.stats()
