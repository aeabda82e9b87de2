"""The control loop with its safety rules, independent of ROS: one call per control period turns the
latest state into a command that is always finite and within the actuator limits.

Modes: setpoint (NMPC to a fixed state), track (NMPC along a plan), tvlqr (TVLQR along a plan),
open_loop (replay the plan's controls; a baseline that shows why feedback is needed), lqr_tree (a saved
LQR-tree, control/lqr_tree.py; NMPC to the setpoint, WARN, outside all its funnels), vhc (an orbit on a
virtual holonomic constraint, control/vhc.py).
Rules: no fresh state -> safe command, ERROR. No plan yet (plan modes) -> safe command, ERROR. Before
the first state or plan has had ``startup_grace`` s to arrive, the safe command is a normal start-up:
level WAIT, not ERROR (a state that goes stale later is always an ERROR).
A failed NMPC solve -> the previous solution shifted to now while it lasts (WARN; the failed iterate
warm-starts the next solve), then the safe command (ERROR) for that period and a cold start from the
state measured next: the controller never gives up while it has a valid state. Every command is clamped
to the limits; a non-finite one becomes the safe command. After a plan ends, its goal is held: the goal
state with the control that keeps it there (control.lqr.equilibrium_control), not the plan's last control.
"""
from dataclasses import dataclass, field

import numpy as np

from .. import problems
from . import settings
from .lqr import equilibrium_control
from .ilqr_mpc import ILQRMPC
from .nmpc import NMPC
from .lqr_tree import follower
from .reference import AngleTracker, PlanReference, Setpoint
from .tvlqr import TVLQR
from .vhc import VHCMode


@dataclass
class Command:
    """The outcome of one control period."""

    u: np.ndarray
    level: str                    # 'OK', 'WAIT' (starting up: safe command), 'WARN' or 'ERROR'
    message: str
    solve_time: float = 0.0       # [s], 0 when nothing was solved
    iterations: int = 0
    prediction: object = None     # (t (N+1,), x (N+1, nx), u (N+1, nu)) of the NMPC horizon, absolute t


@dataclass
class Window:
    """Recent per-step figures for diagnostics."""

    solve_times: list = field(default_factory=list)
    iterations: list = field(default_factory=list)
    costs: list = field(default_factory=list)
    step_times: list = field(default_factory=list)
    paths: list = field(default_factory=list)   # [s] a state's arrival in the node to its command's publish
    misses: int = 0

    def summary(self) -> dict:
        st, dt = np.array(self.solve_times), np.diff(self.step_times)
        return {'solve_times_ms': ' '.join(f'{1e3 * v:.3f}' for v in st),
                'solve_time_median_ms': float(1e3 * np.median(st)) if st.size else 0.0,
                'solve_time_max_ms': float(1e3 * st.max()) if st.size else 0.0,
                'iterations_median': float(np.median(self.iterations)) if self.iterations else 0.0,
                'cost_median': float(np.median(self.costs)) if self.costs else float('nan'),
                'rate_hz': float(dt.size / dt.sum()) if dt.sum() > 0 else 0.0, 'deadline_misses': self.misses,
                'command_path_median_ms': float(1e3 * np.median(self.paths)) if self.paths else 0.0,
                'command_path_max_ms': float(1e3 * np.max(self.paths)) if self.paths else 0.0}


