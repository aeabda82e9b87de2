"""sim_node's ROS side of a diff-drive base: odom out, cmd_vel in, names relative to the node's namespace
(the conversions only; the kinematics are in the core, Simulator.set_twist)."""
from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry

from nmpc_ros.config import Param
from nmpc_ros.nodes.configured_node import DEPTH_1
from nmpc_ros.nodes.messages import time_msg

from .sim import CommandError

SCHEMA = [
    Param('initial_pose', 'floats', [], 'a mobile base\'s initial [x, y, yaw] (m, m, rad; [] = as in the MJCF)'),
    Param('cmd_vel_stamped', 'bool', True, '/cmd_vel is geometry_msgs/TwistStamped (false: Twist)'),
    Param('base_frame', 'str', 'base_link', 'the base\'s frame: /odom child, and the /cmd_vel frame ("" accepted too)'),
    Param('odom_frame', 'str', 'odom', 'frame of /odom\'s pose'),
]


class BaseIO:
    """Publishes the base's odom with every joint_states and applies cmd_vel; ``lock`` guards ``sim``."""

    def __init__(self, node, sim, lock):
        self.node, self.sim, self.lock, p = node, sim, lock, node.p
        self.base_frame, self.odom_frame = p['base_frame'], p['odom_frame']
        self.pub = node.create_publisher(Odometry, 'odom', DEPTH_1)
        stamped = p['cmd_vel_stamped']
        self.topic = node.create_subscription(TwistStamped if stamped else Twist, 'cmd_vel',
                                              self.on_twist_stamped if stamped else self.on_twist, DEPTH_1).topic_name

    def publish(self, stamp: float):
        with self.lock:
            b = self.sim.base_state()
        msg = Odometry()
        msg.header.stamp, msg.header.frame_id, msg.child_frame_id = time_msg(stamp), self.odom_frame, self.base_frame
        pose, twist = msg.pose.pose, msg.twist.twist
        pose.position.x, pose.position.y, pose.position.z = (float(v) for v in b.position)
        o = pose.orientation
        o.w, o.x, o.y, o.z = (float(v) for v in b.quaternion)
        twist.linear.x, twist.linear.y, twist.linear.z = (float(v) for v in b.linear)
        twist.angular.x, twist.angular.y, twist.angular.z = (float(v) for v in b.angular)
        self.pub.publish(msg)

    # (one logging call site per kind of fault: rclpy throttles per call site)
    def on_twist_stamped(self, msg: TwistStamped):
        if msg.header.frame_id not in ('', self.base_frame):
            self.node.get_logger().warn(f'rejected {self.topic}: frame {msg.header.frame_id!r}, expected '
                                        f'{self.base_frame!r} (or empty); the previous command stays',
                                        throttle_duration_sec=1.0)
            return
        self.on_twist(msg.twist)

    def on_twist(self, twist: Twist):
        try:
            with self.lock:
                self.sim.set_twist(twist.linear.x, twist.angular.z)
        except CommandError as e:
            self.node.get_logger().warn(f'rejected {self.topic}: {e}; the previous command stays',
                                        throttle_duration_sec=1.0)
