"""The solver layer: option merging, the fatrop structure check, and the cache of JIT-compiled solvers."""
import dataclasses
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from cases import block_move
from nmpc_ros import problems, solvers, transcription
from nmpc_ros.control import settings
from nmpc_ros.control.nmpc import NMPC
from nmpc_ros.ocp import PathConstraint
from nmpc_ros.solvers import OCPSolver, merge


def test_merge_is_recursive_and_leaves_its_inputs_alone():
    base = {'a': 1, 'ipopt': {'print_level': 0, 'max_iter': 10}}
    out = merge(base, {'ipopt': {'max_iter': 20}, 'b': 2})
    assert out == {'a': 1, 'b': 2, 'ipopt': {'print_level': 0, 'max_iter': 20}}
    assert base['ipopt']['max_iter'] == 10


def test_unknown_solver_and_fatrop_without_a_stage_structure_are_refused():
    ocp, _, _ = block_move()
    with pytest.raises(ValueError, match="unknown solver 'snopt'"):
        OCPSolver(transcription.create('trapezoidal', ocp, 5), 'snopt')
    for method in ('trapezoidal', 'hermite_simpson', 'radau'):  # hermite_simpson: only its stage-wise form
        with pytest.raises(ValueError, match='fatrop needs'):
            OCPSolver(transcription.create(method, ocp, 5), 'fatrop')


@pytest.mark.parametrize('solver', ['ipopt', 'fatrop'])
def test_stagewise_hermite_simpson_has_the_optimum_of_the_separated_form(solver):
    """The block move with its speed bounded (|v| <= 1.3: active at the knots and the midpoints, which the
    stage-wise form bounds by constraint rows) and a path constraint on u (|u| <= 5.5, active)."""
    ocp, case, _ = block_move()
    ocp = dataclasses.replace(ocp, x_ub=np.array([np.inf, 1.3]),
                              path=[PathConstraint(lambda x, u: u[0], np.array([-5.5]), np.array([5.5]))])
    args = dict(T=case['T'], goal_lb=case['goal'], goal_ub=case['goal'],
                guess=([0.0, 1.0], np.array([case['x0'], case['goal']]), np.ones((2, 1)), 1.0))
    separated = OCPSolver(transcription.create('hermite_simpson', ocp, 20)).solve(case['x0'], **args)
    stagewise = OCPSolver(transcription.create('hermite_simpson', ocp, 20, stagewise=True), solver)
    sol = stagewise.solve(case['x0'], **args)
    assert separated.success and sol.success, sol.status
    assert np.max(sol.x[:, 1]) == pytest.approx(1.3, abs=1e-6)
    assert np.max(sol.raw['Xm'][1]) == pytest.approx(1.3, abs=1e-6)
    assert np.max(np.abs(sol.u)) == pytest.approx(5.5, abs=1e-6)
    assert sol.cost == pytest.approx(separated.cost, rel=1e-8)
    assert np.allclose(sol.x, separated.x, atol=1e-6) and np.allclose(sol.u, separated.u, atol=1e-5)
    assert np.allclose(sol.sample(np.linspace(0, 1, 41))[0], separated.sample(np.linspace(0, 1, 41))[0], atol=1e-6)


def test_jit_solvers_are_compiled_once_then_loaded_from_the_cache(tmp_path, monkeypatch):
    monkeypatch.setenv('NMPC_ROS_CACHE', str(tmp_path))
    monkeypatch.chdir(tmp_path)
    ocp, case, _ = block_move()
    jit = {'jit': True, 'compiler': 'shell', 'jit_options': {'flags': ['-O0']}}

    def solve():
        s = OCPSolver(transcription.create('multiple_shooting', ocp, 10), 'ipopt', jit)
        return s.solve(case['x0'], T=case['T'], goal_lb=case['goal'], goal_ub=case['goal'])

    first = solve()
    entries = sorted(p.name for p in tmp_path.glob('*.so'))
    assert len(entries) == 1 and first.success
    stamp = os.stat(tmp_path / entries[0]).st_mtime_ns
    second = solve()  # same NLP and options: loaded, not compiled again
    assert os.stat(tmp_path / entries[0]).st_mtime_ns == stamp
    assert sorted(p.name for p in tmp_path.glob('*.so')) == entries
    assert second.success and np.allclose(second.x, first.x) and second.cost == pytest.approx(first.cost)
    assert not list(tmp_path.glob('*.c'))  # no generated sources left in the working directory
    assert solvers.cache_dir() == tmp_path


