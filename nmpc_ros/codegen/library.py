"""The generated NMPC step built as a shared library and called through ctypes, in place of the CasADi
nlpsol it was generated from (``Step`` takes the same arguments and returns the same results).

Libraries are cached like the JIT solvers (solvers.compiled): keyed by the NLP, the solver options, the
compiler flags, the C sources in c/ and the CasADi version, under $NMPC_ROS_CACHE (or the private fallback
of one that cannot be written: solvers.writable_cache_dir); a build holds a lock on its entry, works in a
private folder and appears by an atomic rename only when complete, with the library's SHA-256 beside it
(``libnmpc.sha256``): a library that does not match it is rebuilt, never loaded.
"""
import ctypes
import fcntl
import hashlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import casadi as ca
import numpy as np

from ..solvers import digest, usable, writable_cache_dir
from . import sources

DEFAULT_CFLAGS = ('-O2',)
_DOUBLES = np.ctypeslib.ndpointer(dtype=np.float64, flags='C_CONTIGUOUS')


def split_options(options: dict):
    """solver_options.codegen as (the sqpmethod options, the compiler flags: ``cflags``, a list)."""
    options = dict(options)
    cflags = options.pop('cflags', list(DEFAULT_CFLAGS))
    if not isinstance(cflags, (list, tuple)) or not all(isinstance(f, str) for f in cflags):
        raise ValueError(f'solver_options.codegen.cflags: a list of compiler flags, got {cflags!r}')
    return options, list(cflags)


def build(folder: Path, cflags) -> Path:
    """Compile the sources in ``folder`` with the Makefile's rule (gcc, the given flags) to libnmpc.so."""
    cmd = ['make', '-s', '-C', str(folder), 'libnmpc.so', f'CFLAGS={" ".join(cflags)}']
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode:
        raise RuntimeError(f'building the generated NMPC step failed:\n{done.stderr[-2000:]}')
    return folder / 'libnmpc.so'


def cached(solver: ca.Function, tr, dt: float, max_iter: int, cflags) -> Path:
    """The folder of the built library for ``solver`` (sources + libnmpc.so): from the cache, or built now."""
    text = ''.join(f.read_text() for f in [Path(sources.__file__), *sorted(sources.FIXED.iterdir())])
    signature = tr.signature
    blob = json.dumps([signature, solver.name(), str(solver), list(cflags), dt, max_iter, ca.__version__,
                       tr.lbw.tolist(), tr.ubw.tolist(), tr.lbg.tolist(), tr.ubg.tolist()]) + text
    key = hashlib.sha256(blob.encode()).hexdigest()[:20]
    entry = writable_cache_dir() / f'codegen_{solver.name()}_{key}'
    with open(entry.with_suffix('.lock'), 'w') as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # released when the file closes, also if this process dies
        if not usable(entry / 'libnmpc.so', entry):
            started = time.monotonic()
            print(f'[nmpc_ros] generating and compiling the C step {entry.name} (a new problem: about a minute, '
                  f'once)', file=sys.stderr, flush=True)
            work = Path(tempfile.mkdtemp(prefix=f'{entry.name}.build-', dir=entry.parent))
            try:
                sources.write(work, solver, tr, dt, max_iter)
                library = build(work, cflags)
                library.with_suffix('.sha256').write_text(digest(library) + '\n')
                os.replace(work, entry)  # atomic: the entry exists only complete
            finally:
                shutil.rmtree(work, ignore_errors=True)
            print(f'[nmpc_ros] compiled {entry.name} in {time.monotonic() - started:.1f} s', file=sys.stderr,
                  flush=True)
    return entry


class Step:
    """The compiled NLP solve of ``tr`` behind the call of a CasADi nlpsol: ``step(x0=, p=, lbx=, ubx=,
    lbg=, ubg=, lam_x0=, lam_g0=)`` -> dict(x, f, g, lam_x, lam_g); ``stats()`` of the last call. The
    bounds are compiled in: others are refused."""

    def __init__(self, library: Path, tr, max_iter: int, tol_pr: float):
        self.library = Path(library)
        self.lib = ctypes.CDLL(str(library))
        self.tr, self.max_iter, self.tol_pr = tr, max_iter, tol_pr
        self.lib.nmpc_solve_nlp.argtypes = [_DOUBLES] * 4 + [_DOUBLES] * 5
        self.lib.nmpc_solve_nlp.restype = ctypes.c_int
        self.lib.nmpc_size.argtypes, self.lib.nmpc_size.restype = [ctypes.c_char_p], ctypes.c_int
        self.nw, self.ng, self.np = (self.lib.nmpc_size(n) for n in (b'nw', b'ng', b'np'))
        if (self.nw, self.ng, self.np) != (tr.lbw.size, tr.lbg.size, tr.nlp['p'].numel()):
            raise ValueError(f'{library}: sizes {(self.nw, self.ng, self.np)} do not fit the problem')
        self._stats = {}

    def __call__(self, p, lbx, ubx, lbg, ubg, x0=None, lam_x0=None, lam_g0=None):
        tr = self.tr
        for given, built, name in ((lbx, tr.lbw, 'lbx'), (ubx, tr.ubw, 'ubx'), (lbg, tr.lbg, 'lbg'),
                                   (ubg, tr.ubg, 'ubg')):
            if not np.array_equal(given, built):
                raise ValueError(f'the generated step has its bounds compiled in; {name} differs')
        vec = lambda v, n: np.zeros(n) if v is None else np.ascontiguousarray(v, dtype=float).reshape(n)
        w, f, g = np.empty(self.nw), np.empty(1), np.empty(self.ng)
        lam_x, lam_g = np.empty(self.nw), np.empty(self.ng)
        start = time.perf_counter()
        flag = self.lib.nmpc_solve_nlp(vec(p, self.np), vec(x0, self.nw), vec(lam_x0, self.nw),
                                       vec(lam_g0, self.ng), w, f, g, lam_x, lam_g)
        elapsed = time.perf_counter() - start
        violation = max(np.max(lbg - g, initial=0.0), np.max(g - ubg, initial=0.0))
        ok = flag == 0 and violation <= self.tol_pr
        self._stats = {'success': ok, 'iter_count': self.max_iter, 't_wall_total': elapsed,
                       'return_status': 'Solve_Succeeded' if ok else
                       (f'solver error {flag}' if flag else 'Maximum_Iterations_Exceeded')}
        return {'x': w, 'f': float(f[0]), 'g': g, 'lam_x': lam_x, 'lam_g': lam_g}

    def stats(self) -> dict:
        """success (no error and the constraints hold to tol_pr), iter_count (the cap: the generated code
        does not report its count), return_status, t_wall_total [s]."""
        return self._stats


def load(solver: ca.Function, tr, dt: float, options: dict, cflags) -> Step:
    """``solver`` (an RTI sqpmethod nlpsol of ``tr`` with ``options``) as its compiled C step."""
    entry = cached(solver, tr, dt, int(options['max_iter']), cflags)
    return Step(entry / 'libnmpc.so', tr, int(options['max_iter']), float(options['tol_pr']))
