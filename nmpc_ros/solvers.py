"""NLP solvers behind one call: build a CasADi nlpsol for a transcription once, solve it many times.

Backends: ipopt (interior point, default), fatrop (structure-exploiting interior point; multiple
shooting, or a transcription that states its stage ``structure``: stage-wise Hermite-Simpson) and
sqpmethod (SQP with the qrqp QP solver; one iteration per solve gives a real-time-iteration scheme).
Options come from configuration and are merged over quiet defaults.

With the option ``jit: true`` the NLP's functions are compiled to machine code (several times faster to
evaluate, but tens of seconds to compile). Such solvers are cached: CasADi generates the C code of the
functions the solver calls, compiled into a shared library keyed by the NLP, the options and the CasADi
version, under $NMPC_ROS_CACHE (default ~/.cache/nmpc_ros); next time the solver is made from that library
in milliseconds. Each entry has its SHA-256 beside it
(``.sha256``, written when it is saved): an entry that does not match (truncated, corrupted, or saved
without one) is rebuilt, never loaded. A cache folder that cannot be written is replaced, with a warning,
by a private folder of this user's under the temporary directory.
"""
import contextlib
import copy
import fcntl
import hashlib
import json
import os
import re
import shutil
import sys
import tempfile
import threading
import time
from pathlib import Path

import casadi as ca
import numpy as np

from .buffered import NamedCall
from .progress import SOLVERS as SOLVERS_WITH_PROGRESS, Progress
from .trajectory import Trajectory
from .transcription import MultipleShooting

DEFAULTS = {
    'ipopt': {'print_time': False, 'ipopt': {'print_level': 0, 'sb': 'yes', 'max_iter': 1000}},
    'fatrop': {'print_time': False, 'structure_detection': 'auto', 'fatrop': {'print_level': 0}},
    'sqpmethod': {'print_time': False, 'print_header': False, 'print_iteration': False, 'print_status': False,
                  'qpsol': 'qrqp', 'qpsol_options': {'print_iter': False, 'print_header': False,
                                                     'error_on_fail': False},
                  'max_iter': 50, 'error_on_fail': False},
}
SOLVERS = tuple(DEFAULTS)


def merge(base: dict, over: dict) -> dict:
    """``base`` with ``over`` merged in, recursively for nested dicts."""
    out = copy.deepcopy(base)
    for k, v in over.items():
        out[k] = merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def build(transcription, solver: str = 'ipopt', options: dict = None, callback=None) -> ca.Function:
    """A CasADi nlpsol for ``transcription.nlp`` with ``options`` over the backend's defaults; ``callback``:
    its iteration_callback (progress.Progress; not with jit)."""
    name, opts = _nlpsol_options(transcription, solver, options)
    if opts.get('jit'):
        if callback is not None:
            raise ValueError('an iteration callback cannot be compiled into a jit solver')
        return compiled(name, solver, transcription.nlp, opts, transcription.signature)
    if callback is not None:
        opts['iteration_callback'] = callback
    return ca.nlpsol(name, solver, transcription.nlp, opts)


OPTION_ERRORS = ('Unknown option', 'No such IPOPT option', 'Illegal type for', 'type mismatch', 'option not supported')


class SolverOptionError(ValueError):
    """A solver option CasADi or the solver refused: 'solver_options.<solver>: <its reason>'."""


@contextlib.contextmanager
def options_checked(solver: str):
    """CasADi's refusal of one of ``solver``'s options, raised as SolverOptionError."""
    try:
        yield
    except RuntimeError as e:
        reason = refused_option(e)
        if reason is None:
            raise
        raise SolverOptionError(f'solver_options.{solver}: {reason}') from None


def refused_option(error: RuntimeError):
    """What CasADi's ``error`` says about a solver option it refused (without source locations, with its closest
    suggestion), or None when the error is about something else."""
    lines = [re.sub(r'\.\.\./\S+:\d+: ', '', line).strip().removeprefix('the solver raised: ')  # (a SolverProcess's)
             for line in str(error).splitlines()]
    if not any(pattern in line for line in lines for pattern in OPTION_ERRORS):
        return None
    closest = next((m.group(1) for line in lines if (m := re.match(r'> "([^"]+)"', line))), None)
    said = [re.sub(r'^Assertion ".*" failed: ?', '', line) for line in lines
            if line and not line.startswith(('Error calling', 'Did you mean', '> ', 'Use print_options'))]
    return ' '.join(filter(None, said)) + (f' (did you mean {closest}?)' if closest else '')


