"""The solver layer: option merging, the fatrop structure check, and the cache of JIT-compiled solvers."""
import os

import numpy as np
import pytest

from cases import block_move
from nmpc_ros import solvers, transcription
from nmpc_ros.solvers import OCPSolver, merge


def test_merge_is_recursive_and_leaves_its_inputs_alone():
    base = {'a': 1, 'ipopt': {'print_level': 0, 'max_iter': 10}}
    out = merge(base, {'ipopt': {'max_iter': 20}, 'b': 2})
    assert out == {'a': 1, 'b': 2, 'ipopt': {'print_level': 0, 'max_iter': 20}}
    assert base['ipopt']['max_iter'] == 10


def test_unknown_solver_and_fatrop_outside_multiple_shooting_are_refused():
    ocp, _, _ = block_move()
    with pytest.raises(ValueError, match="unknown solver 'snopt'"):
        OCPSolver(transcription.create('trapezoidal', ocp, 5), 'snopt')
    with pytest.raises(ValueError, match='fatrop needs'):
        OCPSolver(transcription.create('hermite_simpson', ocp, 5), 'fatrop')


def test_jit_solvers_are_compiled_once_then_loaded_from_the_cache(tmp_path, monkeypatch):
    monkeypatch.setenv('NMPC_ROS_CACHE', str(tmp_path))
    monkeypatch.chdir(tmp_path)
    ocp, case, _ = block_move()
    jit = {'jit': True, 'compiler': 'shell', 'jit_options': {'flags': ['-O0']}}

    def solve():
        s = OCPSolver(transcription.create('multiple_shooting', ocp, 10), 'ipopt', jit)
        return s.solve(case['x0'], T=case['T'], goal_lb=case['goal'], goal_ub=case['goal'])

    first = solve()
    entries = sorted(p.name for p in tmp_path.glob('*.casadi'))
    assert len(entries) == 1 and first.success
    stamp = os.stat(tmp_path / entries[0]).st_mtime_ns
    second = solve()  # same NLP and options: loaded, not compiled again
    assert os.stat(tmp_path / entries[0]).st_mtime_ns == stamp and sorted(p.name for p in tmp_path.glob('*.casadi')) == entries
    assert second.success and np.allclose(second.x, first.x) and second.cost == pytest.approx(first.cost)
    assert not list(tmp_path.glob('*.c'))  # no generated sources left in the working directory
    assert solvers.cache_dir() == tmp_path
