"""Driving a managed (lifecycle) node from the launcher: configure, then activate, without blocking."""
import os
import sys

from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetState

CHECK = None   # the first step: the node is still unconfigured (so it is the one this launch started)


class Activation:
    """Takes ``node`` (a name such as /nmpc_node) through configure and activate; call ``step`` now and
    then (each call only looks at the pending answer). ``failed`` says whether it could not: the node
    refused a transition, or it was not unconfigured when first asked (another node of that name runs in
    this ROS domain, e.g. another launch's)."""

    def __init__(self, ros_node, node: str):
        self.ros, self.node = ros_node, node
        self.state = ros_node.create_client(GetState, f'{node}/get_state')
        self.change = ros_node.create_client(ChangeState, f'{node}/change_state')
        self.todo = [CHECK, Transition.TRANSITION_CONFIGURE, Transition.TRANSITION_ACTIVATE]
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
            answer, self.pending = self.pending.result(), None
            if self.todo[0] is CHECK and answer.current_state.label != 'unconfigured':
                return self._clash(f'{self.node} is {answer.current_state.label} before this launch configured it')
            if self.todo[0] is not CHECK and not answer.success:
                label = 'configure' if self.todo[0] == Transition.TRANSITION_CONFIGURE else 'activate'
                print(f'[launch] {self.node} refused to {label} (see its log)', file=sys.stderr)
                self.failed = True
                return
            self.todo.pop(0)
            if not self.todo:
                return
        servers = self.ros.count_services(f'{self.node}/get_state')
        if servers > 1:   # (each request would reach both, the first answer counting)
            return self._clash(f'{servers} nodes named {self.node} answer its lifecycle services')
        if self.state.service_is_ready() and self.change.service_is_ready():
            step = self.todo[0]
            self.pending = self.state.call_async(GetState.Request()) if step is CHECK else \
                self.change.call_async(ChangeState.Request(transition=Transition(id=step)))

    def _clash(self, what: str):
        print(f'[launch] {what}: another node of that name runs in ROS domain {os.environ.get("ROS_DOMAIN_ID", "0")} '
              '(another launch?). Stop it, or give this launch --namespace or another ROS_DOMAIN_ID', file=sys.stderr)
        self.failed = True
