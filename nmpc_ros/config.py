"""Robot configuration: locating ``config/``, reading ``<robot>.yaml``, validating parameters.

A robot's YAML is a ROS 2 parameters file (``node: {ros__parameters: {...}}``, ``/**`` for all nodes),
so ``--params-file`` gives it to the nodes unchanged. The same schema validates it whether the values
come from the ROS parameter server (nodes) or straight from the file (CLI, benchmarks, tests).
"""
import math
import os
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Optional

import yaml

PACKAGE = 'nmpc_ros'


class ParameterError(ValueError):
    """One or more parameters are missing, mistyped or out of range; the message lists each."""


CONFIG_ENV = 'NMPC_ROS_CONFIG'


def config_dir() -> Path:
    """The ``config/`` folder: $NMPC_ROS_CONFIG if set (``make`` sets it to the checkout's), else the source
    tree's when this module runs from a checkout, else the installed share (<prefix>/share/nmpc_ros/config)."""
    if os.environ.get(CONFIG_ENV):
        folder = Path(os.environ[CONFIG_ENV])
        if not folder.is_dir():
            raise FileNotFoundError(f'{CONFIG_ENV}={folder}: no such folder')
        return folder
    checkout = Path(__file__).resolve().parents[1]
    if (checkout / 'package.xml').is_file() and (checkout / 'config').is_dir():
        return checkout / 'config'
    prefixes = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p] + [sys.prefix]
    for prefix in prefixes:
        share = Path(prefix) / 'share' / PACKAGE / 'config'
        if share.is_dir():
            return share
    raise FileNotFoundError(f'no {PACKAGE} config folder in the source tree or under {prefixes}')


def robot_file(robot: str) -> Path:
    """Path of ``config/<robot>.yaml``; a clear error names the robots that exist."""
    path = config_dir() / f'{robot}.yaml'
    if not path.is_file():
        known = sorted(p.stem for p in config_dir().glob('*.yaml'))
        raise ParameterError(f'unknown robot {robot!r}: no {path}; known robots: {", ".join(known)}')
    return path


def resolve(path: str, name: str = 'mjcf') -> Path:
    """The existing file that parameter ``name`` gives as ``path``: absolute, or relative to the config
    folder. Raises ParameterError if there is no such file."""
    p = Path(path)
    p = p if p.is_absolute() else config_dir() / p
    if not p.is_file():
        raise ParameterError(f'{name}: no such file {p}')
    return p


def flatten(tree: dict, prefix: str = '') -> dict:
    """Nested dicts to dotted names, the way ROS 2 reads a parameters file."""
    flat = {}
    for key, value in tree.items():
        name = f'{prefix}{key}'
        if isinstance(value, dict):
            flat.update(flatten(value, name + '.'))
        else:
            flat[name] = value
    return flat


def typed(raw: str):
    """A -p rule's value as rcl types it: YAML, with a number in exponent form (1e-8, also inside a list) a
    double, which PyYAML's YAML 1.1 reads as a string."""
    try:
        value = yaml.safe_load(raw)
    except yaml.YAMLError:
        return raw

    def number(v):
        if isinstance(v, str):
            try:
                return float(v)
            except ValueError:
                return v
        return v
    return [number(v) for v in value] if isinstance(value, list) else number(value)


def _load(path) -> dict:
    with open(path) as f:
        return yaml.safe_load(f) or {}


def has_section(path, node: str) -> bool:
    """Whether the parameters file has a section of its own for ``node``."""
    return node in _load(path)


def node_values(path, node: str) -> dict:
    """The flat parameter values a node named ``node`` gets from the file: ``/**`` then its own section."""
    doc = _load(path)
    values = {}
    for section in ('/**', node, '/' + node):
        values.update(flatten((doc.get(section) or {}).get('ros__parameters', {})))
    return values


@dataclass(frozen=True)
class Param:
    """One parameter. kind: float, int, str, bool, floats, strs; or dict for a ``name.*`` group.

    default None means required. check(value) returns an error text or None. nan_ok lets NaN through
    (where NaN means "free", e.g. a goal component).
    """

    name: str
    kind: str
    default: Any
    doc: str
    check: Optional[Callable[[Any], Optional[str]]] = None
    nan_ok: bool = False