COMPILE = '''
import sys
import tempfile
sys.path.insert(0, {test!r})
from cases import block_move
from nmpc_ros import transcription
from nmpc_ros.solvers import OCPSolver
ocp, case, _ = block_move()
s = OCPSolver(transcription.create('multiple_shooting', ocp, 8), 'ipopt',
              {{'jit': True, 'compiler': 'shell', 'jit_options': {{'flags': ['-O0']}}}})
print(s.solve(case['x0'], T=case['T'], goal_lb=case['goal'], goal_ub=case['goal']).cost)
'''


def test_two_processes_building_one_new_entry_get_one_complete_entry(tmp_path):
    """Issue 7.5: a compile holds a lock and appears by a rename: two builders at once make one entry,
    both solve with it, and no build leftovers stay in the cache."""
    env = dict(os.environ, NMPC_ROS_CACHE=str(tmp_path / 'cache'))
    script = COMPILE.format(test=str(Path(__file__).parent))
    procs = [subprocess.Popen([sys.executable, '-c', script], env=env, cwd=tmp_path, text=True,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE) for _ in range(2)]
    outs = [p.communicate(timeout=300) for p in procs]
    assert all(p.returncode == 0 for p in procs), outs
    costs = [float(o[0].split()[-1]) for o in outs]
    assert costs[0] == pytest.approx(costs[1], rel=1e-12)
    cache = tmp_path / 'cache'
    assert len(list(cache.glob('*.so'))) == 1
    assert not list(cache.glob('*.build-*')) and not list(cache.glob('*.partial'))
    said = outs[0][1] + outs[1][1]
    assert said.count('[nmpc_ros] compiling') == 1 and 'compiled' in said  # announced, by the one that built


def test_weights_are_parameters_not_constants_of_the_nlp():
    """Issue 7.5: a controller with other weights is the same NLP (the same compiled solver)."""
    from nmpc_ros import problems
    from nmpc_ros.control import settings
    signatures = []
    for Q in ([10.0, 10.0, 0.1, 0.1], [1.0, 2.0, 3.0, 4.0]):
        p = settings.configured('cartpole', Q=Q, R=[0.5])
        ocp = problems.build_ocp(problems.model_of(p), p, terminal_constraint=False)
        signatures.append(transcription.create('multiple_shooting', ocp, 5).signature)
        assert ocp.weights.get('Q') == pytest.approx(Q)
    assert signatures[0] == signatures[1]


def block_move_jit():
    """A solve() of the small block-move problem with a jit solver (a few seconds to compile at -O0)."""
    ocp, case, _ = block_move()
    jit = {'jit': True, 'compiler': 'shell', 'jit_options': {'flags': ['-O0']}}

    def solve():
        s = OCPSolver(transcription.create('multiple_shooting', ocp, 6), 'ipopt', jit)
        return s.solve(case['x0'], T=case['T'], goal_lb=case['goal'], goal_ub=case['goal'])
    return solve


