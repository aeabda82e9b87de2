"""Conversions between ROS messages and numpy arrays."""
import numpy as np
from builtin_interfaces.msg import Duration, Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint


def _sec_nanosec(seconds: float) -> dict:
    ns = int(round(seconds * 1e9))
    return {'sec': ns // 1_000_000_000, 'nanosec': ns % 1_000_000_000}


def time_msg(seconds: float) -> Time:
    """builtin_interfaces/Time from seconds."""
    return Time(**_sec_nanosec(seconds))


def duration_msg(seconds: float) -> Duration:
    """builtin_interfaces/Duration from seconds."""
    return Duration(**_sec_nanosec(seconds))


def seconds(stamp) -> float:
    """Seconds from a Time or Duration message."""
    return stamp.sec + stamp.nanosec * 1e-9


def trajectory_msg(joint_names, t, x, u, stamp=None):
    """trajectory_msgs/JointTrajectory: per point positions x[:, :nq], velocities x[:, nq:], effort u.

    t (M,) [s] from the start, x (M, 2 nq) (or (M, nq): no velocities), u (M, nu) (effort holds the
    controls in actuator order).
    """
    x, u = np.asarray(x, float), np.asarray(u, float)
    return TrajectoryWriter(joint_names, len(t), x.shape[1] > len(joint_names), u.shape[1]).write(t, x, u, stamp)


class TrajectoryWriter:
    """One JointTrajectory of ``points`` points (as trajectory_msg writes them) rewritten in place by
    ``write``: no message objects are built per call, the values are copied into the points' arrays
    through numpy views (their lengths never change). The message is valid until the next write; a
    publish copies it."""

    def __init__(self, joint_names, points: int, velocities: bool, nu: int):
        self.shape = (list(joint_names), points, velocities, nu)
        self.nq = len(joint_names)
        self.msg = JointTrajectory(joint_names=list(joint_names))
        self.msg.points = [JointTrajectoryPoint(positions=[0.0] * self.nq, velocities=[0.0] * (self.nq * velocities),
                                                effort=[0.0] * nu) for _ in range(points)]
        self._views = [(np.frombuffer(pt.positions, float), np.frombuffer(pt.velocities, float),
                        np.frombuffer(pt.effort, float)) for pt in self.msg.points]
        self._t = None

    def write(self, t, x, u, stamp=None) -> JointTrajectory:
        """The message with t (points,) [s], x (points, nq or 2 nq), u (points, nu), stamp (a Time) if given."""
        if stamp is not None:
            self.msg.header.stamp = stamp
        nq = self.nq
        for (positions, velocities, effort), xi, ui in zip(self._views, x, u):
            positions[:], velocities[:], effort[:] = xi[:nq], xi[nq:], ui
        t = np.asarray(t, float)
        if self._t is None or not np.array_equal(t, self._t):  # (a horizon's are the same each step)
            for pt, ti in zip(self.msg.points, t):
                pt.time_from_start = duration_msg(float(ti))
            self._t = t.copy()
        return self.msg


def writer_for(writer, joint_names, t, x, u) -> TrajectoryWriter:
    """``writer`` (a TrajectoryWriter or None) if it writes (t, x, u) for ``joint_names`` (as
    TrajectoryWriter.write takes them), else a new TrajectoryWriter that does."""
    shape = (list(joint_names), len(t), x.shape[1] > len(joint_names), u.shape[1])
    return writer if writer is not None and writer.shape == shape else TrajectoryWriter(*shape)


def trajectory_arrays(msg):
    """(t (M,), x (M, 2 nq), u (M, nu)) from a JointTrajectory written by ``trajectory_msg``; x (M, nq)
    when no point has velocities (a kinematic model's plan).

    Raises ValueError if a point's positions, velocities or effort do not have the sizes of the others.
    """
    nq = len(msg.joint_names)
    sizes = {(len(p.positions), len(p.velocities), len(p.effort)) for p in msg.points}
    if len(sizes) > 1 or any(a != nq or b not in (0, nq) for a, b, _ in sizes):
        raise ValueError(f'trajectory points need {nq} positions and velocities (or none) each and one effort '
                         f'size; got (positions, velocities, effort) sizes {sorted(sizes)}')
    t = np.array([seconds(p.time_from_start) for p in msg.points])
    x = np.array([list(p.positions) + list(p.velocities) for p in msg.points]).reshape(len(t), -1)
    u = np.array([list(p.effort) for p in msg.points]).reshape(len(t), -1)
    return t, x, u


# WAIT (a normal start-up: safe command while waiting for a first state, plan or subscriber) is OK.
LEVELS = {'OK': DiagnosticStatus.OK, 'WAIT': DiagnosticStatus.OK, 'WARN': DiagnosticStatus.WARN,
          'ERROR': DiagnosticStatus.ERROR}


def status_name(namespace: str, node: str, what: str) -> str:
    """A node's /diagnostics status name: 'nmpc_node: control', or in a namespace ('/robot1')
    '/robot1/nmpc_node: control' (/diagnostics is global: the name tells the robots apart)."""
    return f'{namespace.rstrip("/")}/{node}: {what}' if namespace.strip('/') else f'{node}: {what}'


def diagnostics(name: str, level: str, message: str, values: dict, stamp=None):
    """diagnostic_msgs/DiagnosticArray with one status; values are shown as key/value strings."""
    status = DiagnosticStatus(level=LEVELS[level], name=name, message=message,
                              values=[KeyValue(key=str(k), value=str(v)) for k, v in values.items()])
    msg = DiagnosticArray(status=[status])
    if stamp is not None:
        msg.header.stamp = stamp
    return msg
