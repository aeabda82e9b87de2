"""nmpc_ros.buffered: functions called on numpy arrays through CasADi's buffers."""
import casadi as ca
import numpy as np

from nmpc_ros.buffered import Buffered, densified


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