def available(transcription, solver: str = 'ipopt', options: dict = None) -> bool:
    """Whether ``build`` would be quick: False only for a jit solver whose library is not in the cache
    (build would compile it: seconds to a minute). ValueError for what build would refuse."""
    name, opts = _nlpsol_options(transcription, solver, options)
    if not opts.get('jit'):
        return True
    _split(opts)   # ValueError now for what the cache cannot take, as build would raise
    return intact(_entry(name, transcription.signature, opts))


def _nlpsol_options(transcription, solver, options):
    """(the nlpsol's name, its options: ``options`` over the backend's defaults, with fatrop's structure)."""
    if solver not in DEFAULTS:
        raise ValueError(f'unknown solver {solver!r}; known: {", ".join(SOLVERS)}')
    structure = transcription.structure
    if solver == 'fatrop' and structure is None and not (isinstance(transcription, MultipleShooting)
                                                         and not transcription.ocp.free_time):
        raise ValueError('fatrop needs the stage structure of multiple_shooting or stage-wise hermite_simpson, '
                         'with a fixed final time')
    opts = merge(DEFAULTS[solver], options or {})
    if solver == 'fatrop':
        opts['equality'] = transcription.equality
        if structure is not None:
            opts.update(structure_detection='manual', **structure)
    return f'{transcription.name}_{solver}', opts


def cache_dir() -> Path:
    """The configured cache folder ($NMPC_ROS_CACHE, default ~/.cache/nmpc_ros)."""
    return Path(os.environ.get('NMPC_ROS_CACHE') or Path.home() / '.cache' / 'nmpc_ros')


_FALLBACKS = {}   # a cache folder found unwritable -> this process's fallback for it


def writable_cache_dir() -> Path:
    """cache_dir() if this process can create files in it, else (with a warning on stderr, once per process
    and folder) a private fallback: ``<tmp>/nmpc_ros-cache-<uid>``, mode 0700, owned by this user, and the
    same one for the rest of the process."""
    folder = cache_dir()
    if folder in _FALLBACKS:
        return _FALLBACKS[folder]
    try:
        folder.mkdir(parents=True, exist_ok=True)
        tempfile.TemporaryFile(dir=folder).close()
        return folder
    except OSError as e:
        why = e
    fallback = Path(tempfile.gettempdir()) / f'nmpc_ros-cache-{os.getuid()}'
    fallback.mkdir(mode=0o700, exist_ok=True)
    st = fallback.lstat()
    if fallback.is_symlink() or st.st_uid != os.getuid() or st.st_mode & 0o077:
        fallback = Path(tempfile.mkdtemp(prefix='nmpc_ros-cache-'))  # someone else's: one of our own
    print(f'[nmpc_ros] warning: the cache of compiled solvers {folder} is not writable ({why}); using {fallback}',
          file=sys.stderr, flush=True)
    _FALLBACKS[folder] = fallback
    return fallback


def digest(path: Path) -> str:
    """SHA-256 (hex) of the file ``path``."""
    h = hashlib.sha256()
    with open(path, 'rb') as f:
        for block in iter(lambda: f.read(1 << 20), b''):
            h.update(block)
    return h.hexdigest()


def intact(path: Path) -> bool:
    """True if the cache entry ``path`` exists and matches the checksum saved beside it."""
    try:
        return path.with_suffix('.sha256').read_text().strip() == digest(path)
    except FileNotFoundError:
        return False


def usable(library: Path, entry: Path = None) -> bool:
    """True if the cached ``library`` matches its checksum (intact). Otherwise False, and its ``entry`` (the
    library itself, or the folder that holds it), if there, is first moved out of the cache in one rename
    (it raises rather than leave a half-removed entry) and deleted, with a warning."""
    if intact(library):
        return True
    entry = library if entry is None else entry
    if entry.exists():
        print(f'[nmpc_ros] warning: cache entry {entry} does not match its checksum (truncated, corrupted or saved '
              'without one): rebuilding it', file=sys.stderr, flush=True)
        stale = Path(tempfile.mkdtemp(prefix=f'{entry.name}.stale-', dir=entry.parent))
        os.replace(entry, stale / entry.name)
        shutil.rmtree(stale, ignore_errors=True)
    return False


JIT_OPTIONS = ('jit', 'compiler', 'jit_options')  # how the code is compiled (rti_split: its own functions)
CODE_ONLY = ('expand',)   # options that shape the generated code only (in the cache key, not given at load)
SET_BY_THE_CACHE = {'': ('jit_name', 'jit_serialize', 'jit_temp_suffix', 'jit_cleanup'),
                    'jit_options.': ('directory', 'name', 'temp_suffix', 'cleanup')}
_COMPILING = threading.Lock()   # a compile changes the process's working directory


