"""Funnels along a TVLQR plan, the LQR-tree file and controller (one branch grown here), ``nmpc-ros lqr-tree``.
~15 s, plus ~1.5 min for the command-line coverage test (a loaded 2-core machine)."""
import json

import numpy as np
import pytest

from nmpc_ros import config, problems
from nmpc_ros.cli.lqr_tree import builder
from nmpc_ros.verification import funnel, roa, settings, simulation
from nmpc_ros.verification.lqr_tree import FOLLOW, GOAL, OUTSIDE, Tree, TreeController
from rosproc import cli, run

KNOT_EVERY, SAMPLES = 80, 30


@pytest.fixture(scope='module')
def grown():
    """A one-branch tree from hanging at rest, with its funnel estimated on the CasADi model."""
    p = settings.configured('pendulum')
    model = problems.model_of(p)
    goal = settings.goal_controller(model, p)
    tree = Tree('pendulum', goal, roa.certify(model, goal).rho)
    branch = builder(p, model, goal)(np.array([0.0, 0.0]))
    simulate = lambda pol, x0, T, t0: simulation.model_closed_loop(model, pol, x0, T, p['control_dt'], t0,  # noqa: E731
                                                                   substeps=2)
    rng = np.random.default_rng(0)
    funnel.estimate(branch, goal, tree.rho_goal, simulate, rng, knot_every=KNOT_EVERY, samples=SAMPLES)
    tree.branches.append(branch)
    return p, model, tree, simulate


def test_funnel_is_positive_and_fresh_samples_inside_it_reach_the_goal(grown):
    p, model, tree, simulate = grown
    b = tree.branches[0]
    assert np.all(b.rho > 0) and b.rho[-1] <= tree.rho_goal * (1 + 1e-9)
    tried, ok = funnel.verify(b, tree.goal, tree.rho_goal, simulate, np.random.default_rng(1),
                              knot_every=KNOT_EVERY, samples=SAMPLES)
    assert ok >= 0.9 * tried, (ok, tried)


def test_tree_file_round_trip(grown, tmp_path):
    _, _, tree, _ = grown
    tree.save(tmp_path / 'tree.npz')
    back = Tree.load(tmp_path / 'tree.npz')
    assert back.robot == 'pendulum' and back.rho_goal == tree.rho_goal and back.goal.angles == tree.goal.angles
    for name in ('t', 'x', 'u', 'K', 'S', 'rho'):
        assert np.array_equal(getattr(back.branches[0], name), getattr(tree.branches[0], name))
    x = np.random.default_rng(2).uniform([-np.pi, -8], [np.pi, 8], (50, 2))
    assert np.array_equal(TreeController(back, 50)(0.0, x), TreeController(tree, 50)(0.0, x))


def test_controller_modes(grown):
    _, _, tree, _ = grown
    b = tree.branches[0]
    ctl = TreeController(tree, 3)
    x = np.array([b.x[0], tree.goal.x_goal + [0.05, 0.0], [0.0, 40.0]])
    u = ctl(0.0, x)
    assert list(ctl.mode) == [FOLLOW, GOAL, OUTSIDE]
    i = ctl.index[0]  # the knot holding x with the least time to go (the swing passes near its start again)
    assert b.V(np.array([i]), x[:1], (0,))[0] <= b.rho[i]
    assert all(b.V(np.array([j]), x[:1], (0,))[0] > b.rho[j] for j in range(i + 1, len(b.t)))
    assert np.allclose(u[0], b.command(np.array([i]), x[:1], (0,), -3, 3)[0])
    assert np.allclose(u[1], tree.goal.command(x[1:2])[0]) and np.all(np.abs(u) <= 3)


def test_tree_controller_swings_up_on_mujoco_from_inside_the_funnel(grown):
    p, model, tree, _ = grown
    b = tree.branches[0]
    starts = funnel.sample_ellipsoids(b.x[[0, 0, 0]], b.S[[0, 0, 0]], np.full(3, b.rho[0] / 2),
                                      np.random.default_rng(3), radial_power=1.0)
    ctl = TreeController(tree, 3)
    xs = simulation.mujoco_closed_loop(config.resolve(p['mjcf']), ctl, starts, b.t[-1] + 2.0, p['control_dt'])
    assert np.all(roa.converged(tree.goal, xs[-1], p['tolerance']))


def test_missing_or_malformed_tree_file(tmp_path):
    with pytest.raises(FileNotFoundError):
        Tree.load(tmp_path / 'absent.npz')
    np.savez(tmp_path / 'other.npz', a=np.zeros(3))
    with pytest.raises(ValueError, match='not an LQR-tree file'):
        Tree.load(tmp_path / 'other.npz')
    (tmp_path / 'empty.npz').write_bytes(b'')
    with pytest.raises(ValueError, match='not an LQR-tree file'):
        Tree.load(tmp_path / 'empty.npz')


@pytest.mark.slow   # `make test-slow` (CI runs it)
def test_cli_grows_a_tree_that_covers_95_percent_of_the_box(tmp_path):
    """The whole pipeline: growth to 95 % coverage (~30 s), funnel checks, 300 fresh starts on MuJoCo (the
    command's default is 1000). ~1.5 min on a loaded 2-core machine."""
    out, js = tmp_path / 'tree.npz', tmp_path / 'tree.json'
    r = run(cli('lqr-tree', '--robot', 'pendulum', '--coverage', '0.95', '--budget', '60', '--verify', '300',
                '--out', out, '--json', js), timeout=580)
    assert r.returncode == 0, r.stdout + r.stderr
    d = json.loads(js.read_text())
    assert d['verify_fraction'] >= 0.95 and d['verify_starts'] == 300
    assert len(d['failures']) == 300 - d['verify_converged']
    assert len(Tree.load(out).branches) == d['branches'] >= 1
