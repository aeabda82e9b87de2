"""Conversions between ROS messages and numpy arrays."""
import numpy as np
from builtin_interfaces.msg import Duration, Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint


def time_msg(seconds: float) -> Time:
    """builtin_interfaces/Time from seconds."""
    ns = int(round(seconds * 1e9))
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def duration_msg(seconds: float) -> Duration:
    """builtin_interfaces/Duration from seconds."""
    ns = int(round(seconds * 1e9))
    return Duration(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def seconds(stamp) -> float:
    """Seconds from a Time or Duration message."""
    return stamp.sec + stamp.nanosec * 1e-9


def trajectory_msg(joint_names, t, x, u, stamp=None):
    """trajectory_msgs/JointTrajectory: per point positions x[:, :nq], velocities x[:, nq:], effort u.

    t (M,) [s] from the start, x (M, 2 nq), u (M, nu) (effort holds the controls in actuator order).
    """
    nq = len(joint_names)
    msg = JointTrajectory(joint_names=list(joint_names))
    if stamp is not None:
        msg.header.stamp = stamp
    for ti, xi, ui in zip(t, np.asarray(x, float), np.asarray(u, float)):
        msg.points.append(JointTrajectoryPoint(positions=xi[:nq].tolist(), velocities=xi[nq:].tolist(),
                                               effort=ui.tolist(), time_from_start=duration_msg(float(ti))))
    return msg


def trajectory_arrays(msg):
    """(t (M,), x (M, 2 nq), u (M, nu)) from a JointTrajectory written by ``trajectory_msg``."""
    t = np.array([seconds(p.time_from_start) for p in msg.points])
    x = np.array([list(p.positions) + list(p.velocities) for p in msg.points])
    u = np.array([list(p.effort) for p in msg.points])
    return t, x, u


LEVELS = {'OK': DiagnosticStatus.OK, 'WARN': DiagnosticStatus.WARN, 'ERROR': DiagnosticStatus.ERROR,
          'STALE': DiagnosticStatus.STALE}


def diagnostics(name: str, level: str, message: str, values: dict, stamp=None, hardware_id: str = ''):
    """diagnostic_msgs/DiagnosticArray with one status; values are shown as key/value strings."""
    status = DiagnosticStatus(level=LEVELS[level], name=name, message=message, hardware_id=hardware_id,
                              values=[KeyValue(key=str(k), value=str(v)) for k, v in values.items()])
    msg = DiagnosticArray(status=[status])
    if stamp is not None:
        msg.header.stamp = stamp
    return msg
