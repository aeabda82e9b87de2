"""A rigid body in the vertical x-z plane, the common physics of the planar quadrotor and the lander.

State x = [x, z, theta, x_dot, z_dot, theta_dot]: position [m], pitch [rad] (about +y; theta > 0 tilts
the body z axis towards +x) and their rates.
"""
import casadi as ca


def dynamics(x, thrust, torque, mass: float, inertia: float, g: float):
    """x' for a thrust [N] along the body z axis through the centre of mass and a pitch torque [N m]."""
    theta = x[2]
    return ca.vertcat(x[3], x[4], x[5],
                      thrust * ca.sin(theta) / mass,
                      thrust * ca.cos(theta) / mass - g,
                      torque / inertia)