def _split(opts: dict):
    """(the compiler options: jit_options; the options the code is generated with: without jit, compiler and
    jit_options; the options the loaded solver is given: without CODE_ONLY too). Refuses a compiler plugin
    other than 'shell' (the cache keeps the shared library it writes) and the options the cache sets
    itself."""
    if opts.get('compiler', 'shell') != 'shell':
        raise ValueError(f"compiler: {opts['compiler']!r}: compiled solvers are cached as shared libraries, "
                         "which needs compiler: shell")
    jit_options = opts.get('jit_options', {})
    for prefix, names in SET_BY_THE_CACHE.items():
        taken = [prefix + n for n in names if n in (jit_options if prefix else opts)]
        if taken:
            raise ValueError(f'{", ".join(taken)}: set by the cache of compiled solvers (solvers.cached), not '
                             'configurable')
    generating = {k: v for k, v in opts.items() if k not in JIT_OPTIONS}
    return jit_options, generating, {k: v for k, v in generating.items() if k not in CODE_ONLY}


def compiled(name: str, solver: str, nlp: dict, opts: dict, signature: str) -> ca.Function:
    """The nlpsol for ``nlp`` and ``opts`` whose NLP functions (and their derivatives) are compiled: its
    shared library from the cache, or generated, compiled and cached now (see cached); the library
    holds the code only, the solver's own options are given when it is loaded. ``signature``: the NLP's
    (Transcription.signature)."""
    jit_options, generating, loading = _split(opts)
    return cached(name, signature, opts, f'{name} with {solver}', jit_options,
                  lambda source: ca.nlpsol(name, solver, nlp, generating).generate_dependencies(source),
                  lambda library: ca.nlpsol(name, solver, library, loading))


def compiled_function(name: str, inputs: list, outputs: list, opts: dict) -> ca.Function:
    """The Function ``name`` of ``inputs`` -> ``outputs`` compiled as ``opts`` (jit, compiler, jit_options)
    say, cached like an nlpsol (see cached)."""
    jit_options = _split(opts)[0]
    function = ca.Function(name, inputs, outputs)
    return cached(name, function.serialize(), opts, name, jit_options, function.generate,
                  lambda library: ca.external(name, library))


def _entry(name: str, signature: str, opts: dict) -> Path:
    """The cache entry (a shared library) for ``signature`` compiled with ``opts`` by this CasADi."""
    key = hashlib.sha256((signature + json.dumps(opts, sort_keys=True) + ca.__version__).encode()).hexdigest()
    return writable_cache_dir() / f'{name}_{key[:20]}.so'


def cached(name: str, signature: str, opts: dict, what: str, jit_options: dict, generate, load) -> ca.Function:
    """``load(library)`` of the shared library cached for the key ``signature`` (the serialized problem),
    ``opts`` and the CasADi version; on a miss ``generate(source)`` writes its C source, which is compiled
    with ``jit_options`` (CasADi's shell compiler: compiler, flags, ...) and cached first.

    A compile is announced on stderr with its progress, holds a lock on the entry (a second process
    building the same entry waits, then loads it) and is atomic: the source and objects go to a private
    build folder removed afterwards, and the library appears by a rename only when complete. Loading it
    takes milliseconds (dlopen): no expression graph is read back.
    """
    path = _entry(name, signature, opts)
    with open(path.with_suffix('.lock'), 'w') as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # released when the file closes, also if this process dies
        if not usable(path):
            _compile(what, generate, with_object_cache(jit_options), path)
        return load(str(path))


def with_object_cache(jit_options: dict) -> dict:
    """``jit_options`` compiling through ccache when it is installed: a solver that differs only in options
    its generated code does not contain (an iteration limit, a tolerance) then links the cached object in
    seconds instead of compiling for tens of seconds. (The cache key is taken before: it does not depend on
    ccache.)"""
    if not shutil.which('ccache'):
        return jit_options
    return merge(jit_options, {'compiler': f'ccache {jit_options.get("compiler", "gcc")}'})


def _compile(what: str, generate, jit_options: dict, path: Path):
    build = Path(tempfile.mkdtemp(prefix=f'{path.stem}.build-', dir=path.parent))
    started, done = time.monotonic(), threading.Event()

    def progress():
        while not done.wait(5.0):
            print(f'[nmpc_ros] still compiling {what}: {time.monotonic() - started:.0f} s', file=sys.stderr, flush=True)
    print(f'[nmpc_ros] compiling {what} (a new problem, once: seconds for a function, up to a minute for a '
          f'solver; cached as {path})',
          file=sys.stderr, flush=True)
    threading.Thread(target=progress, daemon=True).start()
    try:
        with _COMPILING:
            cwd = os.getcwd()
            os.chdir(build)  # CasADi writes the generated C source to the working directory
            try:
                generate('nlp.c')  # one name for every entry: ccache sees the same compile for the same source
                library = Path(ca.Importer('nlp.c', 'shell', merge(jit_options, {
                    'directory': f'{build}{os.sep}', 'name': 'nlp', 'temp_suffix': False, 'cleanup': False})).library())
            finally:
                os.chdir(cwd)
        library.with_suffix('.sha256').write_text(digest(library) + '\n')
        os.replace(library.with_suffix('.sha256'), path.with_suffix('.sha256'))
        os.replace(library, path)  # atomic: a concurrent reader sees the whole file or none
    finally:
        done.set()
        shutil.rmtree(build, ignore_errors=True)
    print(f'[nmpc_ros] compiled {what} in {time.monotonic() - started:.1f} s', file=sys.stderr, flush=True)


