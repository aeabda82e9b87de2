"""Several robots in one ROS domain, each under a namespace of its own (issue 13, Scale: Robots).

Two cart-poles run side by side, each through ``nmpc-ros launch --namespace`` (its sim_node and nmpc_node
as real processes): both swing up and balance, every topic of a robot is under its namespace and connects
only that robot's nodes, the default names (/joint_states, /effort_controller/commands, /clock) are
unused, and each controller's /diagnostics status carries its namespace. The launch file's ``namespace``
argument gives the same command lines (checked on the sim_node it describes).
"""
import json
import os

import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from rosproc import cli, run, running
from test_ros2_lookup import launch_file_nodes, launch_ros_argv

ROBOT_TOPICS = ('joint_states', 'effort_controller/commands', 'clock', 'nmpc_node/predicted_trajectory')
DEFAULT_TOPICS = {'/joint_states', '/effort_controller/commands', '/clock'}
# initial_qpos: both near upright, each its own, and held there until the controller's first command (a
# swing-up each at once, two fatrop controllers with their child processes on 2 cores, once lost one swing-up
# in CI; unheld, a pole fell in the 2-4 s before its controller commanded, and one such swing-up from a
# swinging pole settled only after 7.4 s of the 8 in CI; the namespaces are tested here, not the solver)
STARTS = {'robot1': [0.0, 3.0], 'robot2': [0.0, 3.25]}


def endpoints(ros, topic) -> set:
    """{(namespace, node name)} of every publisher and subscriber on ``topic`` but the test's own node."""
    infos = ros.node.get_publishers_info_by_topic(topic) + ros.node.get_subscriptions_info_by_topic(topic)
    return {(i.node_namespace, i.node_name) for i in infos if i.node_name != ros.node.get_name()}


@pytest.mark.slow   # `make test-slow` (CI runs it)
def test_two_namespaced_cartpoles_balance_without_cross_talk(ros, spawn, tmp_path):
    launches = {ns: spawn(cli('launch', '--namespace', ns, '--nodes', 'sim', 'nmpc', '--duration', 8,
                              '--set', f'sim_node.initial_qpos={start}', '--set', 'sim_node.hold_until_command=true',
                              '--summary', tmp_path / f'{ns}.json',
                              '--out', tmp_path), cwd=tmp_path)
                for ns, start in STARTS.items()}
    with ros.record(DiagnosticArray, '/diagnostics') as diagnostics:
        for ns in STARTS:   # both controllers command (their first commands are the safe zeros)
            ros.messages(Float64MultiArray, f'/{ns}/effort_controller/commands', 1, timeout=90.0,
                         where=lambda m: any(m.data))
        ros.spin_for(1.0)
    topics = {name for name, _ in ros.node.get_topic_names_and_types()}
    assert not DEFAULT_TOPICS & topics, sorted(topics)
    for ns, start in STARTS.items():
        for topic in ROBOT_TOPICS:
            assert f'/{ns}/{topic}' in topics, sorted(topics)
        recorder = next(n for ns_, n in endpoints(ros, f'/{ns}/joint_states') if n.startswith('nmpc_ros_recorder'))
        assert endpoints(ros, f'/{ns}/joint_states') == {(f'/{ns}', 'sim_node'), (f'/{ns}', 'nmpc_node'),
                                                         (f'/{ns}', recorder)}
        assert endpoints(ros, f'/{ns}/effort_controller/commands') == endpoints(ros, f'/{ns}/joint_states')
        assert endpoints(ros, f'/{ns}/clock') == {(f'/{ns}', 'sim_node'), (f'/{ns}', 'nmpc_node')}
        assert ros.parameters(f'{ns}/sim_node', ['initial_qpos', 'robot']) == {'initial_qpos': start,
                                                                                'robot': 'cartpole'}
        assert ros.parameters(f'{ns}/nmpc_node', ['use_sim_time', 'min_subscribers']) == \
            {'use_sim_time': True, 'min_subscribers': 2}
    statuses = {s.name for _, m in diagnostics for s in m.status}
    assert {'/robot1/nmpc_node: control', '/robot2/nmpc_node: control'} <= statuses
    assert 'nmpc_node: control' not in statuses
    for ns, p in launches.items():
        assert p.wait(timeout=90.0) == 0, p.output
        summary = json.loads((tmp_path / f'{ns}.json').read_text())
        assert summary['success'] and summary['namespace'] == f'/{ns}', summary
        assert summary['rate_hz'] > 45.0, summary
        assert (tmp_path / f'{ns}_cartpole_setpoint.png').is_file()


def test_a_namespaced_launch_removes_the_parameters_files_it_made(ros, tmp_path):
    """Each node of a namespaced launch gets a parameters file of its own in the temp folder, with the
    --set values typed as rcl types a -p (1e2 a double: it was written as the string '1e2' and refused);
    the launch removes the files when its nodes have ended (they had piled up in /tmp, one per node and
    run)."""
    temp = tmp_path / 'temp'
    temp.mkdir()
    with running(cli('launch', '--namespace', 'robot4', '--nodes', 'sim', '--duration', 4,
                     '--set', 'sim_node.publish_rate=1e2'), cwd=tmp_path, env={**os.environ, 'TMPDIR': str(temp)}) as p:
        p.wait_for_output(r'\[sim_node\] .*timestep', timeout=30.0)
        assert [f.name for f in temp.glob('nmpc_ros_robot4_sim_node_*.yaml')], list(temp.iterdir())
        assert ros.parameters('robot4/sim_node', ['publish_rate']) == {'publish_rate': 100.0}
        assert p.wait(timeout=30.0) == 0, p.output
    assert not list(temp.iterdir()), list(temp.iterdir())


@pytest.mark.parametrize('namespace', ['1robot', 'robot 1', 'robot1/', 'robot-1'])
def test_launch_refuses_a_bad_namespace_before_starting_anything(tmp_path, namespace):
    r = run(cli('launch', '--namespace', namespace), cwd=tmp_path, timeout=60.0)
    assert r.returncode == 2 and f"namespace {namespace!r}: Invalid namespace" in r.stderr, r.stderr
    assert '[sim_node]' not in r.stdout and 'Traceback' not in r.stderr


def test_launch_file_namespace_puts_the_node_and_its_parameters_under_it(ros, spawn):
    """namespace:=robot3: sim_node runs as /robot3/sim_node with its section of the robot's file, on
    /robot3/joint_states; the other nodes follow /robot3/clock."""
    nodes = {n['name']: n for n in launch_file_nodes({'namespace': 'robot3', 'mode': 'track'})}
    assert all(n['namespace'] == '/robot3' and n['remappings'] == [('/clock', '/robot3/clock')]
               for n in nodes.values())
    files = {name: yaml.safe_load(open(n['parameters'][-1])) for name, n in nodes.items()}
    assert files['nmpc_node']['/robot3/nmpc_node']['ros__parameters']['mode'] == 'track'
    assert files['planner_node']['/robot3/planner_node']['ros__parameters']['use_sim_time'] is True
    spawn(launch_ros_argv(nodes['sim_node']))
    ros.messages(JointState, '/robot3/joint_states', 1, timeout=30.0)
    assert ros.parameters('robot3/sim_node', ['robot', 'publish_rate', 'command_timeout']) == \
        {'robot': 'cartpole', 'publish_rate': 100.0, 'command_timeout': 0.5}
    with pytest.raises(ValueError, match="namespace 'robot 3': Invalid namespace"):
        launch_file_nodes({'namespace': 'robot 3'})
