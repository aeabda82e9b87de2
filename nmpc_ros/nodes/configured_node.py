"""The base of every node: parameters from a schema, and the QoS profiles the contracts use."""
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile

from . import parameters

DEPTH_1 = QoSProfile(depth=1)  # state and commands: only the latest matters
LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)  # the last plan, for late joiners


class ConfiguredNode(Node):
    """A node whose parameters (``self.p``) are validated against ``schema`` at start-up.

    Raises ParameterError naming every bad parameter (the runner turns it into exit code 2).
    """

    def __init__(self, name: str, schema):
        super().__init__(name, allow_undeclared_parameters=True, automatically_declare_parameters_from_overrides=True)
        self.p = parameters.load(self, schema)
