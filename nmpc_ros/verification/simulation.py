"""Batched closed-loop simulation of many starts at once: on the MuJoCo model, or on the CasADi model.

A policy maps (t (B,), x (B, nx)) to u (B, nu); it is held for ``control_dt`` seconds (zero-order hold).
The state x = [q; v] is in the model's state order (joint order of the MJCF, then the rates).
"""
import casadi as ca
import mujoco
import numpy as np
from mujoco import rollout


def mujoco_closed_loop(mjcf_path, policy, x0, T: float, control_dt: float, t0=None, threads: int = 2):
    """States (steps + 1, B, nx) at the control instants of B closed loops simulated by MuJoCo for T s.

    x0 (B, nx); t0 (B,) the policy's start times (default 0). MuJoCo integrates at its own timestep,
    control_dt must be a whole number of timesteps.
    """
    m = mujoco.MjModel.from_xml_path(str(mjcf_path))
    nq, nv = m.nq, m.nv
    if x0.shape[1] != nq + nv or m.na or mujoco.mj_stateSize(m, mujoco.mjtState.mjSTATE_FULLPHYSICS) != 1 + nq + nv:
        raise ValueError(f'{mjcf_path}: batched simulation needs state = [qpos; qvel] with no actuator state')
    sub = int(round(control_dt / m.opt.timestep))
    if sub < 1 or abs(sub * m.opt.timestep - control_dt) > 1e-9:
        raise ValueError(f'control_dt {control_dt} s is not a multiple of the MuJoCo timestep {m.opt.timestep} s')
    data = [mujoco.MjData(m) for _ in range(threads)]
    B, steps = len(x0), int(round(T / control_dt))
    t0 = np.zeros(B) if t0 is None else np.asarray(t0, float)
    state = np.concatenate([np.zeros((B, 1)), x0], axis=1)
    xs = np.empty((steps + 1, B, nq + nv))
    xs[0] = x0
    for k in range(steps):
        u = policy(t0 + k * control_dt, xs[k])
        u = np.broadcast_to(u[:, None, :], (B, sub, m.nu))
        out, _ = rollout.rollout(m, data, state, u, persistent_pool=True)
        state = out[:, -1]
        xs[k + 1] = state[:, 1:]
    return xs


def model_closed_loop(model, policy, x0, T: float, control_dt: float, t0=None, substeps: int = 4):
    """States (steps + 1, B, nx) at the control instants of B closed loops on the CasADi ``model``,
    integrated by RK4 with ``substeps`` steps per control interval."""
    B, steps = len(x0), int(round(T / control_dt))
    x, u = ca.SX.sym('x', model.nx), ca.SX.sym('u', model.nu)
    h, xn = control_dt / substeps, x
    for _ in range(substeps):  # one CasADi call per control interval for the whole batch
        k1 = model.f(xn, u)
        k2 = model.f(xn + h / 2 * k1, u)
        k3 = model.f(xn + h / 2 * k2, u)
        xn = xn + h / 6 * (k1 + 2 * k2 + 2 * k3 + model.f(xn + h * k3, u))
    interval = ca.Function('interval', [x, u], [xn]).map(B)
    t0 = np.zeros(B) if t0 is None else np.asarray(t0, float)
    xs = np.empty((steps + 1, B, model.nx))
    xs[0] = np.asarray(x0, float)
    for k in range(steps):
        xs[k + 1] = interval(xs[k].T, policy(t0 + k * control_dt, xs[k]).T).full().T
    return xs
