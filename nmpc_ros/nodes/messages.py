"""Conversions between ROS messages and numpy arrays."""
from builtin_interfaces.msg import Duration, Time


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