@pytest.mark.parametrize('damage', ['truncate', 'flip', 'no checksum'])
def test_a_damaged_cache_entry_is_rebuilt_not_loaded(tmp_path, monkeypatch, capfd, damage):
    """Issue 14: an entry that does not match the checksum saved beside it is rebuilt (and then loads)."""
    monkeypatch.setenv('NMPC_ROS_CACHE', str(tmp_path))
    monkeypatch.chdir(tmp_path)
    solve = block_move_jit()
    first = solve()
    entry, = tmp_path.glob('*.so')
    assert solvers.intact(entry)
    data = entry.read_bytes()
    if damage == 'truncate':
        entry.write_bytes(data[:len(data) // 2])
    elif damage == 'flip':
        entry.write_bytes(data[:100] + bytes([data[100] ^ 0xFF]) + data[101:])
    else:
        entry.with_suffix('.sha256').unlink()
    capfd.readouterr()
    again = solve()
    said = capfd.readouterr().err
    assert 'does not match its checksum' in said and '[nmpc_ros] compiling' in said, said
    assert solvers.intact(entry) and again.success and again.cost == pytest.approx(first.cost, rel=1e-9)


@pytest.fixture
def unwritable_cache(tmp_path, monkeypatch):
    """NMPC_ROS_CACHE under a regular file (which also stops root) and TMPDIR a fresh folder: (the configured
    cache folder, the private fallback that replaces it)."""
    blocker = tmp_path / 'a_file'
    blocker.write_text('')
    monkeypatch.setenv('NMPC_ROS_CACHE', str(blocker / 'cache'))
    monkeypatch.setenv('TMPDIR', str(tmp_path / 'tmp'))
    (tmp_path / 'tmp').mkdir()
    monkeypatch.setattr(tempfile, 'tempdir', None)  # re-read TMPDIR
    return blocker / 'cache', tmp_path / 'tmp' / f'nmpc_ros-cache-{os.getuid()}'


def test_an_unwritable_cache_falls_back_to_a_private_temp_folder(tmp_path, monkeypatch, capfd, unwritable_cache):
    """Issue 14: a cache folder that cannot be created or written is replaced by <tmp>/nmpc_ros-cache-<uid>
    (mode 0700), with a warning naming both, once: the next solver of the process finds its library there."""
    configured, fallback = unwritable_cache
    monkeypatch.chdir(tmp_path)
    assert block_move_jit()().success
    said = capfd.readouterr().err
    assert f'the cache of compiled solvers {configured} is not writable' in said and str(fallback) in said, said
    assert len(list(fallback.glob('*.so'))) == 1 and fallback.stat().st_mode & 0o777 == 0o700
    assert block_move_jit()().success
    said = capfd.readouterr().err
    assert 'not writable' not in said and 'compiling' not in said, said


def test_a_jit_solver_of_an_expanded_nlp_loads_and_solves(tmp_path, monkeypatch):
    """``expand`` shapes the generated code only: it is in the cache key, not given to the solver made from the
    library (which has no expression graph to expand); the loaded solver finds the optimum of the plain one."""
    monkeypatch.setenv('NMPC_ROS_CACHE', str(tmp_path))
    monkeypatch.chdir(tmp_path)
    ocp, case, _ = block_move()
    tr = transcription.create('multiple_shooting', ocp, 6)
    plain = OCPSolver(tr, 'ipopt').solve(case['x0'], T=case['T'], goal_lb=case['goal'], goal_ub=case['goal'])
    for _ in range(2):   # compiled, then loaded
        s = OCPSolver(tr, 'ipopt', {'expand': True, 'jit': True, 'compiler': 'shell',
                                    'jit_options': {'flags': ['-O0']}})
        sol = s.solve(case['x0'], T=case['T'], goal_lb=case['goal'], goal_ub=case['goal'])
        assert sol.success and sol.cost == pytest.approx(plain.cost, rel=1e-9)
    assert len(list(tmp_path.glob('*.so'))) == 1


@pytest.mark.parametrize('option', [{'jit_name': 'mine'}, {'jit_options': {'directory': '/tmp/'}},
                                    {'compiler': 'clang'}])
def test_options_the_cache_sets_itself_are_refused_with_the_reason(tmp_path, monkeypatch, option):
    monkeypatch.setenv('NMPC_ROS_CACHE', str(tmp_path))
    ocp, _, _ = block_move()
    tr = transcription.create('multiple_shooting', ocp, 6)
    with pytest.raises(ValueError, match='set by the cache of compiled solvers|needs compiler: shell'):
        OCPSolver(tr, 'ipopt', solvers.merge({'jit': True, 'compiler': 'shell'}, option))
    assert not list(tmp_path.glob('*.so'))


def codegen_controller():
    """A pendulum NMPC whose solver is the generated C step (5 intervals, -O0: about a second to compile)."""
    p = settings.configured('pendulum', solver='codegen', horizon_steps=5, **{'solver_options.codegen.cflags': ['-O0']})
    return NMPC(problems.model_of(p), p, p['horizon_steps'], p['dt'])


def test_the_c_step_library_is_cached_like_a_jit_solver(capfd, unwritable_cache):
    """The generated C step's library (solver: codegen) lands in the private fallback of a cache folder that
    cannot be written, and one that does not match its checksum is rebuilt, not loaded (as solvers.cached)."""
    configured, fallback = unwritable_cache
    codegen_controller()
    said = capfd.readouterr().err
    entry, = (e for e in fallback.glob('codegen_*') if e.is_dir())
    assert f'{configured} is not writable' in said and 'compiled codegen_' in said, said
    library = entry / 'libnmpc.so'
    assert solvers.intact(library)
    data = library.read_bytes()
    library.unlink()   # (a new file: the first controller still has the library mapped)
    library.write_bytes(data[:1000])
    codegen_controller()
    said = capfd.readouterr().err
    assert f'cache entry {entry} does not match its checksum' in said and 'compiled codegen_' in said, said
    assert solvers.intact(library) and not list(fallback.glob('*.stale-*'))   # (the damaged one moved out, deleted)
    codegen_controller()
    assert 'compiled' not in capfd.readouterr().err   # loaded
