"""A command line's parameter for every node that a value for the node itself overrides is named, not
ignored (nmpc_ros/nodes/parameters.py: shadowed)."""
import math

from nmpc_ros.nodes.parameters import rules, shadowed, unreached_sections


def test_the_rules_for_every_node_are_read_from_each_ros_args_section():
    argv = ['planner_node', '-p', 'not_ros:=1', '--ros-args', '--params-file', 'f.yaml', '-p', 'knots:=20',
            '--param', '/**:horizon:=2.5', '-p', '*:goal:=[1.0, 2.0]', '-p', 'planner_node:method:=radau',
            '-r', '__node:=p', '--', '-p', 'after:=1', '--ros-args', '-p', 'solver:=fatrop', '-p', 'no_value']
    assert rules(argv) == [('', 'knots', '20'), ('/**', 'horizon', '2.5'), ('*', 'goal', '[1.0, 2.0]'),
                           ('planner_node', 'method', 'radau'), ('', 'solver', 'fatrop')]


def test_a_rule_is_named_only_when_the_value_in_effect_differs():
    argv = ['--ros-args', '-p', 'knots:=20', '-p', 'horizon:=2', '-p', 'goal:=[1.0, .nan]', '-p', 'solver:=ipopt',
            '-p', 'unknown_here:=1', '-p', 'tol:=1e-8']   # (1e-8: a double to rcl, a string to PyYAML)
    values = {'knots': 50, 'horizon': 2.0, 'goal': [1.0, math.nan], 'solver': 'ipopt', 'tol': 1e-8}
    reasons = shadowed('planner_node', '/', argv, values)
    assert len(reasons) == 1 and reasons[0].startswith('-p knots:=20 does not take effect: a value for '
                                                       'planner_node itself (knots: 50')
    assert reasons[0].endswith('give it for this node: -p planner_node:knots:=20')


def test_a_rule_for_this_node_that_rcl_drops_is_named():
    argv = ['--ros-args', '-p', 'sim_node:publish_rate:=abc', '-p', 'sim_node:real_time_factor:=1.0',
            '-p', 'planner_node:knots:=3']   # (another type than the file's: rcl keeps the file's value)
    reasons = shadowed('sim_node', '/', argv, {'publish_rate': 100.0, 'real_time_factor': 1.0})
    assert reasons == ["-p sim_node:publish_rate:=abc does not take effect: sim_node has publish_rate: 100.0 (rcl "
                       "drops a -p rule whose type differs from the params file's entry)"]
    # what rcl does apply: a list with a number in exponent form (a string to PyYAML), a rule given twice
    argv = ['--ros-args', '-p', 'nmpc_node:Q:=[1e-3, 1.0]', '-p', 'knots:=1', '-p', 'knots:=2']
    assert shadowed('nmpc_node', '/', argv, {'Q': [0.001, 1.0], 'knots': 2}) == []


def test_in_a_namespace_the_advice_is_a_params_file():
    argv = ['--ros-args', '-p', 'sim_node:publish_rate:=50.0', '-p', 'knots:=20']
    reasons = shadowed('sim_node', '/robot1', argv, {'publish_rate': 100.0, 'knots': 50})
    assert len(reasons) == 2
    assert reasons[0].startswith('-p sim_node:publish_rate:=50.0 does not reach /robot1/sim_node: rcl applies')
    assert reasons[1].startswith('-p knots:=20 does not take effect: a value for /robot1/sim_node itself')
    for r, param in zip(reasons, ('publish_rate', 'knots')):
        assert r.endswith(f'give it in a params file under /robot1/sim_node: (ros__parameters; rcl cannot parse '
                          f'-p /robot1/sim_node:{param}:=…)'), r


def test_a_rule_by_the_name_a_remapping_replaced_is_named():
    argv = ['--ros-args', '-r', '__node:=sim2', '-p', 'sim_node:publish_rate:=50.0', '-p', 'sim2:real_time_factor:=0.5',
            '-p', 'planner_node:knots:=3']   # (another node's rule: not this node's, by either name)
    reasons = shadowed('sim2', '/', argv, {'publish_rate': 100.0, 'real_time_factor': 0.5}, 'sim_node')
    assert reasons == ['-p sim_node:publish_rate:=50.0 does not reach sim2: the node is renamed (-r __node:=sim2), '
                       'and rcl applies a -p rule by the name in effect; give it for this node: '
                       '-p sim2:publish_rate:=50.0']
    not_renamed = ['--ros-args', *argv[3:]]   # (the same rules, no remapping: nothing to say)
    assert shadowed('sim_node', '/', not_renamed, {'publish_rate': 50.0, 'real_time_factor': 1.0}, 'sim_node') == []


def test_a_params_file_section_a_remapping_left_behind_is_named(tmp_path):
    robot, other = tmp_path / 'robot.yaml', tmp_path / 'other.yaml'
    robot.write_text('sim_node:\n  ros__parameters:\n    publish_rate: 50.0\nplanner_node:\n  ros__parameters: {}\n')
    other.write_text('/**:\n  ros__parameters:\n    publish_rate: 50.0\n')
    argv = ['sim_node', '--ros-args', '--params-file', str(robot), '--params-file', str(other), '-r', '__node:=sim2']
    assert unreached_sections('sim2', '/', argv, 'sim_node') == [str(robot)]
    assert unreached_sections('sim2', '/robot1', argv, 'sim_node') == [str(robot)]
    assert unreached_sections('sim_node', '/', argv, 'sim_node') == []   # not renamed: it applies
