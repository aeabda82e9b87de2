"""Receding-horizon NMPC on the same OCP/transcription/solver core as the planner.

Each step solves min ∫ (x - x_ref)'Q(x - x_ref) + (u - u_ref)'R(u - u_ref) dt over N intervals of dt (plus
a terminal cost), starting at the measured state, warm-started by the previous solution moved forward by
the time elapsed since it was computed (the control period need not equal dt). Schemes: a full solve
(ipopt, fatrop, sqpmethod) or real-time iteration ('rti': one SQP step per control period, warm-started
with the previous primal and dual solution; 'codegen': the same step generated to C and loaded;
'rti_split': that step split into preparation and feedback, control/rti.py).

Between steps, ``prepare`` (called once the command is out) moves the warm start to the predicted time of
the next step (rti_split: and linearizes and condenses the QP there, so that a state waits for one QP
solve); a step at another time does it itself (rti_split: only one with other references or weights). An rti_split step
returns its command at once and its horizon from ``finish``.

A full solve runs in a child process (solver_process) and is abandoned after ``state_timeout`` s: a
command computed later would come from a state the supervisor already calls stale, and fatrop can loop
for ever (README "Bad input"). An abandoned step fails like any failed solve (no iterate to continue from:
the next one starts from the same warm start, moved on).
"""
import threading
import time
from dataclasses import dataclass, replace

import numpy as np

from .. import problems, transcription
from ..codegen import library
from ..solver_process import SolveAbandoned, SolverProcess
from ..solvers import JIT_OPTIONS, OCPSolver, merge
from ..trajectory import Trajectory
from .rti import RealTimeIteration

# One SQP iteration per step; the QP solver is capped too (an uncapped qrqp took ~90 ms on a few steps).
RTI_OPTIONS = {'max_iter': 1, 'tol_pr': 1e-6, 'tol_du': 1e-6, 'qpsol': 'qrqp',
               'qpsol_options': {'max_iter': 50, 'print_iter': False, 'print_header': False,
                                 'error_on_fail': False}}
