"""Offline trajectory optimization for one robot: validate a request, transcribe, solve (solvers cached).

The same core serves the planner node's service, ``nmpc-ros plan`` and the benchmarks.
"""
import time
from dataclasses import dataclass
from typing import Optional

import numpy as np

from . import config, ddp, flatness, problems, solvers, transcription
from .config import Param, ParameterError, non_negative, one_of, positive
from .ddp import planning as ddp_planning
from .progress import SOLVERS as SOLVERS_WITH_PROGRESS
from .solver_process import SolveAbandoned, SolverProcess
from .solvers import OCPSolver
from .trajectory import Trajectory

METHODS = tuple(transcription.METHODS) + ddp.METHODS + (flatness.METHOD,)  # transcriptions, iLQR/DDP, flatness

SCHEMA = problems.PROBLEM_SCHEMA + ddp_planning.SCHEMA + flatness.SCHEMA + [
    Param('method', 'str', 'hermite_simpson', 'default method: ' + ', '.join(METHODS), one_of(*METHODS)),
    Param('knots', 'int', 50, 'default number of intervals N'),
    Param('max_knots', 'int', 400, 'largest N a request may ask for'),
    Param('horizon', 'float', 2.0, 'default final time [s] (fixed-time requests)', positive),
    Param('max_horizon', 'float', 60.0, 'longest final time a request may ask for [s] (N intervals over hours '
          'solve, but no transcription is accurate over them)', positive),
    Param('free_final_time', 'bool', False, 'by default optimize the final time too, within time_bounds'),
    Param('time_bounds', 'floats', [], '[T_min, T_max] [s] allowed for a free final time ([] = fixed time only)'),
    Param('start', 'floats', None, 'default initial state, state order'),
    Param('goal', 'floats', None, 'default final state, state order (.nan = free component)', nan_ok=True),
    Param('solve_timeout', 'float', 30.0, 'a fatrop solve not answered within this many s is abandoned (its '
          'process killed) and answered with success false', positive),
    Param('trajectory_samples', 'int', 0, 'points of a plan published on ~/trajectory by planner_node, resampled '
          "through the method's interpolation (0 = the knots)", non_negative),
]

MIN_KNOTS = 2
MAX_DENSE = 100_000


def configured(robot: str, **overrides) -> dict:
    """The validated planner_node parameters of config/<robot>.yaml, with ``overrides`` applied."""
    values = config.node_values(config.robot_file(robot), 'planner_node')
    values.update(overrides)
    return config.validate(SCHEMA, values)


class PlanRequestError(ValueError):
    """A request the planner refuses; the message says what is wrong."""


@dataclass
class Plan:
    """The answer to a request: the trajectory (even on solver failure, for inspection) and a verdict."""

    robot: str
    method: str
    trajectory: Trajectory
    success: bool
    message: str
    dense: Optional[tuple] = None  # (t (M,), x (M, nx), u (M, nu)) through the method's interpolation

    def to_json(self) -> dict:
        tr = self.trajectory
        return {'success': self.success, 'message': self.message, 'method': self.method, 'robot': self.robot,
                't': tr.t.tolist(), 'x': tr.x.tolist(), 'u': tr.u.tolist(), 'cost': tr.cost,
                'solve_time_s': tr.solve_time, 'iterations': tr.iterations}


