"""Derivatives of the discretized OCP from MuJoCo itself (``mujoco.mjd_transitionFD``), for a robot known
only by its MJCF file, the way MuJoCo MPC linearizes its plants.

Stage k holds u_k for h = T/N, i.e. n = h / timestep steps of the MJCF's own integrator and timestep
(not the OCP's RK4 over h); the Jacobians of one stage are the chain rule over its n steps, each by
finite differences. MuJoCo cannot differentiate its RK4 step: for an RK4 model the Jacobians are those
of the semi-implicit Euler step at the same state and timestep (first-order accurate in the timestep),
while the rollouts, and so the plan, use RK4. The cost (not in the MJCF) comes from the OCP:
l_k = h·L(x_k, u_k, r_k), the rectangle rule at the knot (exact for a cost on u alone, as u is constant
on the stage). Only first derivatives of the dynamics: iLQR, not DDP.
"""
import casadi as ca
import mujoco
import numpy as np

from .backward_pass import stack, stacked
from .casadi_derivatives import running_cost, stage_data_size, terminal_function
from .compiled import Compiled

EPS = 1e-6


class MujocoDerivatives:
    """The discretized OCP with dynamics and their Jacobians from the MJCF file ``mjcf``; jit: compile the
    cost functions (see ``compiled``)."""

    def __init__(self, ocp, N: int, mjcf, jit: bool = True):
        m = ocp.model
        self.mj = mujoco.MjModel.from_xml_path(str(mjcf))
        self.data = mujoco.MjData(self.mj)
        mj = self.mj
        self._integrator = mj.opt.integrator
        rk4 = mj.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
        self._fd_integrator = mujoco.mjtIntegrator.mjINT_EULER if rk4 else mj.opt.integrator
        slide_hinge = (int(mujoco.mjtJoint.mjJNT_SLIDE), int(mujoco.mjtJoint.mjJNT_HINGE))
        if any(int(t) not in slide_hinge for t in mj.jnt_type) or mj.na:
            raise ValueError(f'{mjcf}: MuJoCo derivatives support slide and hinge joints without activations')
        names = tuple(mujoco.mj_id2name(mj, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(mj.njnt))
        if names != m.joint_names or mj.nu != m.nu:
            raise ValueError(f'{mjcf}: joints {names} and {mj.nu} actuators do not match the model '
                             f'({m.joint_names}, {m.nu} controls)')
        self.N, self.nx, self.nu = N, m.nx, m.nu
        self._qadr = np.array(mj.jnt_qposadr)
        vadr = np.array(mj.jnt_dofadr)
        self._vadr = vadr
        self._rows = np.concatenate([vadr, mj.nv + vadr])  # model state order in MuJoCo's tangent state
        x, u, r = ca.SX.sym('x', m.nx), ca.SX.sym('u', m.nu), ca.SX.sym('r', stage_data_size(ocp))
        z = ca.vertcat(x, u)
        L = running_cost(ocp)(x, u, r)
        Lzz, Lz = ca.hessian(L, z)
        self._cost = Compiled(ca.Function('stage_cost', [x, u, r], [L]).map(N), jit)
        self._cost_derivatives = Compiled(ca.Function('cost_derivatives', [x, u, r], [Lz, Lzz]).map(N), jit)
        self.terminal = Compiled(terminal_function(ocp), jit)
        self.horizon, self.expand = stacked(m.nx, m.nu, N)

    @property
    def timestep(self) -> float:
        return float(self.mj.opt.timestep)

    def substeps(self, h: float) -> int:
        """MuJoCo steps per stage of h [s]; ValueError unless h is a whole number of timesteps."""
        n = int(round(h / self.timestep))
        if n < 1 or abs(n * self.timestep - h) > 1e-9 * max(1.0, h):
            raise ValueError(f'mujoco derivatives: the interval T/N = {h:.6g} s must be a whole number of the '
                             f'MJCF timestep {self.timestep:.6g} s')
        return n

    def _set(self, x, u):
        d = self.data
        d.qpos[self._qadr] = x[:self.nx // 2]
        d.qvel[self._vadr] = x[self.nx // 2:]
        d.ctrl[:] = u

    def _state(self):
        return np.concatenate([self.data.qpos[self._qadr], self.data.qvel[self._vadr]])

    def rollout(self, x0, X, U, k, K, alpha, R, h, u_lb, u_ub):
        """As CasadiDerivatives.rollout, stepping MuJoCo (a Python loop over knots: MuJoCo steps one state)."""
        n, N = self.substeps(h), self.N
        Xs, Us = np.empty((N + 1, self.nx)), np.empty((N, self.nu))
        Xs[0] = x0
        mujoco.mj_resetData(self.mj, self.data)
        for i in range(N):
            Us[i] = np.clip(U[i] + alpha * k[i] + K[i] @ (Xs[i] - X[i]), u_lb, u_ub)
            self._set(Xs[i], Us[i])
            mujoco.mj_step(self.mj, self.data, nstep=n)
            Xs[i + 1] = self._state()
        q = h * self._cost(Xs[:N].T, Us.T, R[:N].T)[0].ravel()
        return Xs, Us, np.append(q, self.terminal(Xs[N], R[N])[0].item())

    def nominal(self, X, U, R, h):
        """The backward pass's inputs (see ``stacked``) along the nominal X (N+1, nx), U (N, nu) with stage data
        R (N+1, ·): the stage derivatives, the Jacobians by chain rule over each stage's steps, and the
        terminal value."""
        n, N, nx, nu = self.substeps(h), self.N, self.nx, self.nu
        nv = self.mj.nv
        A, B = np.zeros((N, n, 2 * nv, 2 * nv)), np.zeros((N, n, 2 * nv, nu))  # every step's Jacobians
        mujoco.mj_resetData(self.mj, self.data)
        for i in range(N):
            self._set(X[i], U[i])
            for j in range(n):
                self.mj.opt.integrator = self._fd_integrator
                mujoco.mjd_transitionFD(self.mj, self.data, EPS, False, A[i, j], B[i, j], None, None)
                self.mj.opt.integrator = self._integrator
                mujoco.mj_step(self.mj, self.data)
        rows = self._rows
        A, B = A[:, :, rows][:, :, :, rows], B[:, :, rows]
        fx, fu = np.broadcast_to(np.eye(nx), (N, nx, nx)), np.zeros((N, nx, nu))
        for j in range(n):  # chain rule over the steps, all stages at once
            fx, fu = A[:, j] @ fx, A[:, j] @ fu + B[:, j]
        Lz, Lzz = self._cost_derivatives(X[:N].T, U.T, R[:N].T)
        nz = nx + nu
        qz = h * Lz.T
        qzz = h * Lzz.reshape(nz, N, nz).transpose(1, 0, 2)
        d = {'fx': fx, 'fu': fu, 'lx': qz[:, :nx], 'lu': qz[:, nx:], 'lxx': qzz[:, :nx, :nx],
             'luu': qzz[:, nx:, nx:], 'lux': qzz[:, nx:, :nx]}
        _, Vx, Vxx = self.terminal(X[N], R[N])
        return stack(d), np.concatenate([Vx.ravel(), Vxx.ravel(order='F')])

    def flow(self, x, u, tau):
        """States reached from x (M, nx) under u (M, nu) after tau (M,) [s], rounded down to whole timesteps."""
        out = np.empty_like(np.asarray(x, float))
        for i in range(len(tau)):
            self._set(x[i], u[i])
            steps = int(np.floor(tau[i] / self.timestep + 1e-9))
            if steps:
                mujoco.mj_step(self.mj, self.data, nstep=steps)
            out[i] = self._state()
        return out
