"""Acrobot (Spong 1995): two links in a vertical plane, the shoulder passive, the elbow driven.

State x = [q1, q2, q1_dot, q2_dot]: shoulder angle [rad] (0 = hanging down, positive swings towards +x),
elbow angle relative to the first link [rad] (0 = in line) and their rates. Control u = [tau] [N m] at the
elbow. Equations: M(q) q'' + C(q, q') q' + G(q) = [0, tau] - b q' (Spong, "The swing up control problem
for the Acrobot", IEEE Control Systems 1995, with q1 measured from hanging down).
"""
import casadi as ca

from . import mjcf
from .base import Model


def dynamics(x, u, m1, m2, l1, lc1, lc2, I1, I2, b1, b2, g):
    """x' for x (4,), u (1,); l1: first link length [m]; lc: centre-of-mass distances from each joint [m];
    I: pitch inertias about each centre of mass [kg m^2]; b: joint damping [N m s/rad]."""
    q1, q2, dq1, dq2 = x[0], x[1], x[2], x[3]
    c2, s2 = ca.cos(q2), ca.sin(q2)
    m11 = I1 + I2 + m1 * lc1 ** 2 + m2 * (l1 ** 2 + lc2 ** 2 + 2 * l1 * lc2 * c2)
    m12 = I2 + m2 * (lc2 ** 2 + l1 * lc2 * c2)
    m22 = I2 + m2 * lc2 ** 2
    h = m2 * l1 * lc2 * s2
    g1 = (m1 * lc1 + m2 * l1) * g * ca.sin(q1) + m2 * lc2 * g * ca.sin(q1 + q2)
    g2 = m2 * lc2 * g * ca.sin(q1 + q2)
    r1 = -(-h * (2 * dq1 * dq2 + dq2 ** 2) + g1) - b1 * dq1
    r2 = u[0] - (h * dq1 ** 2 + g2) - b2 * dq2
    det = m11 * m22 - m12 ** 2
    return ca.vertcat(dq1, dq2, (m22 * r1 - m12 * r2) / det, (m11 * r2 - m12 * r1) / det)


def from_mjcf(m) -> Model:
    """The model with masses, lengths, centres of mass, inertias, damping, gravity and the torque limit read
    from the MJCF ``m`` (bodies link1, link2; joints shoulder, elbow; actuator elbow_torque)."""
    gear = mjcf.actuator_gear(m, 'elbow_torque')[0]
    p = dict(m1=mjcf.body_mass(m, 'link1'), m2=mjcf.body_mass(m, 'link2'), l1=-mjcf.body_pos(m, 'link2')[2],
             lc1=-mjcf.body_com(m, 'link1')[2], lc2=-mjcf.body_com(m, 'link2')[2],
             I1=mjcf.body_inertia(m, 'link1')[1], I2=mjcf.body_inertia(m, 'link2')[1],
             b1=mjcf.joint_damping(m, 'shoulder'), b2=mjcf.joint_damping(m, 'elbow'), g=mjcf.gravity(m))
    lo, hi = mjcf.ctrl_limits(m)
    return Model('acrobot', ('shoulder', 'elbow'), ('elbow_torque',), lambda x, u: dynamics(x, gear * u, **p),
                 lo, hi, dict(p, gear=gear))
