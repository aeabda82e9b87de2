"""Planar lander: a main engine through the centre of mass and attitude thrusters (a pitch torque).

State: see ``planar_body``. Control u = [main thrust [N], attitude torque [N m]].
"""
from . import mjcf, planar_body
from .base import Model

ACTUATORS = ('main_thrust', 'attitude_torque')


def from_mjcf(m) -> Model:
    """The model with mass, pitch inertia, gravity and actuator limits read from the MJCF ``m``."""
    thrust_gain = mjcf.actuator_gear(m, 'main_thrust')[2]
    torque_gain = mjcf.actuator_gear(m, 'attitude_torque')[0]
    p = dict(mass=mjcf.body_mass(m, 'body'), inertia=mjcf.body_inertia(m, 'body')[1], g=mjcf.gravity(m))
    lo, hi = mjcf.ctrl_limits(m)
    return Model('lander', ('x', 'z', 'theta'), ACTUATORS,
                 lambda x, u: planar_body.dynamics(x, thrust_gain * u[0], torque_gain * u[1], **p), lo, hi, p)
