"""Declare a node's parameters from a ``config.Param`` schema and read them back validated."""
from rcl_interfaces.msg import ParameterDescriptor

from ..config import ParameterError, validate

# Declared by rclpy itself or by ROS tooling, never by our schemas.
ROS_OWN = ('use_sim_time', 'start_type_description_service', 'qos_overrides.')


def load(node, schema) -> dict:
    """Typed values of ``schema`` for ``node`` (created with automatically_declare_parameters_from_overrides).

    Parameters the launch gave are already declared; the rest are declared here with their defaults and
    descriptions so that ``ros2 param list/describe`` shows them. Raises ParameterError on any problem.
    """
    for p in schema:
        if p.kind != 'dict' and p.default not in (None, []) and not node.has_parameter(p.name):
            node.declare_parameter(p.name, p.default, ParameterDescriptor(description=p.doc, dynamic_typing=True))
    names = node.list_parameters([], 0).names
    values = {n: node.get_parameter(n).value for n in names}
    values = {n: (list(v) if hasattr(v, 'tolist') or isinstance(v, (list, tuple)) else v)
              for n, v in values.items() if v is not None}
    return validate(schema, values, ignore=ROS_OWN)


__all__ = ['load', 'ParameterError']
