"""A CasADi Function evaluated on numpy arrays through preallocated buffers (CasADi's Function.buffer).

A call with numpy arguments converts each to a DM and each result back: about 30 us of overhead, more than
evaluating a horizon's derivatives once they are compiled. Through the buffers a call costs about 0.3 us
beyond the copies of its arguments and results.
"""
import threading
import types

import casadi as ca
import numpy as np


def require_dense_inputs(function: ca.Function):
    """ValueError unless every input of ``function`` is dense (fixed buffers hold every element)."""
    for i in range(function.n_in()):
        if not function.sparsity_in(i).is_dense():
            raise ValueError(f'{function.name()}: input {function.name_in(i)} must be dense')


def densified(function: ca.Function) -> ca.Function:
    """``function`` with dense outputs (generated code and buffers hold only structural nonzeros); itself if
    they already are. It is called, never inlined: an MX function inlined into the wrapper would lose its
    jit (a jit-compiled map of 40 stages took 1.1 ms a call that way instead of 0.1 ms)."""
    if all(function.sparsity_out(i).is_dense() for i in range(function.n_out())):
        return function
    args = function.mx_in()
    return ca.Function(function.name(), args, [ca.densify(o) for o in function.call(args, False, True)])


class Buffered:
    """``function`` (dense inputs) called on numpy arrays. dense False: each result is its output's nonzeros
    (nnz,) in CasADi's column-major order; True: each output densified, a (rows, cols) array. Results are
    copies. Each thread has buffers (and so a memory of the function) of its own (no lock, so a forked child
    cannot inherit a held one); shared: one set for every thread, whose calls the caller serializes."""

    def __init__(self, function: ca.Function, dense: bool = False, shared: bool = False):
        require_dense_inputs(function)
        function = densified(function) if dense else function
        self.function, self.shared = function, shared
        self.shapes = [function.size_out(i) for i in range(function.n_out())] if dense else None
        self._local = types.SimpleNamespace() if shared else threading.local()

    def _buffers(self):
        """This thread's (buffer, eval, inputs, outputs)."""
        f = self.function
        buffer, evaluate = f.buffer()
        args = [np.zeros(f.nnz_in(i)) for i in range(f.n_in())]
        out = [np.zeros(f.nnz_out(i)) for i in range(f.n_out())]
        for i, a in enumerate(args):
            buffer.set_arg(i, memoryview(a))
        for i, o in enumerate(out):
            buffer.set_res(i, memoryview(o))
        self._local.buffers = buffer, evaluate, args, out
        return self._local.buffers

    def __call__(self, *args) -> list:
        buffer, evaluate, inputs, out = getattr(self._local, 'buffers', None) or self._buffers()
        for k, (i, a) in enumerate(zip(inputs, args)):
            try:
                i[:] = a if getattr(a, 'ndim', 0) == 1 else np.ravel(a, order='F')
            except ValueError:
                raise ValueError(f'{self.function.name()}: input {self.function.name_in(k)} needs {i.size} values, '
                                 f'got {np.size(a)}') from None
        try:
            evaluate()
        except SystemError as e:  # a Ctrl-C in a Python callback of the evaluation (an ipopt iteration's listener)
            if isinstance(e.__cause__, KeyboardInterrupt):   # comes back from CasADi as the cause of a SystemError
                raise KeyboardInterrupt from None
            raise
        if buffer.ret():
            raise RuntimeError(f'{self.function.name()}: evaluation failed')
        if self.shapes is None:
            return [o.copy() for o in out]
        return [o.reshape(s, order='F').copy() for o, s in zip(out, self.shapes)]

    def stats(self) -> dict:
        """stats() of the last call through these buffers (the calling thread's, unless shared): an nlpsol's
        iterations and status."""
        buffers = getattr(self._local, 'buffers', None)
        if buffers is None:
            raise RuntimeError(f'{self.function.name()}: no call yet{"" if self.shared else " on this thread"}')
        return buffers[0].stats()


class NamedCall:
    """``function(**args)`` by input name as CasADi's call, through Buffered (dense inputs): ``args`` are
    arrays (an input not given takes its default, e.g. an nlpsol's lbx -inf) and the result is {output
    name: its nonzeros (nnz,)}; ``stats()`` those of the last call. One set of buffers, so one memory of the
    function, for every thread: calls from several threads take turns. For an nlpsol of HS N = 50 it saves
    about 0.7 ms a call over the dict call."""

    def __init__(self, function: ca.Function):
        self.function, self.buffered = function, Buffered(function, shared=True)
        self.names_in, self.names_out = function.name_in(), function.name_out()
        self.defaults = [np.full(function.nnz_in(i), function.default_in(i)) for i in range(function.n_in())]
        self.lock, self._stats = threading.Lock(), None

    def __call__(self, **args) -> dict:
        unknown = set(args) - set(self.names_in)
        if unknown:
            raise ValueError(f'{self.function.name()}: no input {", ".join(sorted(unknown))}')
        with self.lock:   # one memory of the function whatever the thread: a warm-up warms the next call's
            out = self.buffered(*[args.get(n, d) for n, d in zip(self.names_in, self.defaults)])
            self._stats = self.buffered.stats()
        return dict(zip(self.names_out, out))

    def stats(self) -> dict:
        """The last call's stats() (RuntimeError before any)."""
        if self._stats is None:
            raise RuntimeError(f'{self.function.name()}: no call yet')
        return self._stats
