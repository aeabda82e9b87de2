"""The base of every node: parameters from a schema, and the QoS profiles the contracts use."""
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile

from ..config import validate
from . import parameters
from .messages import status_name

DEPTH_1 = QoSProfile(depth=1)  # state and commands: only the latest matters
LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)  # the last plan, for late joiners


class ConfiguredNode(Node):
    """A node whose parameters (``self.p``) are validated against ``schema`` at start-up.

    Raises ParameterError naming every bad parameter (the runner turns it into exit code 2). At run time
    (``ros2 param set``) only the parameters in ``self.live`` may change: {name: apply(value)}, checked
    against the schema first, and ``apply`` may refuse with a ValueError; every other change is refused
    with the reason, never accepted and ignored. A live member of a group parameter (e.g.
    solver_options.fatrop.fatrop.max_iter) is checked by its ``apply`` alone. ROS's own parameters
    (use_sim_time ...) are left to rclpy, except those in ``FIXED``, refused while the node runs.
    """

    FIXED = ()

    def __init__(self, name: str, schema):
        super().__init__(name, allow_undeclared_parameters=True)
        parameters.declare_overrides(self, schema)
        self.p = parameters.load(self, schema, name)
        self.schema = {p.name: p for p in schema}
        self.live = {}
        self.add_on_set_parameters_callback(self._on_set_parameters)

    def status_name(self, what: str) -> str:
        """The name of this node's /diagnostics status about ``what`` (messages.status_name)."""
        return status_name(self.get_namespace(), self.get_name(), what)

    def _on_set_parameters(self, changes) -> SetParametersResult:
        checked = []
        for change in changes:
            name = change.name
            if name.startswith(parameters.ROS_OWN) and name not in self.FIXED:
                continue
            if name not in self.live:
                live = ', '.join(sorted(self.live)) or 'none'
                known = name in self.schema or name in self.FIXED or \
                    any(name.startswith(g + '.') for g, p in self.schema.items() if p.kind == 'dict')
                return SetParametersResult(successful=False, reason=(
                    f'{name} is read-only while {self.get_name()} runs (set it at start-up)' if known else
                    f'{name}: no such parameter of {self.get_name()}') + f'; parameters that can change live: {live}')
            value = change.value
            value = list(value) if hasattr(value, 'tolist') or isinstance(value, tuple) else value
            try:  # a member of a group parameter (solver_options.*) is checked by its handler
                checked.append((name, validate([self.schema[name]], {name: value})[name] if name in self.schema
                                else value))
            except ValueError as e:
                return SetParametersResult(successful=False, reason=str(e))
        try:
            for name, value in checked:
                self.live[name](value)
                if name in self.schema:
                    self.p[name] = value
        except ValueError as e:
            return SetParametersResult(successful=False, reason=str(e) if str(e).startswith(name) else f'{name}: {e}')
        return SetParametersResult(successful=True)