class Planner:
    """Plans for the robot that ``params`` (validated against SCHEMA) describe."""

    def __init__(self, params: dict):
        self.p = params
        self.model = problems.model_of(params)
        self.start = self._state('start', params['start'], nan_ok=False, error=ParameterError)
        self.goal = self._state('goal', params['goal'], nan_ok=True, error=ParameterError)
        tb = params['time_bounds']
        if tb and not (len(tb) == 2 and 0 < tb[0] < tb[1] < np.inf):
            raise ParameterError(f'time_bounds: need [T_min, T_max] with 0 < T_min < T_max, got {tb}')
        if not params['horizon'] <= params['max_horizon']:
            raise ParameterError(f'horizon: must be <= max_horizon = {params["max_horizon"]} s, '
                                 f'got {params["horizon"]}')
        if tb and tb[-1] > params['max_horizon']:
            raise ParameterError(f'time_bounds: T_max must be <= max_horizon = {params["max_horizon"]} s, got {tb}')
        if params['max_knots'] < MIN_KNOTS:
            raise ParameterError(f'max_knots: must be >= {MIN_KNOTS}, got {params["max_knots"]}')
        if not MIN_KNOTS <= params['knots'] <= params['max_knots']:
            raise ParameterError(f'knots: must be within [{MIN_KNOTS}, max_knots = {params["max_knots"]}], got '
                                 f'{params["knots"]}')
        if params['free_final_time'] and not tb and params['method'] != flatness.METHOD:
            raise ParameterError('free_final_time needs time_bounds')
        ocp = problems.build_ocp(self.model, params, terminal_constraint=True)  # checks weights and bounds now
        self.x_bounds = ocp.x_lb, ocp.x_ub
        self._solvers, self.stopped = {}, False
        self.flat = None
        if self.model.name in flatness.FLAT_MODELS:
            try:
                self.flat = flatness.FlatPlanner(self.model, params, ocp.u_lb, ocp.u_ub, self.goal)
            except ValueError as e:
                raise ParameterError(str(e)) from e
        elif params['path'] or params['waypoints']:
            raise ParameterError(f'path, waypoints: only for method {flatness.METHOD}, which {params["robot"]} '
                                 f'has not (flat robots: {", ".join(flatness.FLAT_ROBOTS)})')
        if params['method'] == flatness.METHOD and self.flat is None:
            raise ParameterError(f'method: {flatness.METHOD} needs a flat robot ({", ".join(flatness.FLAT_ROBOTS)}), '
                                 f'not {params["robot"]}')

    def _state(self, name, values, nan_ok, error):
        v = np.asarray(values, dtype=float).reshape(-1)
        if v.size != self.model.nx:
            raise error(f'{name}: needs {self.model.nx} values ({", ".join(self.model.state_names)}), got {v.size}')
        bad = np.isinf(v) | (np.isnan(v) if not nan_ok else False)
        if np.any(bad):
            raise error(f'{name}: must be finite{" or NaN (free)" if nan_ok else ""}, got {v.tolist()}')
        return v

    def solver_for(self, method: str, knots: int, free_time: bool, compile: bool = True) -> Optional[OCPSolver]:
        """The cached solver for this problem structure (built on first use, ~0.1 s). fatrop gets
        Hermite-Simpson in its stage-wise form and solves in a child process, abandoned after
        ``solve_timeout`` s (fatrop can loop for ever: see solver_process). compile False: None instead of
        compiling a JIT solver that is not in the cache (seconds to a minute)."""
        key = (method, knots, free_time)
        if key not in self._solvers:
            p = self.p
            ocp = problems.build_ocp(self.model, p, terminal_constraint=True, free_time=free_time,
                                     T_bounds=p['time_bounds'] if free_time else (0.0, np.inf))
            if method in ddp.METHODS:
                if not compile:
                    return None
                self._solvers[key] = ddp_planning.solver(ocp, p, method, knots)
                return self._solvers[key]
            fatrop = p['solver'] == 'fatrop'
            tr = transcription.create(method, ocp, knots, integrator=p['integrator'], steps=p['integrator_steps'],
                                      degree=p['radau_degree'], stagewise=fatrop)
            options, progress = problems.solver_options(p), p['solver'] in SOLVERS_WITH_PROGRESS
            if not compile and not progress and not solvers.available(tr, p['solver'], options):
                return None
            solver = OCPSolver(tr, p['solver'], options, progress=progress)
            if fatrop:
                solver.solver = SolverProcess(solver.solver, p['solve_timeout'])
            self._solvers[key] = solver
        return self._solvers[key]

    def stop(self):
        """From any thread, for good (a node shutting down): the running solve ends with success False (a
        fatrop solve at once, its child process killed; an ipopt or sqpmethod solve at its next iteration;
        iLQR/DDP's and a JIT compile run on), and so does every later one (but iLQR/DDP's), before it starts."""
        self.stopped = True
        for solver in list(self._solvers.values()):
            if isinstance(getattr(solver, 'solver', None), SolverProcess):
                solver.solver.stop()
            if getattr(solver, 'progress', None) is not None:
                solver.progress.stop()

    def check_options(self):
        """ParameterError if the configured solver refuses its solver_options: its solver for the defaults'
        problem is built (kept for prepare; not a JIT one that is not in the cache: that is checked when the
        first request compiles it). Every other problem with the defaults is left to prepare."""
        p = self.p
        if p['method'] == flatness.METHOD or p['method'] in ddp.METHODS:
            return
        try:
            self.solver_for(p['method'], p['knots'], p['free_final_time'], compile=False)
        except solvers.SolverOptionError as e:
            raise ParameterError(f'invalid parameters: {e}') from None
        except ValueError:
            pass

    def prepare(self) -> str:
        """Build the solver that a request with every field left to its default uses, and solve that request
        once, so that the first such request solves as fast as the later ones (a fatrop child process is
        then forked and warm; a request that comes meanwhile waits for this solve too). Not the flat method's
        (none), ilqr's and ddp's (their derivatives are compiled) nor a JIT solver's that is not in the
        cache: a compile, seconds to a minute, stays with the first request that needs it rather than
        competing with whatever starts beside the planner. Returns what it did; ValueError: the defaults
        cannot be solved (such a request is refused with the same reason)."""
        p = self.p
        what = f'{p["method"]}, N = {p["knots"]}{", free final time" if p["free_final_time"] else ""}'
        if p['method'] == flatness.METHOD:
            return f'{what}: needs no solver'
        if p['method'] in ddp.METHODS:
            return f'{what}: its compiled derivatives are built by the first request'
        if self.solver_for(p['method'], p['knots'], p['free_final_time'], compile=False) is None:
            return f'{what}: its JIT-compiled {p["solver"]} is not in the cache yet: the first request compiles it'
        warm = self.plan()
        return (f'{what} with {p["solver"]}: solver built, defaults solved once in '
                f'{1e3 * warm.trajectory.solve_time:.0f} ms{"" if warm.success else " (" + warm.message + ")"}')

    def plan(self, start=None, goal=None, horizon=None, knots=None, method=None, dense_samples: int = 0,
             free_final_time=None, robot: str = '', listener=None) -> Plan:
        """Solve one request; None, 0 or empty takes the configured default. free_final_time None: the
        configured choice when no horizon is given, a fixed time when one is. robot '': any, else it must be
        the robot planned for. listener(iteration, objective, violation, elapsed) -> stop: per-iteration
        progress (ipopt, sqpmethod; with other solvers it is not called); True stops the solve.

        Raises PlanRequestError for a malformed request; a solver failure is a Plan with success False.
        """
        p = self.p
        if robot and robot != p['robot']:
            raise PlanRequestError(f'robot: this planner plans for {p["robot"]}, not {robot}')
        start = self.start if start is None or len(start) == 0 else self._state('start', start, False, PlanRequestError)
        method = method or p['method']
        if method not in METHODS:
            raise PlanRequestError(f'method: unknown {method!r}; known: {", ".join(METHODS)}')
        knots = knots or p['knots']
        if not MIN_KNOTS <= knots <= p['max_knots']:
            raise PlanRequestError(f'knots: {knots} is out of range [{MIN_KNOTS}, {p["max_knots"]}]')
        configured_time = horizon is None or horizon == 0
        horizon = p['horizon'] if configured_time else float(horizon)
        if not 0 <= horizon <= p['max_horizon']:
            raise PlanRequestError(f'horizon: must be in (0, max_horizon = {p["max_horizon"]}] s (0 = the configured '
                                   f'{p["robot"]} horizon, {p["horizon"]} s); got {horizon}')
        if not 0 <= dense_samples <= MAX_DENSE:
            raise PlanRequestError(f'dense_samples: must be within [0, {MAX_DENSE}], got {dense_samples}')
        if method == flatness.METHOD:  # horizon 0 there: as fast as the limits allow, waypoints' own times
            routed = goal is not None and 0 < len(goal) != self.model.nx
            flat_horizon = 0.0 if free_final_time or (configured_time and routed) else horizon
            return self._flat_plan(start, goal, flat_horizon, knots, dense_samples)
        goal = self.goal if goal is None or len(goal) == 0 else self._state('goal', goal, True, PlanRequestError)
        # (a transcription bounds x(T) hard: such a plan cannot exist; x(0) is given, not bounded)
        why = problems.outside_bounds(self.model, np.where(np.isnan(goal), self.x_bounds[0], goal), *self.x_bounds)
        if why and method not in ddp.METHODS:
            raise PlanRequestError(f'goal: {why}')
        free = p['free_final_time'] and configured_time if free_final_time is None else bool(free_final_time)
        if free and not p['time_bounds']:
            raise PlanRequestError(f'free_final_time: {p["robot"]} has no time_bounds configured; give a fixed '
                                   f'horizon instead (default {p["horizon"]} s)')
        try:
            solver = self.solver_for(method, knots, free)
        except solvers.SolverOptionError:   # the configuration's fault, not the request's
            raise
        except ValueError as e:
            raise PlanRequestError(str(e)) from e
        T_guess = float(np.mean(p['time_bounds'])) if free else horizon
        guess = self._guess(start, goal, T_guess, solver.transcription.ocp)
        started = time.perf_counter()
        try:
            if self.stopped and method not in ddp.METHODS:   # (stop() stops the solvers it finds: this may be new)
                raise SolveAbandoned('the planner was stopped')
            traj = solver.solve(start, T=None if free else horizon, goal_lb=np.where(np.isnan(goal), -np.inf, goal),
                                goal_ub=np.where(np.isnan(goal), np.inf, goal), reference=self._reference(goal),
                                guess=guess, **({'listener': listener} if getattr(solver, 'progress', None) else {}))
        except SolveAbandoned as e:
            unsolved = _unsolved(solver.transcription, guess, str(e), time.perf_counter() - started)
            return Plan(p['robot'], method, unsolved, False, f'{p["solver"]}: {e}')
        ok = traj.success and np.all(np.isfinite(traj.x)) and np.all(np.isfinite(traj.u))
        # a start outside the bounds is planned (a plan may lead back inside); a failure says so
        outside = '' if ok else problems.outside_bounds(self.model, start, *self.x_bounds)
        message = (f'{method}, N = {knots}: cost {traj.cost:.6g}, T = {traj.T:.4g} s, {traj.iterations} iterations'
                   if ok else f'{method if method in ddp.METHODS else p["solver"]} did not converge ({traj.status}) '
                   f'after {traj.iterations} iterations' + (f'; the start is {outside}' if outside else ''))
        dense = traj.dense(dense_samples) if ok and dense_samples > 0 else None
        return Plan(p['robot'], method, traj, bool(ok), message, dense)

    def _flat_plan(self, start, goal, horizon, knots, dense_samples) -> Plan:
        """A plan by differential flatness (no NLP); horizon 0: see FlatPlanner.plan."""
        if self.flat is None:
            raise PlanRequestError(f'method: {flatness.METHOD} needs a flat robot ({", ".join(flatness.FLAT_ROBOTS)}), '
                                   f'not {self.p["robot"]}')
        try:
            traj, ok, message = self.flat.plan(start, goal, horizon, knots)
        except flatness.RouteError as e:
            raise PlanRequestError(str(e)) from e
        dense = traj.dense(dense_samples) if ok and dense_samples > 0 else None
        return Plan(self.p['robot'], flatness.METHOD, traj, ok, message, dense)

    def _reference(self, goal):
        """r = [goal (free components 0); zero control], for costs that weigh the distance to the goal."""
        return np.concatenate([np.nan_to_num(goal), np.zeros(self.model.nu)])

    def _guess(self, start, goal, T, ocp):
        """Straight line from start to goal (free components stay put), controls mid-range or 0."""
        end = np.where(np.isnan(goal), start, goal)
        lo, hi = ocp.u_lb, ocp.u_ub
        u_mid = np.where(np.isfinite(lo) & np.isfinite(hi), (lo + hi) / 2, 0.0)
        return [0.0, T], np.vstack([start, end]), np.vstack([u_mid, u_mid]), T


def _unsolved(tr, guess, status: str, seconds: float) -> Trajectory:
    """The initial guess ``guess`` (t, x, u, T) at the knots of ``tr``, as the trajectory of a solve that
    did not answer (success False, no cost) after ``seconds`` (its solve_time)."""
    w = tr.initial_guess(*guess)
    v = tr.read(w, tr.parameters(guess[1][0], guess[3], np.zeros(tr.ocp.nr)))
    return Trajectory(t=np.linspace(0.0, guess[3], tr.N + 1), x=v['X'], u=v['U'], success=False, status=status,
                      solve_time=seconds, transcription=tr, w=w)
