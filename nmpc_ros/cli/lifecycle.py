"""Driving a managed (lifecycle) node from the launcher: configure, then activate, without blocking."""
import sys

from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState


class Activation:
    """Takes ``node`` (a name such as /nmpc_node) through configure and activate; call ``step`` now and
    then (each call only looks at the pending answer). ``failed`` says whether a transition was refused."""

    def __init__(self, ros_node, node: str):
        self.node, self.client = node, ros_node.create_client(ChangeState, f'{node}/change_state')
        self.todo = [Transition.TRANSITION_CONFIGURE, Transition.TRANSITION_ACTIVATE]
        self.pending, self.failed = None, False

    @property
    def done(self) -> bool:
        return not self.todo and self.pending is None

    def step(self):
        if self.failed or self.done:
            return
        if self.pending is not None:
            if not self.pending.done():
                return
            if not self.pending.result().success:
                label = 'configure' if self.todo[0] == Transition.TRANSITION_CONFIGURE else 'activate'
                print(f'[launch] {self.node} refused to {label} (see its log)', file=sys.stderr)
                self.failed = True
                return
            self.pending = None
            self.todo.pop(0)
            if not self.todo:
                return
        if self.client.service_is_ready():
            self.pending = self.client.call_async(ChangeState.Request(transition=Transition(id=self.todo[0])))
