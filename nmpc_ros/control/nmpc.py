"""Receding-horizon NMPC on the same OCP/transcription/solver core as the planner.

Each step solves min ∫ (x - x_ref)'Q(x - x_ref) + (u - u_ref)'R(u - u_ref) dt over N intervals of dt (plus
a terminal cost), starting at the measured state, warm-started by the previous solution moved forward by
the time elapsed since it was computed (the control period need not equal dt). Schemes: a full solve
(ipopt, fatrop, sqpmethod) or real-time iteration ('rti': one SQP step per control period, warm-started
with the previous primal and dual solution; 'codegen': the same step generated to C and loaded).

A full solve runs in a child process (solver_process) and is abandoned after ``state_timeout`` s: a
command computed later would come from a state the supervisor already calls stale, and fatrop can loop
for ever (README "Bad input"). An abandoned step fails like any failed solve (no iterate to continue from:
the next one starts from the same warm start, moved on).
"""
import threading
from dataclasses import dataclass, replace

import numpy as np

from .. import problems, transcription
from ..codegen import library
from ..solver_process import SolveAbandoned, SolverProcess
from ..solvers import OCPSolver, merge

# One SQP iteration per step; the QP solver is capped too (an uncapped qrqp took ~90 ms on a few steps).
RTI_OPTIONS = {'max_iter': 1, 'tol_pr': 1e-6, 'tol_du': 1e-6, 'qpsol': 'qrqp',
               'qpsol_options': {'max_iter': 50, 'print_iter': False, 'print_header': False,
                                 'error_on_fail': False}}


@dataclass
class StepResult:
    """One control step: u (nu,), solver verdict and statistics, and the predicted horizon."""

    u: np.ndarray
    success: bool
    status: str
    iterations: int
    solve_time: float
    cost: float
    trajectory: object  # Trajectory of the horizon (t from 0), or None
    converged: bool = True  # False: success from an iterate the solver stopped at (feasible, not optimal)


