"""Planar quadrotor: two rotors on the body x axis, each pushing along the body z axis.

State: see ``planar_body``. Control u = [left, right] rotor thrusts [N].
"""
from . import mjcf, planar_body
from .base import Model

ROTORS = ('rotor_left', 'rotor_right')
ACTUATORS = ('thrust_left', 'thrust_right')


def from_mjcf(m) -> Model:
    """The model with mass, pitch inertia, rotor arms, gravity and thrust limits read from the MJCF ``m``."""
    gains = [mjcf.actuator_gear(m, a)[2] for a in ACTUATORS]
    # A force f along body z applied at body x-offset a gives a pitch torque -a f about +y.
    arms = [-mjcf.site_pos(m, s)[0] for s in ROTORS]
    p = dict(mass=mjcf.body_mass(m, 'body'), inertia=mjcf.body_inertia(m, 'body')[1], g=mjcf.gravity(m))

    def dynamics(x, u):
        f = [gains[i] * u[i] for i in range(2)]
        return planar_body.dynamics(x, f[0] + f[1], arms[0] * f[0] + arms[1] * f[1], **p)

    lo, hi = mjcf.ctrl_limits(m)
    return Model('quadrotor', ('x', 'z', 'theta'), ACTUATORS, dynamics, lo, hi, dict(p, arms=arms, gains=gains))
