"""Read a robot's physical parameters from its MJCF file, so that no number is stated twice."""
from pathlib import Path

import mujoco
import numpy as np


def load(path) -> mujoco.MjModel:
    """Compile the MJCF file at ``path``."""
    return mujoco.MjModel.from_xml_path(str(Path(path)))


def _id(m, kind, name) -> int:
    i = mujoco.mj_name2id(m, kind, name)
    if i < 0:
        raise ValueError(f'MJCF model has no {kind.name.removeprefix("mjOBJ_").lower()} named {name!r}')
    return i


def body_mass(m, body: str) -> float:
    """Mass [kg] of a body."""
    return float(m.body_mass[_id(m, mujoco.mjtObj.mjOBJ_BODY, body)])


def body_inertia(m, body: str) -> np.ndarray:
    """Principal moments of inertia [kg m^2] about the body's centre of mass, shape (3,)."""
    return np.array(m.body_inertia[_id(m, mujoco.mjtObj.mjOBJ_BODY, body)])


def body_com(m, body: str) -> np.ndarray:
    """Centre of mass in the body frame [m], shape (3,)."""
    return np.array(m.body_ipos[_id(m, mujoco.mjtObj.mjOBJ_BODY, body)])


def body_pos(m, body: str) -> np.ndarray:
    """Body position in its parent's frame [m], shape (3,)."""
    return np.array(m.body_pos[_id(m, mujoco.mjtObj.mjOBJ_BODY, body)])


def site_pos(m, site: str) -> np.ndarray:
    """Site position in its body's frame [m], shape (3,)."""
    return np.array(m.site_pos[_id(m, mujoco.mjtObj.mjOBJ_SITE, site)])


def joint_damping(m, joint: str) -> float:
    """Viscous damping of a 1-DoF joint [N s/m or N m s/rad]."""
    return float(m.dof_damping[m.jnt_dofadr[_id(m, mujoco.mjtObj.mjOBJ_JOINT, joint)]])


def gravity(m) -> float:
    """Magnitude of gravity along -z [m/s^2]."""
    return float(-m.opt.gravity[2])


def joint_names(m) -> tuple:
    """Joint names in model order."""
    return tuple(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(m.njnt))


def actuator_names(m) -> tuple:
    """Actuator names in model order."""
    return tuple(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, a) for a in range(m.nu))


def actuator_gear(m, actuator: str) -> np.ndarray:
    """The actuator's gear (transmission) 6-vector."""
    return np.array(m.actuator_gear[_id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, actuator)])


def ctrl_limits(m):
    """Control limits (lo, hi), each shape (nu,); +-inf where an actuator is not ctrl-limited."""
    limited = np.array(m.actuator_ctrllimited, dtype=bool)
    lo = np.where(limited, m.actuator_ctrlrange[:, 0], -np.inf)
    hi = np.where(limited, m.actuator_ctrlrange[:, 1], np.inf)
    return lo, hi
