"""The robot model every transcription consumes: x' = f(x, u) as a CasADi function."""
from dataclasses import dataclass, field
from functools import cached_property
from typing import Callable

import casadi as ca
import numpy as np


@dataclass(eq=False)
class Model:
    """A control-affine or general ODE model x' = f(x, u).

    The state is ``x = [q; v]``: the positions of ``joint_names`` (in that order) followed by their
    velocities, so it maps one to one onto sensor_msgs/JointState and MuJoCo's qpos/qvel. The
    control ``u`` has one entry per actuator, in actuator order. A kinematic model (``order`` 1, e.g.
    the unicycle, whose controls are velocities) has the state ``x = q`` alone.

    dynamics: ``(x, u) -> x'`` on CasADi types (SX, MX or DM), x of shape (nx,), u of shape (nu,).
    u_min, u_max: actuator limits, shape (nu,), in the actuators' units (N, N·m).
    params: the physical parameters the dynamics use (for display and tests).
    """

    name: str
    joint_names: tuple
    control_names: tuple
    dynamics: Callable
    u_min: np.ndarray
    u_max: np.ndarray
    params: dict = field(default_factory=dict)
    order: int = 2

    def __post_init__(self):
        self.joint_names = tuple(self.joint_names)
        self.control_names = tuple(self.control_names)
        self.u_min = np.asarray(self.u_min, dtype=float).reshape(-1)
        self.u_max = np.asarray(self.u_max, dtype=float).reshape(-1)
        if self.order not in (1, 2):
            raise ValueError(f'{self.name}: order must be 1 (state q) or 2 (state [q; v]), got {self.order}')
        if self.u_min.size != self.nu or self.u_max.size != self.nu:
            raise ValueError(f'{self.name}: u_min/u_max need {self.nu} entries, one per control')

    @property
    def nq(self) -> int:
        return len(self.joint_names)

    @property
    def nx(self) -> int:
        return self.order * self.nq

    @property
    def nu(self) -> int:
        return len(self.control_names)

    @property
    def state_names(self) -> tuple:
        return self.joint_names + (tuple(n + '_dot' for n in self.joint_names) if self.order == 2 else ())

    @cached_property
    def f(self) -> ca.Function:
        """f(x, u) -> x' as an SX CasADi Function (cheap to call inside SX or MX graphs)."""
        x = ca.SX.sym('x', self.nx)
        u = ca.SX.sym('u', self.nu)
        return ca.Function('f_' + self.name, [x, u], [ca.vertcat(self.dynamics(x, u))], ['x', 'u'], ['xdot'])

    def state_from_joints(self, names, positions, velocities) -> np.ndarray:
        """The state x (nx,) from joint names and their positions/velocities, in any order.

        Raises ValueError naming a missing or repeated joint, a length mismatch, or a non-finite value.
        """
        names = list(names)
        if len(positions) != len(names) or len(velocities) != len(names):
            raise ValueError(f'{len(names)} names but {len(positions)} positions and {len(velocities)} velocities')
        index = {n: i for i, n in enumerate(names)}
        if len(index) != len(names):
            raise ValueError(f'joint {", ".join(sorted({n for n in names if names.count(n) > 1}))} given more than once')
        missing = [j for j in self.joint_names if j not in index]
        if missing:
            raise ValueError(f'joint {", ".join(missing)} missing (got {", ".join(names) or "none"})')
        rows = [index[j] for j in self.joint_names]
        x = np.concatenate([np.asarray(positions, float)[rows], np.asarray(velocities, float)[rows]])[:self.nx]
        bad = [self.state_names[i] for i in np.flatnonzero(~np.isfinite(x))]
        if bad:
            raise ValueError(f'non-finite {", ".join(bad)}')
        return x

    def xdot(self, x, u) -> np.ndarray:
        """Numeric x' for x (nx,), u (nu,) -> (nx,)."""
        return np.asarray(self.f(x, u)).reshape(-1)
