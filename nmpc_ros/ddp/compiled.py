"""CasADi functions compiled to machine code once, cached, and called on numpy arrays.

The C code CasADi generates for a function is compiled into a shared library under $NMPC_ROS_CACHE,
keyed by the function's serialization, the CasADi version and the flags, as the compiled solvers are
(nmpc_ros.solvers.cached: a lock per entry, a checksum, an atomic rename); later processes load it in
milliseconds. It is called through ctypes on numpy buffers (see Compiled): converting arrays to CasADi
matrices and back costs more than the horizon-wide evaluation itself.
"""
import ctypes
import os

import casadi as ca
import numpy as np

from ..buffered import Buffered, densified, require_dense_inputs
from ..solvers import cached

COMPILER = {'flags': ['-O2'], 'compiler': os.environ.get('CC', 'gcc')}   # CasADi's shell compiler's options
CODEGEN = {'casadi_int': 'long long int'}   # (the ctypes calls pass long long sizes)
IN_PLACE = 4096  # elements: a larger input costs more to copy than its address to take


def _library(function: ca.Function) -> ctypes.CDLL:
    """The shared library of ``function``'s generated C code (CODEGEN), compiled with COMPILER, from the
    cache (solvers.cached, keyed by both)."""
    def generate(source: str):
        code = ca.CodeGenerator(source, CODEGEN)
        code.add(function)
        code.generate()
    name = function.name()
    return cached(f'ddp_{name}', function.serialize(), {'jit_options': COMPILER, 'codegen': CODEGEN},
                  f'ddp {name}', COMPILER, generate, ctypes.CDLL)


class Compiled:
    """Call ``function`` (dense inputs) on numpy arrays; returns its outputs as (rows, cols) arrays, this
    instance's own buffers: the next call overwrites them (copy what you keep).

    The compiled code is given the addresses of fixed input and output buffers once: an argument is
    copied into its input's buffer (taking a numpy array's address costs about a microsecond, more than
    copying a small array), except a column-major array of the input's shape and at least IN_PLACE
    elements, which is read in place (passed again, the same array costs nothing). Not re-entrant (one
    set of buffers and work arrays per instance).
    jit False: CasADi's own evaluation through its buffers (buffered.Buffered: no compiler needed, slower per
    call; fresh outputs)."""

    def __init__(self, function: ca.Function, jit: bool = True):
        require_dense_inputs(function)
        self.function = densified(function)
        self.shapes_in = [self.function.size_in(i) for i in range(function.n_in())]
        self.shapes_out = [self.function.size_out(i) for i in range(function.n_out())]
        self.jit = jit
        if not jit:
            self._buffered = Buffered(self.function, dense=True)
            return
        lib = _library(self.function)
        name = function.name()
        self._eval = getattr(lib, name)
        self._eval.argtypes = [ctypes.POINTER(ctypes.c_void_p)] * 2 + [ctypes.c_void_p] * 2 + [ctypes.c_int]
        sizes = [ctypes.c_longlong() for _ in range(4)]
        getattr(lib, f'{name}_work')(*[ctypes.byref(s) for s in sizes])
        self._iw = np.zeros(max(sizes[2].value, 1), dtype=np.int64)
        self._w = np.zeros(max(sizes[3].value, 1))
        self._work = self._iw.ctypes.data, self._w.ctypes.data
        self._inputs = [np.zeros(s, order='F') for s in self.shapes_in]
        self._held = list(self._inputs)  # the array each input reads
        self._outputs = [np.zeros(s, order='F') for s in self.shapes_out]
        self._arg = (ctypes.c_void_p * max(sizes[0].value, len(self.shapes_in)))(
            *[a.ctypes.data for a in self._inputs])
        self._res = (ctypes.c_void_p * max(sizes[1].value, len(self.shapes_out)))(
            *[o.ctypes.data for o in self._outputs])

    def _hold(self, i: int, a):
        """Point input i at ``a``: in place if a large column-major array of its shape, else a copy."""
        shape, buffer = self.shapes_in[i], self._inputs[i]
        if type(a) is float and shape == (1, 1):
            buffer[0, 0] = a
        elif type(a) is np.ndarray and a.shape == shape:
            if a.size >= IN_PLACE and a.dtype == np.float64 and a.flags.f_contiguous:
                self._arg[i], self._held[i] = a.ctypes.data, a
                return
            np.copyto(buffer, a)
        elif type(a) is np.ndarray and a.shape == shape[:1] and shape[1] == 1:
            buffer[:, 0] = a
        else:
            np.copyto(buffer, np.asarray(a, dtype=float).reshape(shape, order='F'))
        if self._held[i] is not buffer:
            self._arg[i], self._held[i] = buffer.ctypes.data, buffer

    def __call__(self, *args):
        if not self.jit:
            return self._buffered(*args)
        held = self._held
        for i, a in enumerate(args):
            if a is not held[i]:
                self._hold(i, a)
        if self._eval(self._arg, self._res, *self._work, 0):
            raise RuntimeError(f'{self.function.name()}: evaluation failed')
        return self._outputs
