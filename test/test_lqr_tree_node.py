"""nmpc_node in lqr_tree mode as a real process over DDS: a tree grown here from three starts, run by
``nmpc-ros launch --mode lqr_tree --tree``; the WARN and NMPC fallback outside every funnel; a missing tree
file refused at start-up. ~2 min on a loaded 2-core machine (three 10 s closed loops)."""
import json

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from nmpc_ros import problems
from nmpc_ros.cli.lqr_tree import builder
from nmpc_ros.verification import funnel, roa, settings, simulation
from nmpc_ros.verification.lqr_tree import Tree
from rosproc import REPO, Process, cli, node_argv, run

pytestmark = pytest.mark.slow   # the whole module: `make test-slow` (CI runs it); its tree fixture alone takes ~25 s

PENDULUM_YAML = REPO / 'config' / 'pendulum.yaml'
COMMANDS = '/effort_controller/commands'
STARTS = {'hanging at rest': [0.0, 0.0], 'theta 2 rad moving away': [2.0, -2.0], 'theta_dot -6': [0.0, -6.0]}


@pytest.fixture(scope='module')
def tree_file(tmp_path_factory):
    """A tree with one branch (plan, TVLQR, funnel) from each start."""
    p = settings.configured('pendulum')
    model = problems.model_of(p)
    goal = settings.goal_controller(model, p)
    tree = Tree('pendulum', goal, roa.certify(model, goal).rho)
    plan_branch = builder(p, model, goal)
    simulate = lambda pol, x0, T, t0: simulation.model_closed_loop(model, pol, x0, T, p['control_dt'], t0,  # noqa: E731
                                                                   substeps=2)
    for x0 in STARTS.values():
        b = plan_branch(np.array(x0))
        funnel.estimate(b, goal, tree.rho_goal, simulate, np.random.default_rng(0))
        tree.branches.append(b)
    path = tmp_path_factory.mktemp('tree') / 'pendulum_tree.npz'
    tree.save(path)
    return path


@pytest.mark.parametrize('name', list(STARTS))
def test_lqr_tree_mode_swings_up_and_holds(ros, tmp_path, tree_file, name, record_property):
    q, v = STARTS[name]
    summary = tmp_path / 'summary.json'
    with ros.record(Float64MultiArray, COMMANDS) as commands:
        launch = Process(cli('launch', '--robot', 'pendulum', '--mode', 'lqr_tree', '--tree', tree_file,
                             '--duration', 10, '--out', tmp_path, '--summary', summary,
                             '--set', f'sim_node.initial_qpos=[{q}]', '--set', f'sim_node.initial_qvel=[{v}]',
                             '--set', 'nmpc_node.min_subscribers=3'))
        ros.spin_until(lambda: launch.proc.poll() is not None, 120.0)
    assert launch.wait(5.0) == 0, launch.output
    s = json.loads(summary.read_text())
    u = np.array([m.data for _, m in commands])
    record_property('figure', f'{name}: settled {s["settle_time_s"]} s after the first command, held {s["held_s"]} s')
    assert s['settle_time_s'] is not None and s['settle_time_s'] < 6.0 and s['held_s'] >= 2.0, s
    assert len(u) > 300 and np.all(np.isfinite(u)) and np.max(np.abs(u)) <= 3.0


def test_outside_every_funnel_warns_and_falls_back_to_nmpc(ros, spawn, tree_file):
    # The fallback NMPC from a fast spin: a longer horizon and more iterations than the swing-up's config.
    spawn(node_argv('nmpc_node', PENDULUM_YAML, {'nmpc_node:mode': 'lqr_tree', 'nmpc_node:tree_file': str(tree_file),
                                                 'nmpc_node:solver': 'fatrop', 'nmpc_node:horizon_steps': 60,
                                                 'nmpc_node:dt': 0.05, 'nmpc_node:Q': '[10.0, 1.0]',
                                                 'nmpc_node:Qf': '[100.0, 10.0]',
                                                 'nmpc_node:solver_options.fatrop.fatrop.max_iter': 200}))
    ros.messages(Float64MultiArray, COMMANDS, 1, timeout=30.0)
    pub = ros.publisher(JointState, '/joint_states')
    tree = Tree.load(tree_file)
    candidates = np.array([[3.0, 9.0], [-3.0, -9.0], [-1.0, 7.5], [1.5, 7.5], [-2.5, -7.5], [3.0, 7.5]])
    b, _, in_goal = tree.locate(candidates)
    q, v = candidates[(b < 0) & ~in_goal][0]  # a state of the box in no funnel of this small tree
    far = JointState(name=['hinge'], position=[q], velocity=[v])
    with ros.record(Float64MultiArray, COMMANDS) as cmds, ros.record(DiagnosticArray, '/diagnostics') as diags:
        ros.spin_for(3.0, every=lambda: pub.publish(far), period=0.01)
    status = [st for _, d in diags for st in d.status if st.name == 'nmpc_node: control']
    assert any(st.level == b'\x01' and 'outside every funnel' in st.message for st in status), \
        [(st.level, st.message) for st in status]
    u = np.array([m.data for _, m in cmds])
    assert len(u) > 50 and np.all(np.isfinite(u)) and np.max(np.abs(u)) <= 3.0


def test_a_missing_tree_file_is_refused_at_start_up(tmp_path):
    r = run(node_argv('nmpc_node', PENDULUM_YAML, {'nmpc_node:mode': 'lqr_tree',
                                                   'nmpc_node:tree_file': str(tmp_path / 'none.npz')}), timeout=60.0)
    assert r.returncode != 0 and 'tree_file' in r.stderr + r.stdout, r.stderr
    r = run(node_argv('nmpc_node', PENDULUM_YAML, {'nmpc_node:mode': 'lqr_tree'}), timeout=60.0)
    assert r.returncode != 0 and 'needs tree_file' in r.stderr + r.stdout, r.stderr
    r = run(node_argv('nmpc_node', PENDULUM_YAML, {'nmpc_node:tree_file': str(tmp_path / 'none.npz')}), timeout=60.0)
    assert r.returncode != 0 and 'only used in lqr_tree mode' in r.stderr + r.stdout, r.stderr
