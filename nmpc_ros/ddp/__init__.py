"""iLQR and DDP: the OCP solved by dynamic programming on its discretization, beside the transcriptions."""
from .solver import DERIVATIVES, METHODS, DDPSolver, Options

__all__ = ['DDPSolver', 'Options', 'METHODS', 'DERIVATIVES']
