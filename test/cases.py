"""Shared cases of the core tests (no ROS): small OCPs with known analytic solutions, and planners for
the shipped robot configurations."""
import casadi as ca
import numpy as np
import pytest

from nmpc_ros import config, planner

from nmpc_ros.models import Model
from nmpc_ros.ocp import OCP


def block_move():
    """x'' = u from rest at 0 to rest at 1 in T = 1 s, min ∫u² dt: u* = 6 - 12t, x* = 3t² - 2t³, J* = 12."""
    m = Model('block', ('q',), ('u',), lambda x, u: ca.vertcat(x[1], u[0]), [-np.inf], [np.inf])
    exact = dict(x=lambda t: 3 * t ** 2 - 2 * t ** 3, u=lambda t: 6 - 12 * t, J=12.0)
    return OCP(m, lambda x, u, r: u[0] ** 2), dict(x0=[0, 0], goal=[1, 0], T=1.0), exact


def lq_decay():
    """q' = u, min ∫(q² + u²) dt, q(0) = 1, q(1) = 0: q* = sinh(1 - t)/sinh 1, J* = coth 1.

    Not polynomial, so every method shows its order. (The model carries a dummy second state, q_dot,
    which stays 0, because models are [positions; velocities].)
    """
    m = Model('decay', ('q',), ('u',), lambda x, u: ca.vertcat(u[0], 0 * x[1]), [-np.inf], [np.inf])
    exact = dict(x=lambda t: np.sinh(1 - t) / np.sinh(1), u=lambda t: -np.cosh(1 - t) / np.sinh(1),
                 J=1 / np.tanh(1.0))
    return OCP(m, lambda x, u, r: x[0] ** 2 + u[0] ** 2), dict(x0=[1, 0], goal=[0, np.nan], T=1.0), exact


def soft_landing(g=1.62, u_max=3.0, h0=10.0):
    """1-D minimum-fuel soft landing, free final time: h'' = u - g, 0 <= u <= u_max, from rest at h0 to
    rest at 0, min ∫u dt. Optimal: free fall until t1, then full thrust; with a = u_max - g,
    t1 = sqrt(2 a h0 / (g (g + a))), T = t1 (1 + g / a), fuel = u_max (T - t1)."""
    m = Model('rocket1d', ('h',), ('thrust',), lambda x, u: ca.vertcat(x[1], u[0] - g), [0.0], [u_max])
    a = u_max - g
    t1 = np.sqrt(2 * a * h0 / (g * (g + a)))
    T = t1 * (1 + g / a)
    ocp = OCP(m, lambda x, u, r: u[0], x_lb=[0.0, -np.inf], free_time=True, T_bounds=(1.0, 20.0))
    return ocp, dict(x0=[h0, 0.0], goal=[0.0, 0.0], T_guess=5.0), dict(t1=t1, T=T, fuel=u_max * (T - t1),
                                                                        u_max=u_max)


def solve(ocp, case, method, N, **kw):
    """Solve ``case`` with ``method`` on N intervals from a straight-line guess."""
    from nmpc_ros import transcription
    from nmpc_ros.solvers import OCPSolver
    goal = np.asarray(case['goal'], float)
    T = case.get('T', case.get('T_guess'))
    end = np.where(np.isnan(goal), case['x0'], goal)
    guess = ([0.0, T], np.vstack([case['x0'], end]), np.full((2, ocp.model.nu), 1.0), T)
    tr = transcription.create(method, ocp, N, **kw)
    return OCPSolver(tr).solve(case['x0'], T=None if ocp.free_time else T,
                               goal_lb=np.where(np.isnan(goal), -np.inf, goal),
                               goal_ub=np.where(np.isnan(goal), np.inf, goal), guess=guess)


def planner_for(robot: str, **overrides) -> planner.Planner:
    """A Planner with config/<robot>.yaml's planner_node parameters, ``overrides`` applied."""
    return planner.Planner(planner.configured(robot, **overrides))


@pytest.fixture(scope='module')
def cartpole_planner():
    return planner_for('cartpole')


def sim_loop(robot: str, loop, seconds, mass=None, plan_from=None, push=None, allow_errors=False):
    """Run the ControlLoop ``loop`` at its rate on the MuJoCo model of config/<robot>.yaml, from its sim_node
    initial state, without ROS; returns (t, x, u) per control step. mass: {body: factor} (a mismatched
    plant); plan_from: (t, x, u) followed from time 0; push: (time [s], body, force (3,) [N]) for 0.1 s.
    Every step must be OK or WARN unless ``allow_errors``."""
    from sim_node.sim import Simulator
    sim_p = config.node_values(config.robot_file(robot), 'sim_node')
    sim = Simulator(config.resolve(loop.p['mjcf']), sim_p.get('initial_qpos'), sim_p.get('initial_qvel'),
                    command_timeout=1.0, body_mass_scale=mass)
    if plan_from is not None:
        loop.set_plan(*plan_from, start=0.0)
    steps = int(round(loop.period / sim.timestep))
    log = []
    for _ in range(int(round(seconds / loop.period))):
        s = sim.state()
        x = np.concatenate([s.position, s.velocity])
        if push and abs(s.t - push[0]) < loop.period / 2:
            sim.push(push[1], push[2], duration=0.1)
        cmd = loop.step(s.t, x, 0.0, s.t)
        assert allow_errors or cmd.level != 'ERROR', cmd.message
        sim.set_command(cmd.u)
        sim.step(steps)
        log.append((s.t, x, cmd.u))
    t, x, u = (np.array(v) for v in zip(*log))
    return t, x, u
