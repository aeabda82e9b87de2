"""Recording a closed-loop run from the topics, in the launcher's process (a background-spun node)."""
import threading
import time

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from rcl_interfaces.msg import ParameterEvent
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import parameter_value_to_python
from rclpy.signals import SignalHandlerOptions
from rclpy.qos import DurabilityPolicy, QoSProfile, qos_profile_parameter_events
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory

from ..nodes import robot_io
from ..nodes.messages import status_name, trajectory_arrays
from .graph import cli_node

DEPARTED_S = 1.0   # [s] close() waits this long at most for the stopped nodes to leave the graph


class Recorder:
    """Keeps joint_states (as model states), effort_controller/commands (odom and cmd_vel for a mobile
    base, see robot_io), the controller's per-step solve times from /diagnostics, the planner's last
    plan (t, x, u) (``plan``) and each setpoint the controller took while running (``setpoints``: (sim time
    [s], state (nx,)), from /parameter_events: a ``ros2 param set`` or a ~/setpoint message, the current value
    set again too), all of the robot in ``namespace`` ('' or e.g. '/robot1'). Commands carry no stamp: their
    arrival times are mapped to sim time through the states' stamps against their own arrival times (a
    straight-line fit; the sim is paced)."""

    def __init__(self, model, namespace: str = ''):
        self.model = model
        self.control_status = status_name(namespace, 'nmpc_node', 'control')
        self.t, self.x, self.arrived, self.tu, self.u = [], [], [], [], []
        self.solve_times, self.reports, self.plan, self.setpoints = [], [], None, []
        self.controller = f'{namespace.rstrip("/")}/nmpc_node'   # its full name, as parameter events give it
        self.acting = False   # a command other than all zeros (the safe command while starting) has come
        self.acting_since = None   # sim time [s] of the latest state when it came
        self.recording = True
        self.io = robot_io.for_model(model)
        self.context = rclpy.Context()
        rclpy.init(context=self.context, signal_handler_options=SignalHandlerOptions.NO)  # the launcher owns Ctrl-C
        self.node = cli_node('recorder', context=self.context, namespace=namespace)
        self.node.create_subscription(self.io.state_type, self.io.state_topic, self.on_state, 100)
        self.node.create_subscription(self.io.command_type, self.io.command_topic, self.on_command, 100)
        self.node.create_subscription(JointTrajectory, 'planner_node/trajectory', self.on_plan,
                                      QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self.on_diagnostics, 100)
        self.node.create_subscription(ParameterEvent, '/parameter_events', self.on_parameter_event,
                                      qos_profile_parameter_events)
        self.push_pub = self.node.create_publisher(WrenchStamped, 'sim_node/push', 10)
        self.reset_client = self.node.create_client(Trigger, 'sim_node/reset')
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    def on_state(self, msg):
        if not self.recording:
            return
        try:
            stamp, x = self.io.state(msg)
        except ValueError:
            return
        self.arrived.append(time.monotonic())
        self.t.append(stamp)
        self.x.append(x)

    def on_command(self, msg):
        if not self.recording:
            return
        self.tu.append(time.monotonic())
        self.u.append(self.io.command_values(msg))
        if not self.acting and np.any(self.u[-1]):
            self.acting, self.acting_since = True, self.sim_time()

    def on_plan(self, msg):
        try:
            self.plan = trajectory_arrays(msg)
        except ValueError:   # a malformed plan: the controller refuses it (and says so) too
            self.plan = None

    def on_diagnostics(self, msg):
        if not self.recording:
            return
        for status in msg.status:
            if status.name == self.control_status:
                values = {kv.key: kv.value for kv in status.values}
                self.reports.append((int.from_bytes(status.level, 'little'), status.message, values))
                self.solve_times += [float(v) for v in values.get('solve_times_ms', '').split()]

    def on_parameter_event(self, msg):
        if not self.recording or msg.node != self.controller:
            return
        for change in msg.changed_parameters:
            if change.name == 'setpoint':
                self.setpoints.append((self.sim_time(), np.asarray(parameter_value_to_python(change.value), float)))

    def push(self, force):
        """Ask the simulator for a push with ``force`` (3,) [N] on its default body."""
        msg = WrenchStamped()
        msg.wrench.force.x, msg.wrench.force.y, msg.wrench.force.z = (float(f) for f in force)
        self.push_pub.publish(msg)

    def reset_sim(self):
        """Ask the simulator to restart from its initial state (its ~/reset), without waiting."""
        self.reset_client.call_async(Trigger.Request())

    def status(self) -> str:
        """The controller's latest control status on /diagnostics: its message, after 'WARN: ' or 'ERROR: '."""
        if not self.reports:
            return 'none on /diagnostics yet'
        level, message, _ = self.reports[-1]
        return {1: 'WARN: ', 2: 'ERROR: '}.get(level, '') + message

    @staticmethod
    def wait_for(condition, timeout: float, give_up) -> bool:
        """Wait until ``condition()`` holds (True), or ``timeout`` s pass or ``give_up()`` holds (False)."""
        end = time.monotonic() + timeout
        while not condition() and time.monotonic() < end and not give_up():
            time.sleep(0.05)
        return bool(condition())

    def sim_time(self) -> float:
        """Stamp of the latest state [s]."""
        return self.t[-1] if self.t else 0.0

    def arrays(self):
        """(t (M,), x (M, nx), tu (K,), u (K, nu)) recorded so far, times in sim seconds; commands
        from before the first state are left out."""
        t, wall = np.array(self.t), np.array(self.arrived)
        u = np.array(self.u, dtype=float).reshape(-1, self.model.nu)
        if len(t) < 2:
            return t, np.array(self.x).reshape(-1, self.model.nx), np.zeros(0), np.zeros((0, self.model.nu))
        rate, offset = np.polyfit(wall, t, 1)
        tu = rate * np.array(self.tu) + offset
        keep = tu >= t[0]
        return t, np.array(self.x), tu[keep], u[keep]

    def freeze(self):
        """Record nothing more (when the launch decides to stop: the summary judges the run, not the nodes'
        stopping one after the other)."""
        self.recording = False

    def close(self, departed=()):
        """Destroy the node once the nodes ``departed`` ((name, namespace) pairs) are gone from the graph, up
        to DEPARTED_S: deleting this participant while their endpoints are being removed is where Fast DDS
        2.14 can spin for ever."""
        end = time.monotonic() + DEPARTED_S
        while set(departed) & set(self.node.get_node_names_and_namespaces()) and time.monotonic() < end:
            time.sleep(0.02)
        self.executor.shutdown()
        self.thread.join(timeout=2.0)
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)