class ControlLoop:
    """See the module docstring. ``params``: validated against control.settings.SCHEMA; ``model``: the
    robot. Raises ParameterError for parameters that do not fit the model."""

    def __init__(self, model, params: dict):
        self.model, self.p = model, params
        self.v = settings.resolve(model, params)
        self.mode = params['mode']
        self.period = 1.0 / params['rate']
        self.angles = self.v['angles']
        self.track_angles = AngleTracker(self.angles)
        self.nmpc = None
        self.tree = follower(model, params)
        if self.mode in ('setpoint', 'track', 'lqr_tree'):
            controller = ILQRMPC if params['solver'] == 'ilqr' else NMPC
            self.nmpc = controller(model, params, params['horizon_steps'], params['dt'], params['method'])
        self.u_lb, self.u_ub, self.safe = self.v['u_lb'], self.v['u_ub'], self.v['safe_command']
        self.vhc = VHCMode(model, params) if self.mode == 'vhc' else None
        self.setpoint = Setpoint(self.v['setpoint'], self.v['setpoint_control'])
        self.plan, self.plan_start, self.tvlqr = None, 0.0, None
        self.fallback = None          # (start time, Trajectory) of the last good NMPC solution
        self.pending = None           # (t, horizon times, Trajectory or None) of a step whose after_command is due
        self.next_t = None            # time [s] of the next step to prepare (after_command -> prepare)
        self.window = Window()
        self.started = None           # controller clock [s] of the first step (for the start-up grace)

    def warm_up(self):
        """One solve from the setpoint, forgotten afterwards: loads and touches the solver before the first
        real state, so that the first control step takes as long as any other."""
        if self.nmpc is not None:
            times = self.nmpc.horizon_times(0.0)
            self.nmpc.step(self.setpoint.x_ref if self.setpoint.x_ref.size else np.zeros(self.model.nx),
                           *self.setpoint.at(times) if self.mode == 'setpoint' else
                           (np.zeros((len(times), self.model.nx)), np.zeros((len(times), self.model.nu))), 0.0)
            self.nmpc.reset()

    def set_setpoint(self, x_ref):
        """A new target state (nx,) for setpoint mode, used from the next step on. Raises ValueError."""
        if self.mode != 'setpoint':
            raise ValueError(f'the setpoint is used in setpoint mode only (this controller runs {self.mode})')
        x_ref = np.asarray(x_ref, float).reshape(-1)
        if x_ref.size != self.model.nx or not np.all(np.isfinite(x_ref)):
            raise ValueError(f'a setpoint needs {self.model.nx} finite values ({", ".join(self.model.state_names)})')
        problem = problems.outside_bounds(self.model, x_ref, self.v['x_lb'], self.v['x_ub'])
        if problem:
            raise ValueError(problem)
        self.setpoint = Setpoint(x_ref, self.setpoint.u_ref)

    def set_iteration_limit(self, key: str, value, done=None):
        """Change the iteration limit ``key`` (settings.ITERATION_LIMITS of the configured solver) to
        ``value`` (>= 1). iLQR's apply at the next step; an NLP solver is rebuilt in the background with
        it (done(error or None) when ready) while the current one keeps running. Raises ValueError."""
        solver = self.p['solver']
        if key not in settings.ITERATION_LIMITS.get(solver, ()):
            raise ValueError(f'solver_options.{solver}.{key} is not an iteration limit of {solver} that can change '
                             f'live ({", ".join(settings.ITERATION_LIMITS.get(solver, ())) or "none"})')
        if self.nmpc is None:
            raise ValueError(f'{self.mode} mode runs no NMPC solver')
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise ValueError(f'an iteration limit must be an integer >= 1, got {value!r}')
        if solver == 'ilqr':
            setattr(self.nmpc, key, value)
            return done and done(None)
        *parents, leaf = key.split('.')
        change = {leaf: value}
        for name in reversed(parents):
            change = {name: change}
        self.nmpc.set_options(change, done)

    def set_weights(self, name: str, values):
        """Change the NMPC cost weight ``name`` (Q, R, Qf or fuel; diagonal, >= 0; [] = zeros, as at start-up)
        from the next step on, without rebuilding the solver (the weights are NLP parameters). Raises
        ValueError."""
        if self.nmpc is None:
            raise ValueError(f'{name} weighs the NMPC cost; {self.mode} mode runs no NMPC')
        if np.any(np.asarray(values, float) < 0):
            raise ValueError('weights must be >= 0')
        if name == 'Qf' and 'Qf' not in self.nmpc.ocp.weights.names:
            raise ValueError('the controller was started without a terminal cost; configure Qf at start-up')
        weights = self.nmpc.ocp.weights
        if len(values) == 0 and name in weights.names:
            values = np.zeros_like(weights.get(name))
        weights.set({name: values})

    @property
    def needs_plan(self) -> bool:
        return self.mode in ('track', 'tvlqr', 'open_loop')

    def set_plan(self, t, x, u, start):
        """Follow the plan (t (M,) from 0, x (M, nx), u (M, nu)) from absolute time ``start`` [s] on (None:
        from the time of the next step's state, e.g. when building the plan's gains took a while).

        Raises ValueError (and keeps the current plan) if it does not fit the model.
        """
        self.use_plan(self.build_plan(t, x, u), start)

    def build_plan(self, t, x, u) -> tuple:
        """(PlanReference, its TVLQR in tvlqr mode, else None) of the plan (t, x, u) as ``set_plan`` takes it,
        without changing the loop: the gains (~0.25 s for 2 s of plan) can be built while it steps.
        Raises ValueError if the plan does not fit the model."""
        x, u = np.atleast_2d(x), np.atleast_2d(u)
        if x.shape[1] != self.model.nx or u.shape[1] != self.model.nu:
            raise ValueError(f'plan has {x.shape[1]} states and {u.shape[1]} controls, the model '
                             f'{self.model.nx} and {self.model.nu}')
        plan = PlanReference(t, x, u, u_end=equilibrium_control(self.model, x[-1], u[-1], self.u_lb, self.u_ub))
        tvlqr = TVLQR(self.model, plan, self.v['tvlqr_Q'], self.v['tvlqr_R'], angles=self.angles) \
            if self.mode == 'tvlqr' else None
        return plan, tvlqr

    def use_plan(self, built: tuple, start):
        """Follow ``built`` (build_plan's) from absolute time ``start`` [s] on (None: from the next step's state)."""
        plan, tvlqr = built
        if self.mode == 'tvlqr':
            self.tvlqr = tvlqr
        self.plan, self.plan_start = plan, start
        self.fallback, self.pending = None, None
        if self.nmpc:
            self.nmpc.reset()

    def restart(self):
        """Forget everything tied to the old time line (the state's time went back: a restarted
        simulator): the warm start, the fallback solution and, in the plan modes, the plan."""
        self.fallback, self.pending = None, None
        if self.nmpc:
            self.nmpc.reset()
        if self.needs_plan:
            self.plan, self.tvlqr = None, None

    def step(self, t: float, x, state_age: float, now: float) -> Command:
        """The command for the state x (nx,) measured at time t [s], received ``state_age`` s ago
        (x None: no valid state yet); ``now`` [s] is the controller's clock (for the achieved rate)."""
        self.window.step_times.append(now)
        self.started = now if self.started is None else self.started
        starting = now - self.started < self.p['startup_grace']
        if x is None:
            return self._safe('no valid state received yet', 'WAIT' if starting else 'ERROR')
        if state_age > self.p['state_timeout']:
            return self._safe(f'stale state: last one {state_age:.3f} s ago (timeout {self.p["state_timeout"]} s)')
        if np.any(np.abs(x) > self.p['state_limit']):
            return self._safe(f'implausible state {np.asarray(x).tolist()} (state_limit {self.p["state_limit"]})')
        if self.needs_plan and self.plan is None:
            return self._safe(f'{self.mode}: waiting for a plan', 'WAIT' if starting else 'ERROR')
        if self.plan_start is None:
            self.plan_start = t
        if self.mode == 'tvlqr':
            return self._clamped(Command(self.tvlqr.command(t - self.plan_start, x), 'OK', 'tvlqr'))
        if self.tree:
            c = self.tree.command(t, x)
            if c:
                return self._clamped(Command(c[0], 'OK', c[1]))
            c = self._nmpc(t, x)
            c.level = 'ERROR' if c.level == 'ERROR' else 'WARN'
            c.message = f'outside every funnel of the LQR-tree: NMPC fallback, {c.message}'
            return c
        if self.mode == 'vhc':
            return self._clamped(Command(self.vhc.command(x, self.u_lb, self.u_ub), 'OK', 'vhc orbit'))
        if self.mode == 'open_loop':
            return self._clamped(Command(self.plan.at(t - self.plan_start)[1][0], 'OK', 'open loop replay'))
        return self._nmpc(t, x)

    def after_command(self):
        """The NMPC step's predicted horizon (absolute t (N+1,), x (N+1, nx), u (N+1, nu)) once its command is
        out, or None when the last step solved nothing; ``prepare`` then readies the next step. (A step that
        comes without these having been called does them first.)"""
        if self.pending is None:
            return None
        (t, times, traj), self.pending = self.pending, None
        self.next_t = t + self.period
        if traj is None:  # rti_split: the step's horizon comes from its feedback's QP solution
            traj = self.nmpc.finish()
            if traj is None:
                return None
            self.window.costs.append(traj.cost)
            self.fallback = (t, traj)
        return times, traj.x, traj.u

    def prepare(self):
        """The next NMPC step's preparation (NMPC.prepare), for a state one period after the last one."""
        if self.next_t is not None:
            t, self.next_t = self.next_t, None
            self.nmpc.prepare(t, *self._reference(self.nmpc.horizon_times(t)))

    def _reference(self, times):
        """(x_ref, u_ref) of the NMPC at the absolute times (N+1,) of a horizon."""
        if self.mode == 'track':
            return self.plan.at(times - self.plan_start)
        return self.setpoint.at(times)

    def _nmpc(self, t, x) -> Command:
        self.after_command()
        self.prepare()
        times = self.nmpc.horizon_times(t)
        x_ref, u_ref = self._reference(times)
        r = self.nmpc.step(self.track_angles(x, x_ref[0]), x_ref, u_ref, t)
        self.window.solve_times.append(r.solve_time)
        self.window.iterations.append(r.iterations)
        if r.success:
            self.pending, pred = (t, times, r.trajectory), None
            if r.trajectory is not None:
                self.window.costs.append(r.cost)
                self.fallback = (t, r.trajectory)
                pred = (times, r.trajectory.x, r.trajectory.u)
            return self._clamped(Command(r.u, 'OK' if r.converged else 'WARN', f'solved ({r.status})',
                                         r.solve_time, r.iterations, pred))
        if self.fallback is not None:
            start, prev = self.fallback
            if 0 <= t - start < prev.T:
                u = prev.sample(t - start)[1][0]
                return self._clamped(Command(u, 'WARN', f'solver failed ({r.status}); using the previous '
                                             f'solution, {t - start:.3f} s on', r.solve_time, r.iterations))
        self.fallback = None
        self.nmpc.reset()  # the next period starts cold from the state it measures
        return self._safe(f'solver failed ({r.status}) and no previous solution is left; the next step starts '
                          f'cold from the measured state')

    def _clamped(self, c: Command) -> Command:
        if not np.all(np.isfinite(c.u)):
            return self._safe(f'non-finite command from {self.mode}')
        c.u = np.clip(c.u, self.u_lb, self.u_ub)
        return c

    def _safe(self, why: str, level: str = 'ERROR') -> Command:
        return Command(self.safe.copy(), level, why)

    def close(self):
        """Stop what runs beside the loop (the NMPC's solver process); a next step would start it again."""
        getattr(self.nmpc, 'close', lambda: None)()

    def deadline_missed(self):
        self.window.misses += 1

    def command_path(self, seconds: float):
        """Record the time [s] from a state's arrival to its command's publish (the caller's measure)."""
        self.window.paths.append(seconds)

    def report(self) -> dict:
        """Figures of the steps since the last report (then forgotten), and the followed plan's start [s]."""
        summary, self.window = self.window.summary(), Window()
        if self.plan is not None and self.plan_start is not None:
            summary['plan_start'] = self.plan_start
        return summary
