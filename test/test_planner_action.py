"""planner_node's ~/plan_trajectory action against the running node: one feedback per ipopt iteration, the
service's answer as the result, and a cancel that stops the solve. About 15 s."""
import time

import numpy as np
import pytest
from action_msgs.msg import GoalStatus
from nmpc_interfaces.action import PlanTrajectory as Action
from nmpc_interfaces.srv import PlanTrajectory
from rclpy.action import ActionClient

from rosproc import CARTPOLE_YAML, QUERY_RESEND_S, Process, node_argv

NAME = '/planner_node/plan_trajectory'


@pytest.fixture(scope='module')
def planner():
    p = Process(node_argv('planner_node', CARTPOLE_YAML))
    yield p
    p.stop()


def send(ros, client, goal, planner, cancel_after=None, timeout=60.0, resend=QUERY_RESEND_S):
    """(status, result, feedback list, goals sent) of ``goal``; cancel once ``cancel_after`` feedbacks arrived.

    A goal not accepted within ``resend`` s is sent again, as a new goal with its own feedback: in CI a
    goal sent to the module's fresh planner has gone unanswered until a later request arrived (a DDS
    delivery of the request or its response held back). The first goal
    accepted is the one followed; the count of goals sent goes into the test's figures.
    """
    sent, deadline = [], time.monotonic() + timeout
    while True:
        feedback = []
        sent.append((client.send_goal_async(goal, feedback_callback=lambda m, f=feedback: f.append(m.feedback)),
                     feedback))
        if ros.spin_until(lambda: any(f.done() for f, _ in sent), min(resend, deadline - time.monotonic())):
            break
        assert time.monotonic() < deadline, f'goal not answered ({len(sent)} sent); planner:\n{planner.output}'
    answered, feedback = next((f, fb) for f, fb in sent if f.done())
    handle = answered.result()
    assert handle.accepted
    result = handle.get_result_async()
    if cancel_after is not None:
        assert ros.spin_until(lambda: len(feedback) >= cancel_after or result.done(), timeout), feedback
        assert not result.done(), result.result().result.message
        handle.cancel_goal_async()
    assert ros.spin_until(result.done, timeout), 'no result'
    return result.result().status, result.result().result, feedback, len(sent)


def arrays(traj):
    return np.array([list(p.positions) + list(p.velocities) + list(p.effort) for p in traj.points])


def test_feedback_per_iteration_and_the_services_result(ros, planner, record_property):
    client = ActionClient(ros.node, Action, NAME)
    try:
        assert ros.spin_until(client.server_is_ready, 30.0), planner.output
        fields = dict(horizon=2.0, knots=50, method='hermite_simpson', dense_samples=20)
        status, result, feedback, goals = send(ros, client, Action.Goal(**fields), planner)
        service = ros.call(PlanTrajectory, NAME, PlanTrajectory.Request(**fields), timeout=60.0, resend=QUERY_RESEND_S)
    finally:
        client.destroy()
    if goals > 1:
        record_property('figure', f'planner action: the goal was answered after {goals} sends')
    assert status == GoalStatus.STATUS_SUCCEEDED and result.success and service.success
    # ipopt reports iterations 0..n: one feedback each, the last at the solution.
    assert [f.iteration for f in feedback] == list(range(result.iterations + 1))
    assert feedback[-1].objective == pytest.approx(result.cost, rel=1e-9) and feedback[-1].constraint_violation < 1e-6
    assert feedback[0].constraint_violation > 1e-3     # the initial guess does not satisfy the dynamics
    assert all(b.elapsed >= a.elapsed for a, b in zip(feedback, feedback[1:]))
    # The same solve as the service's: same iterates, so identical numbers.
    assert (result.cost, result.iterations, result.message) == (service.cost, service.iterations, service.message)
    np.testing.assert_array_equal(arrays(result.trajectory), arrays(service.trajectory))
    np.testing.assert_array_equal(arrays(result.dense_trajectory), arrays(service.dense_trajectory))


def test_cancel_stops_the_solve(ros, planner):
    client = ActionClient(ros.node, Action, NAME)
    try:
        assert ros.spin_until(client.server_is_ready, 30.0), planner.output
        # ~4 s to solve on this machine (N = 400): cancelled after 3 iterations.
        status, result, feedback, _ = send(ros, client, Action.Goal(horizon=2.0, knots=400), planner, cancel_after=3)
        after = ros.call(PlanTrajectory, NAME, PlanTrajectory.Request(horizon=2.0, knots=20), timeout=30.0,
                         resend=QUERY_RESEND_S)
    finally:
        client.destroy()
    assert status == GoalStatus.STATUS_CANCELED and not result.success
    assert result.message.startswith('cancelled after') and 3 <= result.iterations <= 8, result  # stopped within 5
    assert len(feedback) <= result.iterations + 1
    assert after.success   # the node is free again
