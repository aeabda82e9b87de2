"""Unicycle: the kinematic model of a differential-drive base, and the base's wheel kinematics.

State [x, y, theta] (m, m, rad; theta continuous, not wrapped), control [v, omega] (forward speed [m/s]
along the heading, yaw rate [rad/s]): x' = v cos theta, y' = v sin theta, theta' = omega. Wheel radius,
track (wheel separation) and wheel-speed limit come from the MJCF; the control box is the largest |v|
(both wheels at the limit) and |omega| (turning in place) the wheels allow. The wheels bound the pair
jointly: |v| + |omega| track / 2 <= radius * wheel_speed_max.
"""
from dataclasses import dataclass

import casadi as ca
import mujoco
import numpy as np

from . import mjcf
from .base import Model

WHEELS = ('wheel_left', 'wheel_right')
ACTUATORS = ('drive_left', 'drive_right')


@dataclass(frozen=True)
class DiffDrive:
    """Wheel geometry: radius [m], track [m] (distance between the wheel centres), wheel_speed_max [rad/s]."""

    radius: float
    track: float
    wheel_speed_max: float

    @property
    def v_max(self) -> float:
        return self.radius * self.wheel_speed_max

    @property
    def omega_max(self) -> float:
        return 2.0 * self.v_max / self.track

    def wheel_speeds(self, v: float, omega: float) -> np.ndarray:
        """[left, right] wheel speeds [rad/s] for body speed v [m/s] and yaw rate omega [rad/s], scaled down
        together (the commanded curvature kept) when one would exceed wheel_speed_max."""
        w = np.array([v - omega * self.track / 2, v + omega * self.track / 2]) / self.radius
        peak = np.max(np.abs(w))
        return w * (self.wheel_speed_max / peak) if peak > self.wheel_speed_max else w

    def wheel_load(self, v, omega):
        """(|v| + |omega| track / 2) / (radius wheel_speed_max): the faster wheel's share of its limit."""
        return (np.abs(v) + np.abs(omega) * self.track / 2) / self.v_max


def drive_of(m) -> DiffDrive:
    """The wheel geometry of the MJCF model ``m``: wheels named ``wheel_left``/``wheel_right`` (cylinders),
    velocity actuators ``drive_left``/``drive_right`` with a symmetric ctrlrange [rad/s]."""
    radius = [float(m.geom_size[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, w)][0]) for w in WHEELS]
    y = [mjcf.body_pos(m, w)[1] for w in WHEELS]
    lo, hi = mjcf.ctrl_limits(m)
    symmetric = np.all(np.isfinite(hi)) and np.allclose(-lo, hi[0]) and np.allclose(hi, hi[0])
    if not (np.isclose(radius[0], radius[1]) and symmetric):
        raise ValueError('diff-drive MJCF: both wheels need the same radius and one symmetric, finite ctrlrange')
    return DiffDrive(radius[0], float(abs(y[0] - y[1])), float(hi[0]))


def from_mjcf(m) -> Model:
    """The unicycle with the v and omega limits of the wheels of the MJCF ``m``."""
    drive = drive_of(m)

    def dynamics(x, u):
        return ca.vertcat(u[0] * ca.cos(x[2]), u[0] * ca.sin(x[2]), u[1])

    limit = np.array([drive.v_max, drive.omega_max])
    return Model('unicycle', ('x', 'y', 'theta'), ('v', 'omega'), dynamics, -limit, limit,
                 dict(radius=drive.radius, track=drive.track, wheel_speed_max=drive.wheel_speed_max, drive=drive),
                 order=1)
