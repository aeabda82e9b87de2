"""The generated C step (`nmpc-ros codegen`): it builds with gcc alone from its own files, allocates
nothing and needs nothing but libc/libm, returns the Python RTI controller's control (configured the
same way) to 1e-8 cold and warm, and as the nmpc 'codegen' solver swings the MuJoCo cart-pole up like it.
Cost: one compile of ~4 MB of C at -O1 (~20 s CPU) plus, once per cache, the cached library's."""
import ctypes
import re
import shutil
import subprocess

import numpy as np
import pytest

from rosproc import cli, run
from test_control import closed_loop, upright_after
from nmpc_ros import problems
from nmpc_ros.control import settings
from nmpc_ros.control.nmpc import NMPC
from nmpc_ros.control.supervisor import ControlLoop

pytestmark = pytest.mark.slow   # the whole module: its compile takes ~2 min (make test-slow; CI runs it)

STANDARD_HEADERS = {'math.h', 'stdarg.h', 'stdio.h', 'stdlib.h', 'string.h', 'time.h', 'stddef.h', 'stdint.h',
                    'float.h'}
P = settings.configured('cartpole', solver='rti')
MODEL = problems.model_of(P)
N, DT = P['horizon_steps'], P['dt']
GOAL = np.array([0.0, np.pi, 0.0, 0.0])


@pytest.fixture(scope='module')
def clean(tmp_path_factory):
    """The generated files alone in a fresh folder, built there by make with an empty environment."""
    out = tmp_path_factory.mktemp('generated')
    done = run(cli('codegen', '--robot', 'cartpole', '--out', out), timeout=600)
    assert done.returncode == 0, done.stderr
    folder = tmp_path_factory.mktemp('clean')
    for f in out.iterdir():
        shutil.copyfile(f, folder / f.name)
    built = subprocess.run(['make', '-s', 'CFLAGS=-O1'], cwd=folder, env={'PATH': '/usr/bin:/bin'},
                           capture_output=True, text=True, timeout=600)
    assert built.returncode == 0, built.stderr
    return folder


def test_the_sources_are_self_contained_and_allocate_nothing(clean):
    for f in [*clean.glob('*.c'), *clean.glob('*.h')]:
        text = f.read_text()
        assert not re.search(r'\b(malloc|calloc|realloc|free)\s*\(', text), f.name
        for system, local in re.findall(r'#include\s*(?:<([^>]+)>|"([^"]+)")', text):
            assert (system in STANDARD_HEADERS) if system else (clean / local).is_file(), (f.name, system or local)
    needed = subprocess.run(['readelf', '-d', clean / 'libnmpc.so'], capture_output=True, text=True).stdout
    assert set(re.findall(r'NEEDED.*\[(.+)\]', needed)) <= {'libc.so.6', 'libm.so.6'}, needed


def test_the_example_swings_up_and_balances_on_its_own_model(clean):
    done = subprocess.run([clean / 'example', '100'], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stdout + done.stderr
    final = np.array(re.search(r'final state (.*)', done.stdout).group(1).split(), float)
    print('\n' + done.stdout)
    assert np.linalg.norm(final - GOAL) < 0.05
    for args, problem in [(['1e9'], 'steps: a whole number from 1 to 100000, got 1e9'), (['2.5'], 'steps: a whole'),
                          (['10', '0', '0'], 'the start needs all 4 state values, got 2'),
                          (['10', '0', 'nan', '0', '0'], 'x_2: not a finite number: nan')]:
        refused = subprocess.run([clean / 'example', *args], capture_output=True, text=True, timeout=60)
        assert refused.returncode == 2 and problem in refused.stderr, (args, refused.stderr)


class C:
    """The high-level API of a built libnmpc.so."""

    def __init__(self, path):
        self.lib = ctypes.CDLL(str(path))
        self.lib.nmpc_cost.restype = ctypes.c_double
        self.lib.nmpc_init()
        self.lib.nmpc_set_reference(self.array(np.tile(GOAL, N + 1)), self.array(np.zeros(N + 1)))

    @staticmethod
    def array(v):
        return np.ascontiguousarray(v, float).ctypes.data_as(ctypes.POINTER(ctypes.c_double))

    def step(self, x):
        self.lib.nmpc_set_state(self.array(x))
        status, u = self.lib.nmpc_solve(), np.zeros(1)
        self.lib.nmpc_get_control(u.ctypes.data_as(ctypes.POINTER(ctypes.c_double)))
        return status, u


def test_the_compiled_step_equals_the_python_rti_controller(clean):
    c, py = C(clean / 'libnmpc.so'), NMPC(MODEL, P, N, DT)
    x_ref, u_ref = np.tile(GOAL, (N + 1, 1)), np.zeros((N + 1, 1))
    rng = np.random.default_rng(15)
    states = rng.uniform([-1.0, -0.5, -2.0, -6.0], [1.0, 2 * np.pi + 0.5, 2.0, 6.0], size=(200, 4))
    gap = []
    for x in states:  # cold starts
        c.lib.nmpc_reset()
        py.reset()
        status, u = c.step(x)
        assert status == 0
        gap.append(abs(u[0] - py.step(x, x_ref, u_ref, 0.0).u[0]))
    x, warm = np.zeros(4), []  # a closed loop on the model: the warm starts shifted in C and in Python
    c.lib.nmpc_reset()
    py.reset()
    for k in range(60):
        status, u = c.step(x)
        r = py.step(x, x_ref, u_ref, k * DT)
        warm.append(abs(u[0] - r.u[0]))
        x = np.array(MODEL.f(x, r.u)).ravel() * DT + x
    print(f'\nmax |u_C - u_Python|: {max(gap):.2e} N (200 cold), {max(warm):.2e} N (60 warm)')
    assert max(gap) < 1e-8 and max(warm) < 1e-8


def test_the_codegen_solver_swings_the_mujoco_cartpole_up_like_the_python_rti():
    runs = {}
    for solver in ('codegen', 'rti'):
        p = settings.configured('cartpole', solver=solver)
        loop = ControlLoop(problems.model_of(p), p)
        runs[solver] = closed_loop(loop, 8.0)
    (t, x, u), (_, xp, up) = runs['codegen'], runs['rti']
    settled, settled_py = upright_after(t, x), upright_after(t, xp)
    same = np.flatnonzero(np.abs(u - up).ravel() > 1e-6)
    print(f'\ncodegen upright from {settled} s, rti from {settled_py} s; commands equal (1e-6) for the first '
          f'{t[same[0]] if same.size else t[-1]:.2f} s')
    assert settled is not None and settled < 5.0 and t[-1] - settled >= 3.0
    assert np.all(np.abs(u) <= 20.0) and np.all(np.isfinite(u))
    assert same.size == 0 or t[same[0]] >= 1.0
