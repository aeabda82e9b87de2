"""Where a robot's state comes from and where its commands go, chosen by its model: the conversions
between those messages and the controller's state x (nx,) and command u (nu,).

Joints (every robot but a mobile base): joint_states in, effort_controller/commands out.
A diff-drive base (the unicycle): odom in (x = [x, y, yaw]), cmd_vel out (TwistStamped: u = [v, omega]).
The names are relative: in the default namespace /joint_states etc., under ``__ns:=/robot1``
/robot1/joint_states; messages name the resolved topic (a publisher's or subscription's ``topic_name``).
"""
import math

import numpy as np
from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from .messages import seconds


class JointIO:
    state_type, state_topic = JointState, 'joint_states'
    command_type, command_topic = Float64MultiArray, 'effort_controller/commands'
    stamped = False   # the command carries no stamp

    def __init__(self, model):
        self.model = model

    def state(self, msg: JointState):
        """(stamp [s], x (nx,)); raises ValueError naming what is wrong."""
        return seconds(msg.header.stamp), self.model.state_from_joints(msg.name, msg.position, msg.velocity)

    def command(self, u, stamp=None, out: Float64MultiArray = None) -> Float64MultiArray:
        """The command message for u (nu,) (no stamp); ``out``: a message made by this call before, filled in
        place (no allocation on the control step)."""
        if out is None:
            return Float64MultiArray(data=[float(v) for v in u])
        for i, v in enumerate(u):
            out.data[i] = v
        return out

    def command_values(self, msg) -> list:
        return list(msg.data)


class MobileIO:
    state_type, state_topic = Odometry, 'odom'
    command_type, command_topic = TwistStamped, 'cmd_vel'
    stamped = True
    BASE_FRAME = 'base_link'

    def __init__(self, model):
        self.model = model

    def state(self, msg: Odometry):
        """(stamp [s], [x, y, yaw]) of the base; raises ValueError for a non-finite pose."""
        p, q = msg.pose.pose.position, msg.pose.pose.orientation
        yaw = math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z))
        x = [p.x, p.y, yaw]
        if not all(math.isfinite(v) for v in x + [q.w, q.x, q.y, q.z]):
            raise ValueError(f'non-finite pose: position {[p.x, p.y, p.z]}, orientation {[q.w, q.x, q.y, q.z]}')
        return seconds(msg.header.stamp), np.array(x)

    def command(self, u, stamp, out: TwistStamped = None) -> TwistStamped:
        """The command message for u = [v, omega] stamped ``stamp``; ``out``: one to fill in place."""
        msg = TwistStamped() if out is None else out
        msg.header.stamp, msg.header.frame_id = stamp, self.BASE_FRAME
        msg.twist.linear.x, msg.twist.angular.z = float(u[0]), float(u[1])
        return msg

    def command_values(self, msg) -> list:
        return [msg.twist.linear.x, msg.twist.angular.z]


def for_model(model):
    """The state source and command sink of ``model``."""
    return (MobileIO if model.name == 'unicycle' else JointIO)(model)
