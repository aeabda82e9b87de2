"""visualization_msgs/MarkerArray of what the controller intends, for RViz or Foxglove: the path of one point
of the robot along the predicted horizon (namespace ``predicted``) and along the plan it follows (``plan``).

The point is the centre of mass of the MJCF's last body (the cart-pole's pole tip, the pendulum's bob, a
planar robot's body), placed by MuJoCo's forward kinematics in the MJCF world frame (``frame_id`` world, m).
"""
import mujoco
import numpy as np
from geometry_msgs.msg import Point
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

FRAME = 'world'
LINE_WIDTH = 0.01   # m
COLORS = {'predicted': ColorRGBA(r=0.1, g=0.7, b=0.2, a=1.0), 'plan': ColorRGBA(r=0.2, g=0.3, b=0.9, a=0.8)}


class Markers:
    """Paths of the MJCF file ``mjcf``'s last body's centre of mass for trajectories of states (M, nx)."""

    def __init__(self, mjcf):
        self.model = mujoco.MjModel.from_xml_path(str(mjcf))
        self.data = mujoco.MjData(self.model)
        self.body = self.model.nbody - 1
        self._plan = (None, [])   # (the plan's states, their points): a plan is drawn from its samples once

    def points(self, x) -> list:
        """geometry_msgs/Point of the body's centre of mass for each state row of x (M, nx)."""
        out = []
        for q in np.atleast_2d(x)[:, :self.model.nq]:
            self.data.qpos[:] = q
            mujoco.mj_kinematics(self.model, self.data)
            out.append(Point(x=float(self.data.xipos[self.body][0]), y=float(self.data.xipos[self.body][1]),
                             z=float(self.data.xipos[self.body][2])))
        return out

    def msg(self, stamp, predicted_x, plan_x=None) -> MarkerArray:
        """The predicted states (N+1, nx) and, if given, the plan's states (M, nx) as LINE_STRIPs at ``stamp``."""
        if plan_x is not None and self._plan[0] is not plan_x:
            self._plan = (plan_x, self.points(plan_x))
        paths = {'predicted': self.points(predicted_x)}
        if plan_x is not None:
            paths['plan'] = self._plan[1]
        markers = []
        for ns, points in paths.items():
            m = Marker(ns=ns, id=0, type=Marker.LINE_STRIP, action=Marker.ADD, points=points, color=COLORS[ns])
            m.header.frame_id, m.header.stamp = FRAME, stamp
            m.pose.orientation.w, m.scale.x = 1.0, LINE_WIDTH
            markers.append(m)
        return MarkerArray(markers=markers)
