"""MuJoCo simulation core (no ROS): load, step, read the joint state, apply commands and pushes."""
import sys
import time
from dataclasses import dataclass

import mujoco
import numpy as np

from nmpc_ros.models.unicycle import drive_of

# MuJoCo's warnings (an unstable step, see Simulator.step) go to stderr, not to a MUJOCO_LOG.TXT it would
# write into the working folder (for the whole process that imports this module).
mujoco.set_mju_user_warning(lambda message: print(f'[mujoco] warning: {message}', file=sys.stderr, flush=True))
# the warnings of a step after which MuJoCo resets the model (a huge or non-finite position, velocity, acceleration)
UNSTABLE = (mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL, mujoco.mjtWarning.mjWARN_BADQACC)


class CommandError(ValueError):
    """A command that cannot be applied (wrong length, NaN or inf); the message says which and ``kind``
    names the problem ('size' or 'non-finite')."""

    def __init__(self, message: str, kind: str):
        super().__init__(message)
        self.kind = kind


@dataclass
class JointState:
    """Joint-space state at sim time ``t`` [s]: names (nq,), positions, velocities, actuator efforts (nq,)."""

    t: float
    names: tuple
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray


@dataclass
class BaseState:
    """A free-floating base at sim time ``t`` [s]: position (3,) [m] and orientation quaternion (4,)
    [w, x, y, z] in the world, linear (3,) [m/s] and angular (3,) [rad/s] velocity in the base's frame."""

    t: float
    position: np.ndarray
    quaternion: np.ndarray
    linear: np.ndarray
    angular: np.ndarray


