"""A ~/plan_trajectory server that does no work, the floor of a plan request's round trip: it answers every
request with a fixed response of the size planner_node's has (a JointTrajectory of POINTS points with
positions, velocities and effort), spun as planner_node is (a MultiThreadedExecutor, a reentrant callback
group). So its round trip is rclpy's and DDS's part alone: the messages both ways, both executors.

    python bench/peers/plan_echo.py POINTS NQ NU [WAIT_S]      (prints "ready" when its service is up)

WAIT_S > 0: each request's callback sleeps WAIT_S before it answers (as long as a solve), and the response's
solve_time is the sleep's measured length. Then both processes are as idle between a request and its answer
as with a real solve, and waking them is in the round trip; answered at once (WAIT_S 0), the requests come
back to back and every thread is still awake.
"""
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

import numpy as np  # noqa: E402
import rclpy  # noqa: E402
from nmpc_interfaces.srv import PlanTrajectory  # noqa: E402
from rclpy.callback_groups import ReentrantCallbackGroup  # noqa: E402
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor  # noqa: E402

from nmpc_ros.nodes.messages import trajectory_msg  # noqa: E402
from nmpc_ros.nodes.planner_node import MAX_WAITING  # noqa: E402


def main():
    points, nq, nu = (int(v) for v in sys.argv[1:4])
    wait = float(sys.argv[4]) if len(sys.argv) > 4 else 0.0
    rclpy.init()
    node = rclpy.create_node('planner_node')   # (the name planner_node's service has)
    trajectory = trajectory_msg([f'joint{i}' for i in range(nq)], np.linspace(0.0, 1.0, points),
                                np.zeros((points, 2 * nq)), np.zeros((points, nu)))

    def answer(req, res):
        if wait > 0:
            start = time.perf_counter()
            time.sleep(wait)
            res.solve_time = time.perf_counter() - start
        res.success, res.message, res.trajectory = True, 'no work', trajectory
        return res
    node.create_service(PlanTrajectory, '~/plan_trajectory', answer, callback_group=ReentrantCallbackGroup())
    executor = MultiThreadedExecutor(num_threads=MAX_WAITING + 2)
    executor.add_node(node)
    print('ready', flush=True)
    try:
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
