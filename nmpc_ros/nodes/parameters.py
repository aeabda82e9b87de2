"""Declare a node's parameters from a ``config.Param`` schema and read them back validated."""
import math
import sys
from pathlib import Path

import yaml

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.parameter import Parameter

from ..config import ParameterError, typed, validate

# Declared by rclpy itself or by ROS tooling, never by our schemas.
ROS_OWN = ('use_sim_time', 'start_type_description_service', 'qos_overrides.')


def declare_overrides(node, schema):
    """Declare each parameter the launch gave ``node`` (params files, -p), as rclpy's
    automatically_declare_parameters_from_overrides does, but those of ``schema`` dynamically typed (the
    schema checks their type: a live ``R: []`` must reach that check, not rclpy's "Wrong parameter type"),
    and an empty list too: rcl reads ``fuel: []`` as a value of no type, which rclpy refused to declare
    ("Cannot declare a statically typed parameter with default value of type PARAMETER_NOT_SET", for the
    node as a whole). It is declared as [] here."""
    ours = {p.name for p in schema}
    given = [(name, [] if p.type_ == Parameter.Type.NOT_SET else p.value,
              ParameterDescriptor(dynamic_typing=name in ours or p.type_ == Parameter.Type.NOT_SET))
             for name, p in node._parameter_overrides.items() if not node.has_parameter(name)]  # (no public reader)
    node.declare_parameters('', given, ignore_override=True)


def load(node, schema, default_name: str) -> dict:
    """Typed values of ``schema`` for ``node`` (its launch's parameters declared: declare_overrides), whose
    name in the code is ``default_name`` (before a remapping).

    Parameters the launch gave are already declared; the rest are declared here with their defaults and
    descriptions so that ``ros2 param list/describe`` shows them (an empty list, whose type rclpy cannot
    tell, as a byte array: dynamically typed, a list of numbers or names replaces it). Raises
    ParameterError on any problem, also for a command line's ``-p name:=value`` that does not take effect
    (see shadowed).
    """
    for p in schema:
        if p.kind != 'dict' and p.default is not None and not node.has_parameter(p.name):
            node.declare_parameter(p.name, p.default, ParameterDescriptor(description=p.doc, dynamic_typing=True))
    names = node.list_parameters([], 0).names
    values = {n: node.get_parameter(n).value for n in names}
    values = {n: (list(v) if hasattr(v, 'tolist') or isinstance(v, (list, tuple)) else v)
              for n, v in values.items() if v is not None}
    bad = shadowed(node.get_name(), node.get_namespace(), sys.argv, values, default_name)
    for path in unreached_sections(node.get_name(), node.get_namespace(), sys.argv, default_name):
        fqn = node.get_fully_qualified_name()
        node.get_logger().warn(f'{path}: its {default_name} section does not reach this node, renamed {fqn} (rcl '
                               f'applies a section by the name in effect): key it {fqn}: (or /**:)')
    try:
        checked = validate(schema, values, ignore=ROS_OWN)
    except ParameterError as e:   # (every problem at once)
        raise ParameterError('; '.join([str(e), *bad])) from None
    if bad:
        raise ParameterError('invalid parameters: ' + '; '.join(bad))
    return checked


def shadowed(name: str, namespace: str, argv, values: dict, default_name: str = '') -> list:
    """Why each ``-p`` rule of ``argv`` that should set a parameter of the node ``name`` in ``namespace`` ('/'
    for none) did not take effect in ``values`` (its parameters), as rcl leaves such rules without a word:
    - a rule for the node by its name in the code, ``default_name``, when a remapping renamed it
      (``-r __node:=other``): rcl applies a rule by the name in effect;
    - a rule for every node (no node prefix: rcl parses no wildcard in one) loses to a params file's entry
      under the node's own name, wherever the two stand on the command line;
    - a rule for this node (``-p name:param:=value``) giving another type than its params file's entry is
      dropped for that entry;
    - in a namespace rcl applies no rule for the node by its name (and cannot parse its full name in one)."""
    plain = namespace == '/'
    fqn = name if plain else f'{namespace.rstrip("/")}/{name}'
    where = (f'give it for this node: -p {name}:{{}}:={{}}' if plain else
             f'give it in a params file under {fqn}: (ros__parameters; rcl cannot parse -p {fqn}:{{}}:=…)')
    reasons = []
    last = {(node, param): raw for node, param, raw in rules(argv)}   # (a rule given twice: rcl keeps the last)
    for (node, param), raw in last.items():
        if node and node == default_name != name:
            reasons.append(f'-p {node}:{param}:={raw} does not reach {fqn}: the node is renamed (-r __node:={name}), '
                           'and rcl applies a -p rule by the name in effect; ' + where.format(param, raw))
        elif node == '' and param in values and not _same(values[param], typed(raw)):
            reasons.append(f'-p {param}:={raw} does not take effect: a value for {fqn} itself ({param}: '
                           f'{values[param]!r}, from a params file{f" or a -p {name}:{param}" if plain else ""}) '
                           'wins over one given for every node; ' + where.format(param, raw))
        elif node == name and not plain:
            reasons.append(f'-p {node}:{param}:={raw} does not reach {fqn}: rcl applies a -p rule for a node '
                           f'outside a namespace only; ' + where.format(param, raw))
        elif node == name and param in values and not _same(values[param], typed(raw)):
            reasons.append(f'-p {node}:{param}:={raw} does not take effect: {fqn} has {param}: {values[param]!r} '
                           '(rcl drops a -p rule whose type differs from the params file\'s entry)')
    return reasons


def unreached_sections(name: str, namespace: str, argv, default_name: str) -> list:
    """The parameters files of ``argv`` with a section for the node's name in the code, ``default_name``, when
    a remapping renamed it (rcl applies a section by the name in effect: those values do not reach it)."""
    if not default_name or default_name == name:
        return []
    keys = {default_name, f'/{default_name}', f'{namespace.rstrip("/")}/{default_name}'}
    found = []
    for path in params_files(argv):
        try:
            data = yaml.safe_load(Path(path).read_text())
        except (OSError, yaml.YAMLError):   # (rcl refuses such a file itself)
            continue
        if isinstance(data, dict) and keys & set(data):
            found.append(path)
    return found


def ros_options(argv, names) -> list:
    """The value of each option in ``names`` (e.g. '-p', '--param') in the --ros-args sections of ``argv``."""
    found, ros, args = [], False, iter(argv)
    for arg in args:
        if arg in ('--ros-args', '--'):
            ros = arg == '--ros-args'
        elif ros and arg in names:
            found.append(next(args, ''))
    return found


def params_files(argv) -> list:
    """The ``--params-file`` paths in the --ros-args sections of ``argv``."""
    return ros_options(argv, ('--params-file',))


def rules(argv) -> list:
    """(node ('' if none), name, value as written) of each ``-p``/``--param`` rule in the --ros-args sections
    of ``argv``."""
    found = []
    for rule in ros_options(argv, ('-p', '--param')):
        target, assign, raw = rule.partition(':=')
        node, _, name = target.rpartition(':')
        if assign:
            found.append((node, name, raw))
    return found


def _same(a, b) -> bool:
    """a == b, with NaN equal to NaN (also in lists)."""
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(map(_same, a, b))
    return a == b or all(isinstance(v, float) and math.isnan(v) for v in (a, b))


__all__ = ['load', 'ParameterError']
