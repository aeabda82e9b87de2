"""What the planner needs to offer iLQR/DDP beside the transcriptions: its parameter and the solver."""
from ..config import Param, one_of, resolve
from .solver import DERIVATIVES, DDPSolver

SCHEMA = [
    Param('ddp_derivatives', 'str', 'casadi', 'derivatives for the ilqr and ddp methods: casadi (the model, exact) or '
          'mujoco (the MJCF file by finite differences, its own timestep and integrator; ilqr only)',
          one_of(*DERIVATIVES)),
]


def solver(ocp, p: dict, method: str, knots: int) -> DDPSolver:
    """The ilqr/ddp solver for ``ocp`` on ``knots`` intervals, as the validated planner parameters ``p`` say.
    Raises ValueError for what the method cannot do (free final time, path constraints, ddp on mujoco)."""
    return DDPSolver(ocp, knots, method, p['ddp_derivatives'], integrator=p['integrator'],
                     steps=p['integrator_steps'], mjcf=resolve(p['mjcf']))
