"""The swing-up with Drake's DirectCollocation (compressed Hermite-Simpson: cubic state, first-order-hold
control, running cost by the trapezoid rule on the knots) on a SymbolicVectorSystem of the Kelly equations."""
import numpy as np
from pydrake.planning import DirectCollocation
from pydrake.solvers import ChooseBestSolver, IpoptSolver, MakeSolver
from pydrake.symbolic import Variable, cos, sin
from pydrake.systems.primitives import SymbolicVectorSystem
from pydrake.trajectories import PiecewisePolynomial

from .common import Case, Problem, Result, dynamics


def cartpole(p: Problem) -> SymbolicVectorSystem:
    x = np.array([Variable(n) for n in ('q', 'theta', 'q_dot', 'theta_dot')])
    u = Variable('F')
    return SymbolicVectorSystem(state=x, input=[u], dynamics=dynamics(p, x, u, sin, cos))


def declare(p: Problem, N: int):
    """DirectCollocation on N intervals (N + 1 knots) of fixed length T/N (min = max time step), with the
    bounds, boundary states, ∫u² and the straight-line guess. Returns (dircol, system, context): dircol
    refers to the other two, so they must outlive it."""
    system = cartpole(p)
    context = system.CreateDefaultContext()
    h = p.T / N
    dircol = DirectCollocation(system, context, num_time_samples=N + 1, minimum_time_step=h, maximum_time_step=h)
    prog = dircol.prog()
    u, x = dircol.input()[0], dircol.state()
    dircol.AddConstraintToAllKnotPoints(-p.u_max <= u)
    dircol.AddConstraintToAllKnotPoints(u <= p.u_max)
    dircol.AddConstraintToAllKnotPoints(-p.x_max <= x[0])
    dircol.AddConstraintToAllKnotPoints(x[0] <= p.x_max)
    prog.AddBoundingBoxConstraint(p.start, p.start, dircol.initial_state())
    prog.AddBoundingBoxConstraint(p.goal, p.goal, dircol.final_state())
    dircol.AddRunningCost(u ** 2)
    dircol.SetInitialTrajectory(PiecewisePolynomial.FirstOrderHold([0, p.T], np.zeros((1, 2))),
                                PiecewisePolynomial.FirstOrderHold([0, p.T], np.column_stack([p.start, p.goal])))
    return dircol, system, context


def foh_integral(dircol, result) -> float:
    """∫u² dt of the first-order-hold control, exactly (Drake's cost is the trapezoid rule of it)."""
    u = dircol.GetInputSamples(result)[0]
    h = np.diff(dircol.GetSampleTimes(result))
    return float(np.sum(h / 3 * (u[:-1] ** 2 + u[:-1] * u[1:] + u[1:] ** 2)))


class DrakeCase(Case):
    """Times solver.Solve(prog) on one built DirectCollocation, each from the same initial guess.
    solver None: the one Drake picks by default (ChooseBestSolver)."""

    impl = 'drake'

    def __init__(self, problem: Problem, N: int, solver=None):
        super().__init__('dircol', N)
        self.problem, self.solver = problem, solver

    def build(self):
        self.dircol, *self._refs = self.time('declare', declare, self.problem, self.N)
        self.build_s = self.median('declare')
        if self.solver is None:
            self.solver = MakeSolver(ChooseBestSolver(self.dircol.prog()))
            self.method = f'dircol {self.solver.solver_id().name()} (default)'
        else:
            self.method = f'dircol {self.solver.solver_id().name()}'

    def sample(self):
        self.last = self.time('solve', self.solver.Solve, self.dircol.prog())

    def result(self) -> Result:
        r = self.last
        return Result(self.impl, self.method, self.N, self.build_s, self.median('solve'), r.get_optimal_cost(),
                      r.is_success(), note=f'exact ∫u² of its FOH control {foh_integral(self.dircol, r):.6f}')


def cases(problem: Problem, knots) -> list:
    """Per N: the default solver, and Drake's IPOPT too when the default is another one."""
    dircol, *_refs = declare(problem, 2)
    default = ChooseBestSolver(dircol.prog())
    extra = [IpoptSolver()] if default != IpoptSolver.id() and IpoptSolver().available() else []
    return [DrakeCase(problem, N, s) for N in knots for s in [None, *extra]]
