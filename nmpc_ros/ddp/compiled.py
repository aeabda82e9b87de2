"""CasADi functions compiled to machine code once, cached, and called on numpy arrays without copies.

The C code CasADi generates for a function is compiled into a shared library under $NMPC_ROS_CACHE
(nmpc_ros.solvers.cache_dir), keyed by the function's serialization, the CasADi version and the flags;
later processes load it in milliseconds. It is called through ctypes with pointers to the numpy data:
converting arrays to CasADi matrices and back costs more than the horizon-wide evaluation itself.
"""
import ctypes
import hashlib
import os
import subprocess
import tempfile

import casadi as ca
import numpy as np

from ..solvers import writable_cache_dir

FLAGS = ('-O2', '-shared', '-fPIC')


def _dense(function: ca.Function) -> ca.Function:
    """``function`` with dense outputs (the generated code writes only structural nonzeros)."""
    args = function.mx_in()
    return ca.Function(function.name(), args, [ca.densify(o) for o in function.call(args)])


def _library(function: ca.Function):
    key = hashlib.sha256((function.serialize() + ca.__version__ + ' '.join(FLAGS)).encode()).hexdigest()[:20]
    name = function.name()
    path = writable_cache_dir() / f'ddp_{name}_{key}.so'
    if not path.is_file():
        path.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=path.parent) as work:
            source = ca.CodeGenerator(f'{name}.c', {'casadi_int': 'long long int'})
            source.add(function)
            source.generate(work + os.sep)
            partial = f'{path}.{os.getpid()}.partial'
            result = subprocess.run([os.environ.get('CC', 'cc'), *FLAGS, os.path.join(work, f'{name}.c'), '-o',
                                     partial, '-lm'], capture_output=True, text=True)
            if result.returncode:
                raise RuntimeError(f'compiling {name} failed: {result.stderr[-2000:]}')
            os.replace(partial, path)  # atomic: a concurrent reader sees the whole library or none
    return ctypes.CDLL(str(path))


class Compiled:
    """Call ``function`` (dense inputs) on numpy arrays; returns its outputs as (rows, cols) arrays.

    jit False: CasADi's own evaluation (no compiler needed, slower per call)."""

    def __init__(self, function: ca.Function, jit: bool = True):
        for i in range(function.n_in()):
            if not function.sparsity_in(i).is_dense():
                raise ValueError(f'{function.name()}: input {i} must be dense')
        self.function = _dense(function)
        self.shapes_in = [self.function.size_in(i) for i in range(function.n_in())]
        self.shapes_out = [self.function.size_out(i) for i in range(function.n_out())]
        self.jit = jit
        if not jit:
            return
        lib = _library(self.function)
        name = function.name()
        self._eval = getattr(lib, name)
        self._eval.argtypes = [ctypes.POINTER(ctypes.c_void_p)] * 2 + [ctypes.c_void_p] * 2 + [ctypes.c_int]
        sizes = [ctypes.c_longlong() for _ in range(4)]
        getattr(lib, f'{name}_work')(*[ctypes.byref(s) for s in sizes])
        self._iw = np.zeros(max(sizes[2].value, 1), dtype=np.int64)
        self._w = np.zeros(max(sizes[3].value, 1))
        self._n_arg, self._n_res = max(sizes[0].value, len(self.shapes_in)), max(sizes[1].value, len(self.shapes_out))

    def __call__(self, *args):
        if not self.jit:
            return [np.array(o).reshape(s) for o, s in zip(self.function.call([np.asarray(a, float) for a in args]),
                                                            self.shapes_out)]
        arrays = [np.asfortranarray(np.asarray(a, dtype=float).reshape(s, order='F'))
                  for a, s in zip(args, self.shapes_in)]
        outputs = [np.empty(s, order='F') for s in self.shapes_out]
        arg = (ctypes.c_void_p * self._n_arg)(*[a.ctypes.data for a in arrays])
        res = (ctypes.c_void_p * self._n_res)(*[o.ctypes.data for o in outputs])
        if self._eval(arg, res, self._iw.ctypes.data, self._w.ctypes.data, 0):
            raise RuntimeError(f'{self.function.name()}: evaluation failed')
        return outputs