def positive(v):
    return None if v > 0 else 'must be > 0'


def non_negative(v):
    return None if v >= 0 else 'must be >= 0'


def one_of(*choices):
    return lambda v: None if v in choices else f'must be one of {", ".join(choices)}'


def sections(*names):
    """A group's check: each entry's first name component (``<section>.<option>``) is one of ``names``."""
    def check(group: dict):
        unknown = sorted({k.split('.')[0] for k in group} - set(names))
        return f'no section {", ".join(unknown)} (sections: {", ".join(names)})' if unknown else None
    return check


def _coerce(kind: str, value):
    """Value converted to ``kind``, or raise TypeError."""
    if kind == 'float':
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise TypeError('a number')
        return float(value)
    if kind == 'int':
        if isinstance(value, bool) or not isinstance(value, int):
            raise TypeError('an integer')
        return value
    if kind == 'bool':
        if not isinstance(value, bool):
            raise TypeError('true or false')
        return value
    if kind == 'str':
        if not isinstance(value, str):
            raise TypeError('a string')
        return value
    if kind == 'floats':
        if not isinstance(value, (list, tuple)) or any(isinstance(v, bool) or not isinstance(v, (int, float))
                                                        for v in value):
            raise TypeError('a list of numbers')
        return [float(v) for v in value]
    if kind == 'strs':
        if not isinstance(value, (list, tuple)) or any(not isinstance(v, str) for v in value):
            raise TypeError('a list of strings')
        return list(value)
    raise ValueError(f'unknown parameter kind {kind!r}')


def validate(schema, values: dict, ignore=()) -> dict:
    """Checked, typed parameters from flat ``values``: a dict name -> value, groups as nested dicts.

    Unknown names are errors (they are usually typos), except those starting with a prefix in ``ignore``.
    Raises ParameterError listing every problem at once.
    """
    out, errors = {}, []
    groups = [p.name for p in schema if p.kind == 'dict']
    for name in values:
        known = name in {p.name for p in schema} or any(name.startswith(g + '.') for g in groups)
        if not known and not any(name == i or name.startswith(i) for i in ignore):
            errors.append(f'unknown parameter {name!r}')
    for p in schema:
        if p.kind == 'dict':
            if p.name in values:
                errors.append(f'{p.name}: a group; give its entries as {p.name}.<name> (got {values[p.name]!r})')
            out[p.name] = dict(p.default or {})
            out[p.name].update({k[len(p.name) + 1:]: v for k, v in values.items() if k.startswith(p.name + '.')})
            problem = p.check(out[p.name]) if p.check else None
            if problem:
                errors.append(f'{p.name}: {problem}')
            continue
        if p.name not in values and p.default is None:
            errors.append(f'{p.name}: required ({p.doc})')
            continue
        raw = values.get(p.name, p.default)
        try:
            value = _coerce(p.kind, raw)
        except TypeError as e:
            errors.append(f'{p.name}: must be {e}, got {raw!r}')
            continue
        if not p.nan_ok and p.kind in ('float', 'floats') and any(math.isnan(v) for v in (value if p.kind == 'floats' else [value])):
            errors.append(f'{p.name}: NaN is not allowed')
            continue
        problem = p.check(value) if p.check else None
        if problem:
            errors.append(f'{p.name}: {problem}, got {raw!r}')
            continue
        out[p.name] = value
    if errors:
        raise ParameterError('invalid parameters: ' + '; '.join(errors))
    return out


def unflatten(flat: dict) -> dict:
    """Dotted names back to nested dicts: {'ipopt.max_iter': 100} -> {'ipopt': {'max_iter': 100}}."""
    tree = {}
    for name, value in flat.items():
        node = tree
        *parents, leaf = name.split('.')
        for key in parents:
            node = node.setdefault(key, {})
        node[leaf] = value
    return tree
