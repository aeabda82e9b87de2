"""Trajectories of differentially flat robots without optimization: choose the flat output, read off the
states and controls.

Flat outputs here: (x, y) of the unicycle (diff-drive base), (x, z) of the planar quadrotor. The output
is a minimum-snap spline through timed waypoints (curve.py); states and controls follow in closed form
(unicycle.py, quadrotor.py). Control limits are met by scaling time uniformly (v and omega scale as 1/c
when time is stretched by c; the quadrotor's thrusts move towards hover), or the plan is refused.
"""
import time

import numpy as np

from .. import models
from ..config import Param, one_of, positive
from ..trajectory import Trajectory
from . import route
from .curve import Piece
from .quadrotor import QuadrotorPath
from .route import PATHS, RouteError
from .unicycle import UnicyclePath

METHOD = 'flatness'
FLAT_MODELS = ('unicycle', 'quadrotor')
# the robots (config/<robot>.yaml) whose model is one of FLAT_MODELS: diffdrive (a unicycle), quadrotor
FLAT_ROBOTS = tuple(r for r, make in models.FROM_MJCF.items() if make.__module__.rsplit('.', 1)[-1] in FLAT_MODELS)
SCALE_STEP = 1.05   # the quadrotor's time-scale search: factors SCALE_STEP^k
NOMINAL_DURATION = 20.0   # [s] a named path's duration before a free-time request scales it to the limits

SCHEMA = [
    Param('path', 'str', '', 'flatness: named path flown from the start pose ("" = none): ' + ', '.join(PATHS),
          one_of('', *PATHS)),
    Param('path_size', 'floats', [2.0, 1.0], 'flatness: extent of the named path [m], along and across its axis'),
    Param('waypoints', 'floats', [], 'flatness: default waypoints, rows [t, p1, p2, mode] (see flatness/route.py)'),
    Param('time_scaling', 'bool', True, 'flatness: slow a plan down uniformly when it would exceed the control '
          'limits (false: refuse it)'),
    Param('max_time_scale', 'float', 20.0, 'flatness: the most a plan may be slowed down', positive),
]


class Exact:
    """Stands where a Trajectory keeps its transcription: samples the flat plan exactly."""

    def __init__(self, path):
        self.path = path

    def interpolate(self, traj, t):
        return self.path.sample(t)