class OCPSolver:
    """A transcription with its built solver: ``solve`` takes the per-solve data and returns a Trajectory."""

    def __init__(self, transcription, solver: str = 'ipopt', options: dict = None, progress: bool = False):
        """progress: report each iteration to solve()'s listener (ipopt, sqpmethod; not with jit)."""
        self.transcription = transcription
        if progress and solver not in SOLVERS_WITH_PROGRESS:
            raise ValueError(f'{solver} reports no iterations; progress needs {" or ".join(SOLVERS_WITH_PROGRESS)}')
        nlp = transcription.nlp
        self.progress = Progress(f'{transcription.name}_progress', nlp['x'].numel(), nlp['g'].numel()) \
            if progress else None
        self.backend = solver
        with options_checked(solver):
            self.solver = build(transcription, solver, options, self.progress)
        self._named = None   # NamedCall of self.solver (replaced by a SolverProcess or a C step elsewhere)

    def solve(self, x0, T=None, goal_lb=None, goal_ub=None, reference=None, guess=None, warm=None,
              weights=None, listener=None) -> Trajectory:
        """Solve from initial state x0 (nx,).

        T: horizon [s] when fixed (ignored when free). goal_lb/goal_ub (nx,): bounds on x(T) when the OCP
        has a terminal constraint (+-inf frees a component). reference: (nr,) or (N+1, nr).
        guess: (t, x, u, T) to interpolate the initial point from; warm: a previous Trajectory whose
        primal and dual solution start this one (same transcription), taking precedence over guess.
        weights: the cost weights (None: the OCP's current ones, see ocp.Weights).
        listener(iteration, objective, violation, elapsed) -> stop: called once per iteration (needs a solver
        built with progress); returning True stops the solve (success False).
        """
        tr = self.transcription
        ocp = tr.ocp
        p = tr.parameters(x0, T, np.zeros(ocp.nr) if reference is None else reference, weights)
        lbg, ubg = tr.lbg.copy(), tr.ubg.copy()
        if ocp.terminal_constraint:
            lbg[tr.terminal_rows] = -np.inf if goal_lb is None else goal_lb
            ubg[tr.terminal_rows] = np.inf if goal_ub is None else goal_ub
        args = dict(p=p, lbx=tr.lbw, ubx=tr.ubw, lbg=lbg, ubg=ubg)
        if warm is not None:
            args.update(x0=warm.w, lam_x0=warm.lam_x, lam_g0=warm.lam_g)
        elif guess is not None:
            args['x0'] = tr.initial_guess(*guess)
        if self.progress is not None:
            self.progress.start(lbg, ubg, listener)
        elif listener is not None:
            raise ValueError('this solver was built without progress reports')
        call = self._call()
        start = time.perf_counter()
        with options_checked(self.backend):  # (fatrop checks its own options when it first solves)
            sol = call(**args)
        elapsed = time.perf_counter() - start
        stats = call.stats()
        w = np.array(sol['x']).ravel()
        g = np.array(sol['g']).ravel()
        violation = float(max(np.max(lbg - g, initial=0.0), np.max(g - ubg, initial=0.0)))
        v = tr.read(w, p)
        t = np.linspace(0.0, v['T'], tr.N + 1)
        return Trajectory(t=t, x=v['X'], u=v['U'], cost=float(np.ravel(sol['f'])[0]),
                          success=bool(stats.get('success')),
                          status=str(stats.get('return_status', '')), iterations=int(stats.get('iter_count', 0)),
                          solve_time=elapsed, transcription=tr,
                          raw={k: val for k, val in v.items() if k not in ('T', 'X', 'U')},
                          w=w, lam_x=np.array(sol['lam_x']).ravel(), lam_g=np.array(sol['lam_g']).ravel(),
                          violation=violation)

    def _call(self):
        """``self.solver`` called by name: through buffers (NamedCall) when it is a CasADi Function."""
        if not isinstance(self.solver, ca.Function):
            return self.solver
        if self._named is None or self._named.function is not self.solver:
            self._named = NamedCall(self.solver)
        return self._named
