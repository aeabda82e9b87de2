"""Cart-pole, the textbook equations of Kelly (2017, SIAM Review, appendix: point-mass pole).

State x = [q, theta, q_dot, theta_dot]: cart position [m], pole angle [rad] (0 = hanging down,
positive swings the mass towards +x), and their rates. Control u = [F]: horizontal force on the cart [N].
"""
import casadi as ca

from . import mjcf
from .base import Model


def dynamics(x, u, m_cart: float, m_pole: float, length: float, g: float):
    """x' for x (4,), u (1,): Kelly (2017) eq. (6.1)-(6.2), a point mass at ``length`` [m]."""
    theta, q_dot, theta_dot = x[1], x[2], x[3]
    s, c = ca.sin(theta), ca.cos(theta)
    den = m_cart + m_pole * (1 - c ** 2)
    q_dd = (length * m_pole * s * theta_dot ** 2 + u[0] + m_pole * g * c * s) / den
    theta_dd = -(length * m_pole * c * s * theta_dot ** 2 + u[0] * c + (m_cart + m_pole) * g * s) / (length * den)
    return ca.vertcat(q_dot, theta_dot, q_dd, theta_dd)


def from_mjcf(m) -> Model:
    """The model with its masses, pole length, gravity and force limit read from the MJCF ``m``."""
    gear = mjcf.actuator_gear(m, 'cart_force')[0]
    p = dict(m_cart=mjcf.body_mass(m, 'cart'), m_pole=mjcf.body_mass(m, 'pole'),
             length=-mjcf.body_com(m, 'pole')[2], g=mjcf.gravity(m))
    lo, hi = mjcf.ctrl_limits(m)
    return Model('cartpole', ('slider', 'hinge'), ('cart_force',),
                 lambda x, u: dynamics(x, gear * u, **p), lo, hi, dict(p, gear=gear))
