"""Every shipped robot configuration: ROS 2 itself parses it, and each node section passes its schema."""
import pytest
import rclpy

from nmpc_ros import config, planner
from nmpc_ros.control.settings import SCHEMA as NMPC_SCHEMA
from sim_node.node import SCHEMA as SIM_SCHEMA

ROBOTS = sorted(p.stem for p in config.config_dir().glob('*.yaml'))
SCHEMAS = {'sim_node': SIM_SCHEMA, 'planner_node': planner.SCHEMA, 'nmpc_node': NMPC_SCHEMA}


@pytest.mark.parametrize('robot', ROBOTS)
def test_rcl_parses_the_parameters_file(robot):
    context = rclpy.Context()
    rclpy.init(args=['--ros-args', '--params-file', str(config.robot_file(robot))], context=context)
    rclpy.shutdown(context=context)


@pytest.mark.parametrize('robot', ROBOTS)
def test_every_node_section_is_valid(robot):
    path = config.robot_file(robot)
    sections = [node for node in SCHEMAS if config.has_section(path, node)]
    assert 'sim_node' in sections and 'planner_node' in sections
    for node in sections:
        config.validate(SCHEMAS[node], config.node_values(path, node))


def test_an_unknown_robot_names_the_known_ones():
    with pytest.raises(config.ParameterError, match='known robots: acrobot, cartpole, diffdrive, lander, pendulum, quadrotor'):
        config.robot_file('nosuchrobot')


def test_solver_options_take_effect_nested_or_flat_and_a_bare_group_is_refused():
    from nmpc_ros.control import settings
    nested = settings.configured('cartpole', solver_options={'fatrop': {'jit': False}})
    flat = settings.configured('cartpole', **{'solver_options.fatrop.jit': False})
    assert nested['solver_options']['fatrop.jit'] is False and flat == nested
    assert settings.configured('cartpole')['solver_options']['fatrop.jit'] is True
    with pytest.raises(config.ParameterError, match='solver_options: a group; give its entries as solver_options.<name>'):
        config.validate(NMPC_SCHEMA, {**config.node_values(config.robot_file('cartpole'), 'nmpc_node'),
                                      'solver_options': 'jit'})


def test_a_solver_options_section_of_no_solver_is_refused_by_name():
    """A misspelled solver's section (solver_options.ipoptt.*) would never be read: refused, naming the
    sections each node has (the controller's include its own solvers')."""
    from nmpc_ros.control import settings
    with pytest.raises(config.ParameterError, match=r'solver_options: no section ipoptt \(sections: ipopt, fatrop, '
                                                    r'sqpmethod\)'):
        planner.configured('cartpole', **{'solver_options.ipoptt.max_iter': 5})
    with pytest.raises(config.ParameterError, match=r'no section rti_splitt \(sections: .*rti_split, ilqr, codegen\)'):
        settings.configured('cartpole', **{'solver_options.rti_splitt.x': 1})
    assert settings.configured('cartpole', **{'solver_options.ilqr.iterations': 2})['solver_options']['ilqr.iterations'] == 2