class FlatPlanner:
    """Flat plans for ``model`` within the control box u_lb, u_ub (nu,) (and, for a diff-drive base, its
    wheel limit). ``params``: the planner's validated parameters; ``default_goal``: its goal state."""

    def __init__(self, model, params: dict, u_lb, u_ub, default_goal):
        if model.name not in FLAT_MODELS:
            raise ValueError(f'{METHOD}: {model.name} has no flat output here (flat: {", ".join(FLAT_MODELS)})')
        self.model, self.p = model, params
        self.u_lb, self.u_ub = np.asarray(u_lb, float), np.asarray(u_ub, float)
        self.default_goal = np.asarray(default_goal, float)
        self.unicycle = model.name == 'unicycle'
        if len(params['path_size']) != 2 or min(params['path_size']) <= 0:
            raise ValueError(f'path_size: needs 2 lengths > 0, got {params["path_size"]}')
        if params['waypoints']:
            route.rows_of(params['waypoints'])

    # -- the request ----------------------------------------------------------------------------------
    def plan(self, start, goal, horizon: float, knots: int):
        """(Trajectory, success, message) for ``start`` (nx,), ``goal`` (empty: the configured path,
        waypoints or goal state; nx values: a rest-to-rest move to that state; rows of 4: waypoints) and
        ``horizon`` [s] (0: waypoint times as given, other routes as fast as the limits allow).
        Raises RouteError for a request that describes no flat plan."""
        started = time.perf_counter()
        start = np.asarray(start, float)
        self._check_start(start)
        build, what, free = self._route(start, goal, horizon)
        path, scale, note = self._scaled(build, free)
        t = np.linspace(0.0, path.T, knots + 1)
        x, u = path.sample(t)
        ok = note is None
        if ok:
            peak = np.max(np.abs(self._dense(path)[1]), axis=0)
            slowed = f' (slowed down x{scale:.3g} for the limits)' if scale > 1 + 1e-9 else ''
            message = f'{METHOD}: {what}, T = {path.T:.3f} s{slowed}, ' + ', '.join(
                f'|{n}| <= {v:.3g}' for n, v in zip(self.model.control_names, peak))
        else:
            message = f'{METHOD}: {what}: {note}'
        traj = Trajectory(t, x, u, cost=path.snap_energy(), success=ok, status='flat' if ok else 'limits',
                          solve_time=time.perf_counter() - started, transcription=Exact(path))
        return traj, ok, message

    def _check_start(self, start):
        if self.unicycle:
            return
        if np.any(np.abs(start[[2, 3, 4, 5]]) > 1e-9):
            raise RouteError(f'start: a flat output from rest starts hovering level (theta and rates 0), got '
                             f'{start.tolist()}')

    def _route(self, start, goal, horizon):
        """(build(c) -> path slowed down by c, description, free timing)."""
        goal = np.asarray([] if goal is None else goal, float).reshape(-1)
        nx = self.model.nx
        if goal.size == 0:
            if self.p['path']:
                return self._named(start, horizon)
            if self.p['waypoints']:
                return self._waypoints(start, route.rows_of(self.p['waypoints']), horizon)
            goal = self.default_goal
        if goal.size == nx:
            return self._to_goal(start, goal, horizon)
        return self._waypoints(start, route.rows_of(goal), horizon)

    def _named(self, start, horizon):
        name, size = self.p['path'], self.p['path_size']
        free = horizon == 0
        rows = PATHS[name](horizon or NOMINAL_DURATION, size)
        if self.unicycle:   # set off along the start heading
            first = route.legs([0.0, 0.0], rows)[0]
            m, a, _ = Piece(first.t, first.points).first_nonvanishing(0.0)
            turn = start[2] - np.arctan2(first.eta * a[1], first.eta * a[0])
            c, s = np.cos(turn), np.sin(turn)
            rows[:, 1:3] = rows[:, 1:3] @ np.array([[c, s], [-s, c]])
        rows[:, 1:3] += start[:2]
        build = self._builder(start, rows, None)
        return build, f'{name} {size[0]:g} m x {size[1]:g} m', free

    def _waypoints(self, start, rows, horizon):
        rows = np.array(rows, float)
        route.legs(start, rows)   # refuses bad waypoints in the request's own times
        if horizon > 0 and np.isfinite(rows[-1, 0]) and rows[-1, 0] > 0:
            rows[:, 0] *= horizon / rows[-1, 0]
        if not self.unicycle and np.any(rows[:, 3] < 0):
            raise RouteError('waypoints: driving backwards (mode < 0) is for a ground robot')
        return self._builder(start, rows, None), f'{len(rows)} waypoints', False

    def _to_goal(self, start, goal, horizon):
        if np.any(np.isinf(goal)):
            raise RouteError(f'goal: must be finite or NaN (free), got {goal.tolist()}')
        if not self.unicycle:
            rest = goal[[2, 3, 4, 5]]
            if np.any(np.abs(rest[np.isfinite(rest)]) > 1e-9):
                raise RouteError(f'goal: a flat output ends at rest, hovering level (theta and rates 0 or NaN); '
                                 f'got {goal.tolist()} (a flip needs an optimizing method)')
        end = np.where(np.isnan(goal[:2]), start[:2], goal[:2])
        final_heading = goal[2] if self.unicycle else None
        if np.linalg.norm(end - start[:2]) < route.MIN_STEP:
            if not self.unicycle:
                raise RouteError('goal: the goal position coincides with the start')
            return self._turn_only(start, final_heading), 'turn in place', True
        rows = np.array([[horizon or 1.0 + np.linalg.norm(end - start[:2]), end[0], end[1], 2.0]])
        return self._builder(start, rows, final_heading), 'rest to rest', horizon == 0

    def _builder(self, start, rows, final_heading):
        if self.unicycle:
            return lambda c: UnicyclePath(start, route.legs(start, rows, c), self.turn_rate / c, final_heading)
        return lambda c: QuadrotorPath([Piece(leg.t, leg.points) for leg in route.legs(start, rows, c)], self.model)

    def _turn_only(self, start, heading):
        if not np.isfinite(heading) or abs(heading - start[2]) < 1e-9:
            raise RouteError('goal: equals the start (same position, same or free heading): nothing to plan')
        return lambda c: UnicyclePath(start, [], self.turn_rate / c, heading)

    # -- limits ---------------------------------------------------------------------------------------
    @property
    def turn_rate(self) -> float:
        """The yaw rate [rad/s] a turn in place peaks at: the tighter of the omega box and the wheels."""
        limits = [self.u_ub[1], -self.u_lb[1]]
        if 'drive' in self.model.params:
            limits.append(self.model.params['drive'].omega_max)
        return float(min(limits))

    @staticmethod
    def _dense(path):
        return path.sample(np.linspace(0.0, path.T, max(2001, int(200 * path.T))))

    def load(self, path) -> float:
        """The plan's largest use of its limits (1 = at a limit); inf where no slowing down can help."""
        u = self._dense(path)[1]
        with np.errstate(divide='ignore', invalid='ignore'):
            ratio = np.where(u > 0, u / self.u_ub, np.where(u < 0, u / self.u_lb, 0.0))
        ratio = np.where(np.isnan(ratio) | (ratio < 0), np.inf, ratio)
        worst = float(np.max(ratio))
        if 'drive' in self.model.params:
            worst = max(worst, float(np.max(self.model.params['drive'].wheel_load(u[:, 0], u[:, 1]))))
        return worst

    def _scaled(self, build, free):
        """(path, time scale c, why it cannot be flown or None)."""
        path = build(1.0)
        if self.unicycle:   # the controls scale exactly as 1/c
            need = self.load(path)
            if not np.isfinite(need):
                return path, 1.0, self._refusal('needs a control of a sign its bounds exclude', path)
            if free or need > 1.0:
                if not free and not self.p['time_scaling']:
                    return path, 1.0, self._refusal(f'exceeds the limits x{need:.3g} and time_scaling is off', path)
                if need > self.p['max_time_scale'] and not free:
                    return path, 1.0, self._refusal(f'exceeds the limits x{need:.3g} > max_time_scale', path)
                path = build(need)
                return path, need, None
            return path, 1.0, None
        c = 1.0
        while self.load(path) > 1.0:
            if not self.p['time_scaling']:
                return path, 1.0, self._refusal('exceeds the thrust limits and time_scaling is off', path)
            c *= SCALE_STEP
            if c > self.p['max_time_scale']:
                return build(1.0), 1.0, self._refusal(f'exceeds the thrust limits even slowed down '
                                                      f'x{self.p["max_time_scale"]:g}', build(1.0))
            path = build(c)
        return path, c, None

    def _refusal(self, why, path):
        u = self._dense(path)[1]
        return (f'cannot be flown: {why} (controls range {np.round(u.min(axis=0), 3).tolist()} .. '
                f'{np.round(u.max(axis=0), 3).tolist()}, limits {self.u_lb.tolist()} .. {self.u_ub.tolist()})')
