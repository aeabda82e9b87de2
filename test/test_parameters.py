"""A command line's parameter for every node that a value for the node itself overrides is named, not
ignored (nmpc_ros/nodes/parameters.py: shadowed)."""
import math

from nmpc_ros.nodes.parameters import shadowed, wildcard_rules


def test_the_rules_for_every_node_are_read_from_each_ros_args_section():
    argv = ['planner_node', '-p', 'not_ros:=1', '--ros-args', '--params-file', 'f.yaml', '-p', 'knots:=20',
            '--param', '/**:horizon:=2.5', '-p', '*:goal:=[1.0, 2.0]', '-p', 'planner_node:method:=radau',
            '-r', '__node:=p', '--', '-p', 'after:=1', '--ros-args', '-p', 'solver:=fatrop', '-p', 'no_value']
    assert wildcard_rules(argv) == {'knots': '20', 'horizon': '2.5', 'goal': '[1.0, 2.0]', 'solver': 'fatrop'}


def test_a_rule_is_named_only_when_the_value_in_effect_differs():
    argv = ['--ros-args', '-p', 'knots:=20', '-p', 'horizon:=2', '-p', 'goal:=[1.0, .nan]', '-p', 'solver:=ipopt',
            '-p', 'unknown_here:=1', '-p', 'tol:=1e-8']   # (1e-8: a double to rcl, a string to PyYAML)
    values = {'knots': 50, 'horizon': 2.0, 'goal': [1.0, math.nan], 'solver': 'ipopt', 'tol': 1e-8}
    reasons = shadowed('planner_node', argv, values)
    assert len(reasons) == 1 and reasons[0].startswith('-p knots:=20 does not take effect: a value for '
                                                       'planner_node itself (knots: 50')
    assert reasons[0].endswith('give it for this node: -p planner_node:knots:=20')
