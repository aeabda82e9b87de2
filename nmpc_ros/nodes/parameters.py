"""Declare a node's parameters from a ``config.Param`` schema and read them back validated."""
import math
import sys

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.parameter import get_parameter_value, parameter_value_to_python

from ..config import ParameterError, validate

# Declared by rclpy itself or by ROS tooling, never by our schemas.
ROS_OWN = ('use_sim_time', 'start_type_description_service', 'qos_overrides.')


def load(node, schema) -> dict:
    """Typed values of ``schema`` for ``node`` (created with automatically_declare_parameters_from_overrides).

    Parameters the launch gave are already declared; the rest are declared here with their defaults and
    descriptions so that ``ros2 param list/describe`` shows them. Raises ParameterError on any problem,
    also for a command line's ``-p name:=value`` that does not take effect (see shadowed).
    """
    for p in schema:
        if p.kind != 'dict' and p.default not in (None, []) and not node.has_parameter(p.name):
            node.declare_parameter(p.name, p.default, ParameterDescriptor(description=p.doc, dynamic_typing=True))
    names = node.list_parameters([], 0).names
    values = {n: node.get_parameter(n).value for n in names}
    values = {n: (list(v) if hasattr(v, 'tolist') or isinstance(v, (list, tuple)) else v)
              for n, v in values.items() if v is not None}
    ns = node.get_namespace()
    bad = shadowed(node.get_name() if ns == '/' else node.get_fully_qualified_name(), sys.argv, values)
    try:
        checked = validate(schema, values, ignore=ROS_OWN)
    except ParameterError as e:   # (every problem at once)
        raise ParameterError('; '.join([str(e), *bad])) from None
    if bad:
        raise ParameterError('invalid parameters: ' + '; '.join(bad))
    return checked


def shadowed(node_name: str, argv, values: dict) -> list:
    """Why each ``-p name:=value`` of ``argv`` for every node (no node prefix, or ``/**:``, ``*:``) did not
    take effect in ``values`` (the node's parameters): in ROS 2 a params file's entry under the node's own
    name wins over a rule for every node, wherever the two stand on the command line. ``node_name``: as a
    rule for this node names it (its fully qualified name in a namespace)."""
    reasons = []
    for name, raw in wildcard_rules(argv).items():
        if name in values and not _same(values[name], typed(raw)):
            reasons.append(f'-p {name}:={raw} does not take effect: a value for {node_name} itself ({name}: '
                           f'{values[name]!r}, from a params file or a -p {node_name}:{name}) wins over one given '
                           f'for every node; give it for this node: -p {node_name}:{name}:={raw}')
    return reasons


def typed(raw: str):
    """A -p rule's value as the node gets it: YAML, as rclpy reads it, and a number in exponent form (1e-8,
    which rcl reads as a double and PyYAML's YAML 1.1 as a string)."""
    value = parameter_value_to_python(get_parameter_value(raw))
    if isinstance(value, str):
        try:
            return float(raw)
        except ValueError:
            pass
    return value


def wildcard_rules(argv) -> dict:
    """{name: value as typed} of the ``-p``/``--param`` rules for every node in the --ros-args sections of
    ``argv``."""
    rules, ros, args = {}, False, iter(argv)
    for arg in args:
        if arg in ('--ros-args', '--'):
            ros = arg == '--ros-args'
        elif ros and arg in ('-p', '--param'):
            target, assign, raw = next(args, '').partition(':=')
            node, _, name = target.rpartition(':')
            if assign and node in ('', '/**', '*'):
                rules[name] = raw
    return rules


def _same(a, b) -> bool:
    """a == b, with NaN equal to NaN (also in lists)."""
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(map(_same, a, b))
    return a == b or all(isinstance(v, float) and math.isnan(v) for v in (a, b))


__all__ = ['load', 'ParameterError']
