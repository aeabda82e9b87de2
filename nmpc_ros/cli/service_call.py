"""Calling planner_node's ~/plan_trajectory from the CLI (like ``ros2 service call``)."""
import rclpy

from ..nodes.messages import trajectory_arrays
from .graph import cli_node


def plan(service: str, request: dict, dense_samples: int, wait: float) -> dict:
    """The planner's answer to ``request`` (start, goal: None = the node's default; horizon, knots, method)
    as a dict with success, message, t, x, u, cost, solve_time_s, iterations, dense.

    Raises TimeoutError if the service is not there within ``wait`` s.
    """
    from nmpc_interfaces.srv import PlanTrajectory
    rclpy.init()
    node = cli_node('plan')
    try:
        client = node.create_client(PlanTrajectory, service)
        if not client.wait_for_service(timeout_sec=wait):
            raise TimeoutError(f'service {service} is not available (is planner_node running?)')
        future = client.call_async(PlanTrajectory.Request(
            start=request['start'] or [], goal=request['goal'] or [], horizon=float(request['horizon']),
            knots=request['knots'], method=request['method'], dense_samples=dense_samples))
        rclpy.spin_until_future_complete(node, future)
        res = future.result()
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    t, x, u = trajectory_arrays(res.trajectory)
    return {'success': res.success, 'message': res.message, 't': t.tolist(), 'x': x.tolist(), 'u': u.tolist(),
            'cost': res.cost, 'solve_time_s': res.solve_time, 'iterations': res.iterations,
            'dense': trajectory_arrays(res.dense_trajectory) if res.dense_trajectory.points else None}
