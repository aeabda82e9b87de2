"""sim_node: the MuJoCo simulator on ROS 2.

Publishes joint_states (stamped with sim time) and clock, applies effort_controller/commands with
zero-order hold, serves ~/reset, and takes ~/push disturbances. Every name is relative or private: in the
default namespace /joint_states, /clock, ...; under ``-r __ns:=/robot1`` /robot1/joint_states and
/robot1/clock (each simulator has a time of its own: the robot's other nodes follow it with
``-r /clock:=/robot1/clock``, see README "Many robots"). The stepping runs on its own thread,
paced by ``real_time_factor``. A diff-drive base also publishes odom (nav_msgs/Odometry, frame odom,
child base_link) and takes cmd_vel (geometry_msgs/TwistStamped, or Twist with cmd_vel_stamped false),
turned into wheel speeds by the core; the same timeout and bad-input rules as the effort commands.
"""
import os
import threading

from geometry_msgs.msg import WrenchStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from nmpc_ros.config import Param, non_negative, positive, resolve
from nmpc_ros.nodes.configured_node import DEPTH_1, ConfiguredNode
from nmpc_ros.nodes.messages import time_msg
from nmpc_ros.nodes.runner import main_for
from nmpc_ros.priority import NICE, set_priority
from nmpc_ros.throttle import Throttle

from . import mobile
from .sim import CommandError, Pacer, Simulator

TICK_S = 0.002  # the simulation advances (and takes commands) in ticks of this much sim time [s]

SCHEMA = [
    Param('robot', 'str', '', 'robot name (informational here)'),
    Param('mjcf', 'str', None, 'MJCF model file, absolute or relative to the config folder'),
    Param('real_time_factor', 'float', 1.0, 'sim seconds per wall second; 0 = as fast as possible', non_negative),
    Param('publish_rate', 'float', 100.0, '/joint_states rate [Hz of sim time]', positive),
    Param('clock_rate', 'float', 100.0, '/clock rate [Hz of sim time]', positive),
    Param('command_timeout', 'float', 0.5, 'efforts drop to zero this long after the last command [s]', positive),
    Param('initial_qpos', 'floats', [], 'initial joint positions, joint order (default zeros)'),
    Param('initial_qvel', 'floats', [], 'initial joint velocities, joint order (default zeros)'),
    Param('body_mass_scale', 'dict', {}, 'body_mass_scale.<body>: factor on that body\'s mass and inertia'),
    Param('push_body', 'str', '', 'body that ~/push acts on when its frame_id is empty (default: first body)'),
    Param('push_duration', 'float', 0.2, 'how long a ~/push acts [s]', positive),
    Param('hold_until_command', 'bool', False, 'keep the robot at its initial state (time running) until the first '
          'command that is not all zeros (a launch clamp: a flying robot does not fall while its controller starts)'),
    NICE,   # the simulator stands in for the robot and its driver: a busy machine must not starve its states
] + mobile.SCHEMA

class SimNode(ConfiguredNode):
    def __init__(self):
        super().__init__('sim_node', SCHEMA)
        p = self.p
        set_priority(self, p['nice'])   # before its loop's thread starts
        self.sim = Simulator(resolve(p['mjcf']), p['initial_qpos'], p['initial_qvel'], p['command_timeout'],
                             {b: float(f) for b, f in p['body_mass_scale'].items()}, p['initial_pose'])
        self.publish_period = 1.0 / p['publish_rate']
        self.steps_per_tick = max(1, round(TICK_S / self.sim.timestep))  # a command applies within a tick
        self.clock_period, self.next_clock = 1.0 / p['clock_rate'], 0.0
        self.push_body = p['push_body'] or self.sim.model.body(1).name
        self.push_duration = p['push_duration']
        self.lock = threading.Lock()
        self.pacer = Pacer(p['real_time_factor'])
        self.next_publish = 0.0
        self.warnings = Throttle(1.0)  # at most one warning a second per kind of bad input
        self.held = p['hold_until_command']

        self.state_pub = self.create_publisher(JointState, 'joint_states', DEPTH_1)
        self.clock_pub = self.create_publisher(Clock, 'clock', DEPTH_1)
        self.create_subscription(Float64MultiArray, 'effort_controller/commands', self.on_command, DEPTH_1)
        self.create_subscription(WrenchStamped, '~/push', self.on_push, 10)
        self.create_service(Trigger, '~/reset', self.on_reset)
        self.base = mobile.BaseIO(self, self.sim, self.lock) if self.sim.drive is not None else None

        self.running = True
        self.thread = threading.Thread(target=self.loop, name='sim_loop', daemon=True)
        self.thread.start()
        self.get_logger().info(
            f'{p["mjcf"]}: joints {", ".join(self.sim.joint_names)}, actuators {", ".join(self.sim.actuator_names)}, '
            f'timestep {self.sim.timestep} s, real_time_factor {p["real_time_factor"]}; nice {os.getpriority(os.PRIO_PROCESS, 0)}')

    def loop(self):
        while self.running:
            with self.lock:
                unstable = self.sim.instabilities
                self.sim.step(self.steps_per_tick)
                if self.sim.instabilities != unstable:
                    self.get_logger().warn(f'the simulation became unstable at {self.sim.time:.3f} s (MuJoCo: a '
                                           'huge position, velocity or acceleration, e.g. from a push too strong for '
                                           'the model): restarted from the initial state', throttle_duration_sec=1.0)
                if self.held:
                    self.sim.reset()
                t = self.sim.time
                state = None
                if t >= self.next_publish - 1e-9:
                    state = self.sim.state()
                    self.next_publish = max(self.next_publish + self.publish_period, t)
            if t >= self.next_clock - 1e-9:
                self.clock_pub.publish(Clock(clock=time_msg(t)))
                self.next_clock = max(self.next_clock + self.clock_period, t)
            if state is not None:
                msg = JointState(name=list(state.names), position=state.position.tolist(),
                                 velocity=state.velocity.tolist(), effort=state.effort.tolist())
                msg.header.stamp = time_msg(state.t)
                self.state_pub.publish(msg)
                if self.base:
                    self.base.publish(state.t)
            self.pacer.wait(t)

    def on_command(self, msg: Float64MultiArray):
        try:
            with self.lock:
                self.sim.set_command(msg.data)
                if self.held and any(msg.data):
                    self.held = False
                    self.get_logger().info(f'released from the initial state by the first command at {self.sim.time:.3f} s')
        except CommandError as e:
            self.warn(f'command {e.kind}', f'rejected command: {e}')

    def on_push(self, msg: WrenchStamped):
        f, tq = msg.wrench.force, msg.wrench.torque
        body = msg.header.frame_id or self.push_body
        try:
            with self.lock:
                self.sim.push(body, [f.x, f.y, f.z], [tq.x, tq.y, tq.z], self.push_duration)
            self.get_logger().info(f'push on {body}: force [{f.x}, {f.y}, {f.z}] N for {self.push_duration} s')
        except ValueError as e:
            self.warn('push', f'rejected push: {e}')

    def warn(self, kind: str, message: str):
        if self.warnings.ready(kind):
            self.get_logger().warn(message)

    def on_reset(self, request, response):
        with self.lock:
            self.sim.reset()
            self.next_publish = self.sim.time
            self.pacer.restart(self.sim.time)
        response.success = True
        response.message = f'reset to the initial state at sim time {self.sim.time:.3f} s'
        return response

    def close(self):
        self.running = False
        self.thread.join(timeout=2.0)


main = main_for(SimNode)
