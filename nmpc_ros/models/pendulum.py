"""Torque-driven pendulum with viscous damping.

State x = [theta, theta_dot]: angle [rad] (0 = hanging down) and rate [rad/s]. Control u = [tau] [N m].
"""
import casadi as ca

from . import mjcf
from .base import Model


def dynamics(x, u, mass: float, length: float, inertia: float, damping: float, g: float):
    """x' for x (2,), u (1,): (m l^2 + I_c) theta'' = tau - b theta' - m g l sin(theta)."""
    theta, theta_dot = x[0], x[1]
    theta_dd = (u[0] - damping * theta_dot - mass * g * length * ca.sin(theta)) / (mass * length ** 2 + inertia)
    return ca.vertcat(theta_dot, theta_dd)


def from_mjcf(m) -> Model:
    """The model with mass, length, inertia, damping, gravity and torque limit read from the MJCF ``m``."""
    gear = mjcf.actuator_gear(m, 'torque')[0]
    p = dict(mass=mjcf.body_mass(m, 'pole'), length=-mjcf.body_com(m, 'pole')[2],
             inertia=mjcf.body_inertia(m, 'pole')[1], damping=mjcf.joint_damping(m, 'hinge'), g=mjcf.gravity(m))
    lo, hi = mjcf.ctrl_limits(m)
    return Model('pendulum', ('hinge',), ('torque',), lambda x, u: dynamics(x, gear * u, **p), lo, hi,
                 dict(p, gear=gear))
