"""The LQR-tree as a mode of the control loop: a saved tree (verification/lqr_tree.py) for one state."""
import numpy as np

from ..config import ParameterError
from ..verification.lqr_tree import GOAL, OUTSIDE, Tree, TreeController


class TreeFollower:
    """command(t, x) -> (u (nu,), message), or None outside every funnel (the caller falls back to NMPC).

    Raises ParameterError when the file is missing, malformed, or made for another robot.
    """

    def __init__(self, model, path: str):
        if not path:
            raise ParameterError('lqr_tree mode needs tree_file (write one with nmpc-ros lqr-tree --out)')
        try:
            self.tree = Tree.load(path)
        except (FileNotFoundError, ValueError) as e:
            raise ParameterError(f'tree_file: {e}') from e
        if self.tree.robot != model.name or len(self.tree.goal.x_goal) != model.nx:
            raise ParameterError(f'tree_file: {path} is a tree for {self.tree.robot}, not {model.name}')
        self.controller = TreeController(self.tree, 1)

    def command(self, t: float, x):
        u = self.controller(np.array([t]), np.asarray(x, float)[None])[0]
        mode = self.controller.mode[0]
        if mode == OUTSIDE:
            return None
        if mode == GOAL:
            return u, 'lqr_tree: goal LQR (inside the certified region)'
        b, i = self.controller.branch[0], self.controller.index[0]
        return u, f'lqr_tree: branch {b}, {self.tree.branches[b].t[-1] - self.tree.branches[b].t[i]:.2f} s to go'


def follower(model, params: dict):
    """The TreeFollower in lqr_tree mode, None otherwise (a tree_file given for another mode is refused by
    settings.resolve)."""
    return TreeFollower(model, params['tree_file']) if params['mode'] == 'lqr_tree' else None
