"""planner_node's ~/plan_trajectory action against the running node: one feedback per ipopt iteration, the
service's answer as the result, and a cancel that stops the solve. About 15 s."""
import numpy as np
import pytest
from action_msgs.msg import GoalStatus
from nmpc_interfaces.action import PlanTrajectory as Action
from nmpc_interfaces.srv import PlanTrajectory
from rclpy.action import ActionClient

from rosproc import CARTPOLE_YAML, Process, node_argv

NAME = '/planner_node/plan_trajectory'


@pytest.fixture(scope='module')
def planner():
    p = Process(node_argv('planner_node', CARTPOLE_YAML))
    yield p
    p.stop()


def send(ros, client, goal, planner, cancel_after=None, timeout=60.0):
    """(status, result, feedback list) of ``goal``; cancel once ``cancel_after`` feedbacks arrived."""
    feedback = []
    sent = client.send_goal_async(goal, feedback_callback=lambda m: feedback.append(m.feedback))
    assert ros.spin_until(sent.done, timeout), f'goal not answered; {len(feedback)} feedbacks; planner:\n{planner.output}'
    handle = sent.result()
    assert handle.accepted
    result = handle.get_result_async()
    if cancel_after is not None:
        assert ros.spin_until(lambda: len(feedback) >= cancel_after or result.done(), timeout), feedback
        assert not result.done(), result.result().result.message
        handle.cancel_goal_async()
    assert ros.spin_until(result.done, timeout), 'no result'
    return result.result().status, result.result().result, feedback


def arrays(traj):
    return np.array([list(p.positions) + list(p.velocities) + list(p.effort) for p in traj.points])


def test_feedback_per_iteration_and_the_services_result(ros, planner):
    client = ActionClient(ros.node, Action, NAME)
    try:
        assert ros.spin_until(client.server_is_ready, 30.0), planner.output
        fields = dict(horizon=2.0, knots=50, method='hermite_simpson', dense_samples=20)
        status, result, feedback = send(ros, client, Action.Goal(**fields), planner)
        service = ros.call(PlanTrajectory, NAME, PlanTrajectory.Request(**fields), timeout=60.0)
    finally:
        client.destroy()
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
        status, result, feedback = send(ros, client, Action.Goal(horizon=2.0, knots=400), planner, cancel_after=3)
        after = ros.call(PlanTrajectory, NAME, PlanTrajectory.Request(horizon=2.0, knots=20), timeout=30.0)
    finally:
        client.destroy()
    assert status == GoalStatus.STATUS_CANCELED and not result.success
    assert result.message.startswith('cancelled after') and 3 <= result.iterations <= 8, result  # stopped within 5
    assert len(feedback) <= result.iterations + 1
    assert after.success   # the node is free again