class NMPC:
    """N steps of dt [s] on ``model``; ``params`` as validated by nmpc_node's schema (Q, R, Qf, bounds,
    solver, solver_options, method, integrator, feasible_tolerance...). A solve that stops short of
    convergence (the iteration limit) still counts when its point is feasible to ``feasible_tolerance``:
    a dynamically consistent plan from the measured state, only not optimal (as a real-time iteration).
    Any finite last iterate warm-starts the next step; ``reset`` forgets it (a cold start). ``close`` stops
    the solver process."""

    def __init__(self, model, params: dict, N: int, dt: float, method: str = 'multiple_shooting'):
        self.model, self.N, self.dt = model, N, dt
        ocp = problems.build_ocp(model, params, terminal_constraint=False,
                                 state_bound_penalty=params['state_bound_penalty'])
        tr = transcription.create(method, ocp, N, integrator=params['integrator'], steps=params['integrator_steps'],
                                  degree=params['radau_degree'])
        self.backend, self.options = params['solver'], problems.solver_options(params)
        self.rti = self.backend in ('rti', 'codegen')
        self.deadline = params['state_timeout']
        self.cflags = None
        if self.backend == 'codegen':
            self.options, self.cflags = library.split_options(self.options)
        self.solver = self._build(tr, self.options)
        self.ocp = ocp
        self.rebuilt = None           # a solver built in the background with new options (see set_options)
        self.feasible_tol = params['feasible_tolerance']
        self.previous, self.previous_t = None, 0.0

    def _build(self, tr, options) -> OCPSolver:
        """The solver of the configured kind for solver ``options``: an nlpsol, or for codegen the rti
        step generated to C and loaded (nmpc_ros/codegen)."""
        backend, nlpsol_options = ('sqpmethod', merge(RTI_OPTIONS, options)) if self.rti else (self.backend, options)
        solver = OCPSolver(tr, backend, nlpsol_options)
        if self.backend == 'codegen':
            solver.solver = library.load(solver.solver, tr, self.dt, nlpsol_options, self.cflags)
        elif not self.rti:  # (one SQP iteration with a capped QP is bounded by itself)
            solver.solver = SolverProcess(solver.solver, self.deadline)
        return solver

    def close(self):
        """Stop the solver processes (a next step would start them again)."""
        _stop(self.solver)
        if self.rebuilt is not None:
            _stop(self.rebuilt[0])

    def set_options(self, changes: dict, done=None):
        """Rebuild the solver with ``changes`` merged into its options, in a background thread (the current
        solver keeps running meanwhile); the next step after it is ready uses it, warm start included (same
        transcription). A JIT solver is re-linked from the compiled objects (ccache): seconds, no compile.
        done(error or None) is called when the new solver is ready or failed."""
        options = merge(self.options, changes)

        def build():
            try:
                self.rebuilt = (self._build(self.solver.transcription, options), options)
            except Exception as e:  # a refused option: the running solver stays
                return done and done(e)
            return done and done(None)
        threading.Thread(target=build, name='nmpc_rebuild', daemon=True).start()

    def reset(self):
        """Forget the warm start (e.g. after a jump in the state or the reference)."""
        self.previous = None

    def horizon_times(self, t0: float) -> np.ndarray:
        """Absolute times [s] of the N + 1 knots of a horizon starting at t0."""
        return t0 + self.dt * np.arange(self.N + 1)

    def warm_start(self, elapsed: float):
        """The previous solution moved ``elapsed`` s forward: shifted by whole intervals, and when
        ``elapsed`` is not a whole number of them, its primal values re-sampled through its own
        interpolation at the new knot times (held at its end)."""
        prev, tr = self.previous, self.solver.transcription
        intervals = int(round(elapsed / self.dt))
        moved = prev
        for _ in range(min(intervals, self.N)):
            moved = tr.shift(moved)
        if abs(elapsed - intervals * self.dt) < 1e-9:
            return moved
        knots = self.dt * np.arange(self.N + 1)
        x, u = prev.sample(knots + elapsed)
        return replace(moved, w=tr.initial_guess(knots, x, u, self.N * self.dt))

    def step(self, x, x_ref, u_ref, t: float = None) -> StepResult:
        """Solve from state x (nx,) measured at time t [s] for references x_ref (N+1, nx), u_ref (N+1, nu) at
        the horizon's knots (t None: one dt after the previous step)."""
        if self.rebuilt is not None:
            _stop(self.solver)
            (self.solver, self.options), self.rebuilt = self.rebuilt, None
        reference = np.hstack([x_ref, u_ref])
        prev, T = self.previous, self.N * self.dt
        t = self.previous_t + self.dt if t is None else t
        try:
            if prev is None or not 0 <= t - self.previous_t < T:
                guess = ([0.0, T], np.vstack([x, x_ref[-1]]), u_ref[[0, -1]], T)
                sol = self.solver.solve(x, T=T, reference=reference, guess=guess)
            else:
                sol = self.solver.solve(x, T=T, reference=reference, warm=self.warm_start(t - self.previous_t))
        except SolveAbandoned as e:  # a failed solve without an iterate: the warm start stays
            return StepResult(np.full(self.model.nu, np.nan), False, str(e), 0, self.deadline, np.nan, None,
                              converged=False)
        finite = np.all(np.isfinite(sol.u)) and np.all(np.isfinite(sol.x))
        usable = not sol.success and sol.violation <= self.feasible_tol  # stopped early at a feasible point
        ok = finite and (sol.success or self.rti or usable)
        if finite:  # a failed solve's last iterate still starts the next one (continuation, as in RTI)
            self.previous, self.previous_t = sol, t
        status = f'{sol.status}: stopped at a feasible iterate (violation {sol.violation:.1e})' if usable else sol.status
        return StepResult(sol.u[0].copy(), bool(ok), status, sol.iterations, sol.solve_time, sol.cost,
                          sol if ok else None, converged=bool(sol.success or self.rti))


def _stop(solver: OCPSolver):
    """Stop the solver process of ``solver``, if it has one."""
    if isinstance(solver.solver, SolverProcess):
        solver.solver.close()