TIME_MATCH_S = 1e-6  # a step this close to the time a warm start was prepared for [s] uses it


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
        self.rti = self.backend in ('rti', 'codegen', 'rti_split')
        self.split = self.backend == 'rti_split'
        self.pending = None           # rti_split: (Prepared, x0, dU, t) of the step whose finish is due
        self.deadline = params['state_timeout']
        self.cflags = None
        if self.backend == 'codegen':
            self.options, self.cflags = library.split_options(self.options)
        self.solver = self._build(tr, self.options)
        self.ocp = ocp
        self.rebuilt = None           # a solver built in the background with new options (see set_options)
        self.feasible_tol = params['feasible_tolerance']
        self.previous, self.previous_t = None, 0.0
        self.prepared = None          # (t [s], warm start, rti_split's Prepared or None, (x_ref, u_ref, weights))
        self._p = None                # ((x_ref, u_ref, weights), p) of the last _parameters
        self._knot_times = dt * np.arange(N + 1)   # [s] of a horizon's knots from its start
        self._solution_times = np.linspace(0.0, N * dt, N + 1)   # (as a solve's Trajectory has them)
        for a in (self._knot_times, self._solution_times):
            a.flags.writeable = False

    def _build(self, tr, options) -> OCPSolver:
        """The solver of the configured kind for solver ``options``: an nlpsol, or for codegen the rti
        step generated to C and loaded (nmpc_ros/codegen)."""
        backend, nlpsol_options = ('sqpmethod', merge(RTI_OPTIONS, options)) if self.rti else (self.backend, options)
        if self.split:  # (checked, and refused, before any solver is built; its nlpsol is never called)
            split = RealTimeIteration(tr, {k: nlpsol_options.pop(k) for k in JIT_OPTIONS if k in nlpsol_options})
        solver = OCPSolver(tr, backend, nlpsol_options)
        if self.backend == 'codegen':
            solver.solver = library.load(solver.solver, tr, self.dt, nlpsol_options, self.cflags)
        elif self.split:
            solver.split = split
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
        transcription). A JIT solver whose generated code the change leaves alone (an iteration limit) is
        compiled again from ccache's objects when ccache is installed: seconds; else the whole compile.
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
        self.previous, self.prepared, self.pending = None, None, None

    def prepare(self, t: float, x_ref, u_ref):
        """Work for a step expected at time t [s] with references x_ref (N+1, nx), u_ref (N+1, nu), done before
        its state arrives: the warm start moved to t, and for rti_split the QP around it."""
        self.finish()
        elapsed = t - self.previous_t
        if self.previous is None or not 0 <= elapsed < self.N * self.dt:
            self.prepared = None
            return
        warm = self.warm_start(elapsed)
        split = self.solver.split if self.split else None
        try:
            q = split and split.prepare(warm.w, warm.lam_g, self._parameters(warm.w[split.x0_rows], x_ref, u_ref))
        except FloatingPointError:  # the step prepares again and fails with the reason
            q = None
        refs = tuple(a if a is None or not a.flags.writeable else a.copy() for a in self._references(x_ref, u_ref))
        self.prepared = (t, warm, q, refs) if q is not None or not split else None   # (writable ones: as they were)

    def _parameters(self, x, x_ref, u_ref) -> np.ndarray:
        """The NLP's p for state x and these references; what follows x0 is reused while the references and
        the weights are the same read-only arrays (a setpoint's, unchanged weights)."""
        refs, cached = self._references(x_ref, u_ref), self._p
        if cached is None or not all(_unchanged(a, b) for a, b in zip(cached[0], refs)):
            p = self.solver.transcription.parameters(x, self.N * self.dt, np.hstack([x_ref, u_ref]), refs[2])
            cached = self._p = refs, p
        p = cached[1].copy()
        p[:self.model.nx] = x
        return p

    def _references(self, x_ref, u_ref) -> tuple:
        """What the parameters hold beyond x0 and the horizon: the references and the cost weights."""
        weights = self.ocp.weights
        return x_ref, u_ref, None if weights is None else weights.values

    def _same_references(self, prepared, x_ref, u_ref) -> bool:
        """Whether ``prepared`` was made for these references and the current weights."""
        now = self._references(x_ref, u_ref)
        return all(_unchanged(a, b) or np.array_equal(a, b) for a, b in zip(prepared[3], now))

    def _warm(self, prepared, t: float):
        """The warm start for a step at t [s]: the ``prepared`` one if it was prepared for t."""
        if prepared is not None and abs(prepared[0] - t) < TIME_MATCH_S:
            return prepared[1]
        return self.warm_start(t - self.previous_t)

    def horizon_times(self, t0: float) -> np.ndarray:
        """Absolute times [s] of the N + 1 knots of a horizon starting at t0."""
        return t0 + self._knot_times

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
        prepared, self.prepared = self.prepared, None
        if self.split:
            return self._feedback(x, x_ref, u_ref, t, prepared)
        reference = np.hstack([x_ref, u_ref])
        prev, T = self.previous, self.N * self.dt
        t = self.previous_t + self.dt if t is None else t
        try:
            if prev is None or not 0 <= t - self.previous_t < T:
                guess = ([0.0, T], np.vstack([x, x_ref[-1]]), u_ref[[0, -1]], T)
                sol = self.solver.solve(x, T=T, reference=reference, guess=guess)
            else:
                sol = self.solver.solve(x, T=T, reference=reference, warm=self._warm(prepared, t))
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

    def _feedback(self, x, x_ref, u_ref, t, prepared) -> StepResult:
        """rti_split's step: the QP prepared for these parameters (else prepared now, from the warm start or
        the cold guess), solved for the state x. Prepared for another time (a late state) it is still one SQP
        step from the point it was prepared at, the initial-state row set to x: only the references and
        weights must be the ones of this step. When condensing around the warm start overflows (after a
        push the predicted pole spins: its sensitivities grow beyond floating point), it prepares from the
        cold guess instead, as a failed step would only later (a WARN that says so)."""
        started, split, T = time.perf_counter(), self.solver.split, self.N * self.dt
        t = self.previous_t + self.dt if t is None else t
        ready = prepared is not None and self._same_references(prepared, x_ref, u_ref)  # (at any time: see above)
        try:
            q = prepared[2] if ready else None
            overflowed = False
            p = None if ready else self._parameters(x, x_ref, u_ref)
            if q is None and self.previous is not None and 0 <= t - self.previous_t < T:
                warm = self._warm(prepared, t)
                try:
                    q = split.prepare(warm.w, warm.lam_g, p)
                except FloatingPointError:  # condensing around the warm start overflowed: from the cold guess
                    overflowed = True
            if q is None:
                guess = self.solver.transcription.initial_guess([0.0, T], np.vstack([x, x_ref[-1]]), u_ref[[0, -1]],
                                                                T)
                q = split.prepare(guess, np.zeros(split.G.shape[0]), p)
            at = prepared[0] if ready else t   # (the time of the QP's horizon; the last QP's was previous_t)
            u, dU = split.feedback(q, x, int(round((at - self.previous_t) / self.dt)) if self.previous else 0)
        except (RuntimeError, np.linalg.LinAlgError, FloatingPointError) as e:  # the warm start stays
            return StepResult(np.full(self.model.nu, np.nan), False, f'RTI feedback failed: {e}', 1,
                              time.perf_counter() - started, np.nan, None, converged=False)
        self.pending = (q, np.array(x, float), dU, t)
        status = 'RTI feedback' + ('' if ready else ' (prepared on the state\'s path)') + \
            (' from the cold guess: condensing around the warm start overflowed' if overflowed else '') + \
            (', QP by qpOASES (the pivoting did not converge)' if split.solved_by == 'qpOASES' else '') + \
            (f', Hessian regularized by {q.regularized:.1e}' if q.regularized else '')
        return StepResult(u, bool(np.all(np.isfinite(u))), status, 1, time.perf_counter() - started, np.nan, None,
                          converged=not overflowed)   # (a step from the cold guess: WARN)

    def finish(self):
        """rti_split: the whole step of the last feedback (RealTimeIteration.expand) as the Trajectory of its
        horizon, which warm-starts the next step; None if it is not finite. Other backends: the last solution."""
        if self.pending is None:
            return self.previous
        (q, x0, dU, t), self.pending = self.pending, None
        tr = self.solver.transcription
        w, lam_x, lam_g, f, violation, v = self.solver.split.expand(q, x0, dU)
        if not np.isfinite(w.sum() + lam_g.sum()):   # (a NaN or inf in either; or beyond overflow)
            return None
        self.previous = Trajectory(t=self._solution_times, x=v['X'], u=v['U'], cost=f,   # (a fixed horizon: N dt)
                                   status='RTI', iterations=1, transcription=tr, w=w, lam_x=lam_x, lam_g=lam_g,
                                   raw={k: val for k, val in v.items() if k not in ('T', 'X', 'U')},
                                   violation=violation)
        self.previous_t = t
        return self.previous


def _unchanged(a, b) -> bool:
    """a is b and holds the same values it held: a read-only array (or None)."""
    return a is b and (a is None or not a.flags.writeable)


def _stop(solver: OCPSolver):
    """Stop the solver process of ``solver``, if it has one."""
    if isinstance(solver.solver, SolverProcess):
        solver.solver.close()