class Simulator:
    """A MuJoCo model stepped at its own timestep, with zero-order-hold actuator commands.

    Commands older than ``command_timeout`` seconds of sim time are dropped to zero effort.
    Joints are 1-DoF (slide, hinge), so that qpos and qvel line up with them, plus at most one free joint:
    a mobile base (``base_state``), placed at ``initial_pose`` [x, y, yaw] ([] = as in the MJCF) and, for
    a diff-drive base (unicycle.drive_of), driven by ``set_twist``.
    body_mass_scale: {body name: factor} applied to that body's mass and inertia (a mismatched plant).
    """

    def __init__(self, mjcf_path, initial_qpos=None, initial_qvel=None, command_timeout: float = 0.5,
                 body_mass_scale: dict = None, initial_pose=None):
        self.model = mujoco.MjModel.from_xml_path(str(mjcf_path))
        self.data = mujoco.MjData(self.model)
        m = self.model
        one_dof = np.isin(m.jnt_type, [int(mujoco.mjtJoint.mjJNT_SLIDE), int(mujoco.mjtJoint.mjJNT_HINGE)])
        free = np.flatnonzero(m.jnt_type == int(mujoco.mjtJoint.mjJNT_FREE))
        if np.count_nonzero(~one_dof) != free.size or free.size > 1:
            raise ValueError(f'{mjcf_path}: only slide and hinge joints and one free joint are supported')
        self.base = int(m.jnt_bodyid[free[0]]) if free.size else None
        self._base_q, self._base_v = (int(m.jnt_qposadr[free[0]]), int(m.jnt_dofadr[free[0]])) if free.size else (0, 0)
        self.drive = drive_of(m) if self.base is not None and m.nu == 2 else None
        joints = np.flatnonzero(one_dof)
        self.joint_names = tuple(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in joints)
        self.actuator_names = tuple(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, a) for a in range(m.nu))
        self._qadr = np.array(m.jnt_qposadr[joints], dtype=int)
        self._vadr = np.array(m.jnt_dofadr[joints], dtype=int)
        limited = np.array(m.actuator_ctrllimited, dtype=bool)
        self.ctrl_min = np.where(limited, m.actuator_ctrlrange[:, 0], -np.inf)
        self.ctrl_max = np.where(limited, m.actuator_ctrlrange[:, 1], np.inf)
        for body, factor in (body_mass_scale or {}).items():
            b = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, body)
            if b < 0:
                raise ValueError(f'body_mass_scale: the model has no body named {body!r}')
            if not factor > 0:
                raise ValueError(f'body_mass_scale.{body}: must be > 0, got {factor!r}')
            m.body_mass[b] *= factor
            m.body_inertia[b] *= factor
        mujoco.mj_setConst(m, self.data)
        self.initial_qpos = self._vector(initial_qpos, 'initial_qpos')
        self.initial_qvel = self._vector(initial_qvel, 'initial_qvel')
        self.initial_pose = None
        if initial_pose is not None and len(initial_pose):
            pose = np.asarray(initial_pose, dtype=float)
            if self.base is None or pose.shape != (3,) or not np.all(np.isfinite(pose)):
                raise ValueError(f'initial_pose: needs a free-floating base and 3 finite values [x, y, yaw], '
                                 f'got {list(initial_pose)}')
            self.initial_pose = pose
        self.command_timeout = float(command_timeout)
        self._push_until = -np.inf
        self.instabilities = 0   # steps MuJoCo found unstable (see step)
        self.reset()

    def _vector(self, values, name) -> np.ndarray:
        n = len(self.joint_names)
        if values is None or len(values) == 0:
            return np.zeros(n)
        v = np.asarray(values, dtype=float)
        if v.shape != (n,) or not np.all(np.isfinite(v)):
            raise ValueError(f'{name}: need {n} finite values ({", ".join(self.joint_names)}), '
                             f'got {list(values)}')
        return v

    @property
    def timestep(self) -> float:
        return float(self.model.opt.timestep)

    @property
    def time(self) -> float:
        return float(self.data.time)

    def reset(self):
        """Back to the initial state with zero command and no push; time keeps running (never jumps back)."""
        t = self.data.time
        mujoco.mj_resetData(self.model, self.data)
        self.data.time = t
        self.data.qpos[self._qadr] = self.initial_qpos
        self.data.qvel[self._vadr] = self.initial_qvel
        if self.initial_pose is not None:
            x, y, yaw = self.initial_pose
            self.data.qpos[self._base_q:self._base_q + 7] = [x, y, self.model.qpos0[self._base_q + 2],
                                                             np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)]
        self._command_time = -np.inf
        self._push_until = -np.inf
        mujoco.mj_forward(self.model, self.data)

    def set_command(self, values) -> np.ndarray:
        """Hold ``values`` (one per actuator) from now on; returns what is applied, clipped to ctrlrange.

        Raises CommandError for a wrong length or a non-finite entry; the previous command stays.
        """
        u = np.asarray(values, dtype=float).reshape(-1)
        if u.size != self.model.nu:
            raise CommandError(f'command has {u.size} values, the model has {self.model.nu} actuators '
                               f'({", ".join(self.actuator_names)})', 'size')
        bad = [self.actuator_names[i] for i in np.flatnonzero(~np.isfinite(u))]
        if bad:
            raise CommandError(f'command is not finite for {", ".join(bad)}: {u.tolist()}', 'non-finite')
        u = np.clip(u, self.ctrl_min, self.ctrl_max)
        self.data.ctrl[:] = u
        self._command_time = self.time
        return u

    def set_twist(self, v: float, omega: float) -> np.ndarray:
        """Drive a diff-drive base at forward speed v [m/s] and yaw rate omega [rad/s]: the wheel speeds
        [rad/s] of the diff-drive kinematics, scaled down together to the wheel limit; returns them.

        Raises CommandError for a robot without a diff-drive base or a non-finite value (command kept)."""
        if self.drive is None:
            raise CommandError('this robot has no diff-drive base', 'no base')
        if not (np.isfinite(v) and np.isfinite(omega)):
            raise CommandError(f'twist is not finite: linear.x {v}, angular.z {omega}', 'non-finite')
        return self.set_command(self.drive.wheel_speeds(v, omega))

    def push(self, body: str, force, torque=(0.0, 0.0, 0.0), duration: float = 0.1):
        """Apply a world-frame force [N] and torque [N m] at ``body``'s centre of mass for ``duration`` s."""
        b = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, body)
        if b <= 0:
            raise ValueError(f'no movable body named {body!r}')
        wrench = np.concatenate([np.asarray(force, float).reshape(3), np.asarray(torque, float).reshape(3)])
        if not np.all(np.isfinite(wrench)) or not duration > 0:
            raise ValueError('push needs a finite force and torque and a duration > 0')
        self.data.xfrc_applied[:] = 0.0
        self.data.xfrc_applied[b] = wrench
        self._push_until = self.time + duration

    def step(self, n: int = 1):
        """Advance ``n`` timesteps, dropping stale commands and ended pushes. A step MuJoCo finds unstable (a
        huge or non-finite position, velocity or acceleration, e.g. after a push of 1e9 N: it resets the model
        to its reference pose and its clock to 0) restarts from the initial state instead, the clock running
        on; ``instabilities`` counts them."""
        for _ in range(n):
            if self.time - self._command_time > self.command_timeout:
                self.data.ctrl[:] = 0.0
            if self.time >= self._push_until:
                self.data.xfrc_applied[:] = 0.0
            t = self.data.time
            mujoco.mj_step(self.model, self.data)
            if any(self.data.warning[w].number for w in UNSTABLE):   # (cleared by reset)
                self.instabilities += 1
                self.data.time = t + self.timestep
                self.reset()

    def state(self) -> JointState:
        d = self.data
        return JointState(self.time, self.joint_names, d.qpos[self._qadr].copy(), d.qvel[self._vadr].copy(),
                          d.qfrc_actuator[self._vadr].copy())


    def base_state(self) -> BaseState:
        """The free-floating base's pose and twist (MuJoCo: world linear, body angular velocity)."""
        if self.base is None:
            raise ValueError('this robot has no free-floating base')
        q, v, d = self._base_q, self._base_v, self.data
        rot = d.xmat[self.base].reshape(3, 3)
        return BaseState(self.time, d.qpos[q:q + 3].copy(), d.qpos[q + 3:q + 7].copy(),
                         rot.T @ d.qvel[v:v + 3], d.qvel[v + 3:v + 6].copy())


class Pacer:
    """Keeps sim time at ``real_time_factor`` x wall-clock time (0 = as fast as possible)."""

    def __init__(self, real_time_factor: float):
        if real_time_factor < 0:
            raise ValueError('real_time_factor must be >= 0')
        self.factor = real_time_factor
        self.restart(0.0)

    def restart(self, sim_time: float):
        self._wall0, self._sim0 = time.monotonic(), sim_time

    def wait(self, sim_time: float):
        """Sleep until the wall clock catches up with ``sim_time``."""
        if self.factor > 0:
            delay = self._wall0 + (sim_time - self._sim0) / self.factor - time.monotonic()
            if delay > 0:
                time.sleep(delay)
