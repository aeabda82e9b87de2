"""Calling planner_node's ~/plan_trajectory from the CLI (like ``ros2 service call``), and handing a plan
to a controller (its ~/plan topic)."""
import sys
import time

import numpy as np
import rclpy
from trajectory_msgs.msg import JointTrajectory

from ..nodes.messages import status_name, trajectory_arrays, trajectory_msg
from .graph import cli_session, spin_for

GOAL_RESEND_S = 5.0   # [s] a goal neither accepted nor refused by then is sent again
QUIET_NOTE_S = 5.0    # [s] an accepted goal with no iteration reported by then is said to be waited for


def plan(name: str, request: dict, dense_samples: int, wait: float, listener=None, timeout: float = 600.0) -> dict:
    """The planner's answer to ``request`` (start, goal: None = the node's default; horizon None = the
    node's; free_final_time None = the node's choice; knots, method, robot) as a dict with success,
    message, t, x, u, cost, solve_time_s, iterations, dense (t empty when the planner refused).

    Asked through planner_node's action ``name`` (the service's twin), so that ``listener(iteration,
    objective, violation, elapsed)`` hears its progress. Raises TimeoutError if it is not there within
    ``wait`` s, if it goes away before answering (a killed planner is noticed within the DDS lease, 4 s
    with config/dds/loopback.xml), or if no answer comes within ``timeout`` s. A goal not accepted or refused
    within GOAL_RESEND_S is sent again (a plan is a query): the planner's answer to a client it has not yet
    matched is dropped by rmw_fastrtps after 100 ms ("client will not receive response"), which a busy
    machine meets on a fresh client's first goal.
    """
    from nmpc_interfaces.action import PlanTrajectory
    from rclpy.action import ActionClient
    with cli_session('plan') as node:
        client = ActionClient(node, PlanTrajectory, name)
        try:  # (destroyed: an action client holds the node, and with it the DDS participant)
            if not client.wait_for_server(timeout_sec=wait):
                raise TimeoutError(f'{name} is not available (is planner_node running?)')
            goal = PlanTrajectory.Goal(
                start=request['start'] or [], goal=request['goal'] or [], horizon=float(request['horizon'] or 0.0),
                free_final_time=bool(request['free_final_time']), knots=request['knots'], method=request['method'],
                dense_samples=dense_samples, robot=request['robot'] or '')
            heard = []

            def f(m):
                heard.append(m.feedback.iteration)
                if listener:
                    listener(m.feedback.iteration, m.feedback.objective, m.feedback.constraint_violation,
                             m.feedback.elapsed)
            deadline = (time.monotonic() + timeout, f'no answer from {name} within {timeout:g} s (--timeout)')
            sent = client.send_goal_async(goal, feedback_callback=f)
            while not until_done(node, client, sent, name, deadline, GOAL_RESEND_S):
                print(f'[nmpc_ros] no answer to the goal within {GOAL_RESEND_S:g} s: sending it again',
                      file=sys.stderr)
                sent = client.send_goal_async(goal, feedback_callback=f)
            result = sent.result().get_result_async()
            if not until_done(node, client, result, name, deadline, QUIET_NOTE_S) and not heard:
                print(f'[nmpc_ros] the planner took the goal {QUIET_NOTE_S:g} s ago and has reported no iteration yet '
                      '(it may be compiling a solver, ~30 s, or solving goals ahead of this one: its log says which); '
                      'waiting', file=sys.stderr, flush=True)
            until_done(node, client, result, name, deadline)
            res = result.result().result
        finally:
            client.destroy()
    out = {'success': res.success, 'message': res.message, 'cost': res.cost, 'solve_time_s': res.solve_time,
           'iterations': res.iterations, 't': [], 'x': [], 'u': [], 'dense': None}
    if res.trajectory.points:
        t, x, u = trajectory_arrays(res.trajectory)
        out.update(t=t.tolist(), x=x.tolist(), u=u.tolist())
    if res.dense_trajectory.points:
        out['dense'] = trajectory_arrays(res.dense_trajectory)
    return out


def until_done(node, client, future, name: str, deadline: tuple, within: float = None) -> bool:
    """Spin ``node`` until ``future`` is done (True) or ``within`` s have passed (False); TimeoutError if the
    action server ``name`` goes away or the ``deadline`` (monotonic time [s], the error's message) passes
    first."""
    end, late = deadline
    give_up = None if within is None else time.monotonic() + within
    while not future.done():
        rclpy.spin_once(node, timeout_sec=0.1)
        if not future.done() and not client.server_is_ready():
            raise TimeoutError(f'{name} went away before answering (planner_node stopped or killed?)')
        if time.monotonic() > end:
            raise TimeoutError(late)
        if give_up is not None and time.monotonic() > give_up:
            return future.done()
    return True


def split_name(node: str):
    """(namespace, name) of a node's name: '/robot1/nmpc_node' -> ('/robot1', 'nmpc_node'), '/nmpc_node' -> ('', ...)."""
    namespace, _, name = ('/' + node.strip('/')).rpartition('/')
    return namespace, name


def current_state(model, wait: float, namespace: str = '') -> np.ndarray:
    """The robot's state (nx,) from the next message on its state topic (joint_states, or odom for a
    mobile base, in ``namespace``); raises TimeoutError if none arrives within ``wait`` s."""
    from ..nodes import robot_io
    io = robot_io.for_model(model)
    got = []
    with cli_session('state', namespace=namespace) as node:
        node.create_subscription(io.state_type, io.state_topic, got.append, 10)
        spin_for(node, wait, lambda: got)
    if not got:
        raise TimeoutError(f'no {namespace}/{io.state_topic} within {wait} s to plan from (is the simulator running?)')
    return io.state(got[0])[1]


def execute(controller: str, joint_names, result: dict, wait: float):
    """Publish the plan in ``result`` (t, x, u; dense when there) on ``controller``/plan, once the
    controller subscribes, and return (followed, the controller's verdict from /diagnostics). Raises
    TimeoutError if the controller does not subscribe, or says nothing, within ``wait`` s."""
    from diagnostic_msgs.msg import DiagnosticArray
    t, x, u = result['dense'] if result.get('dense') is not None else (result['t'], result['x'], result['u'])
    status = status_name(*split_name(controller), 'control')
    verdicts = []

    def on_diagnostics(msg):
        verdicts.extend(s.message for s in msg.status if s.name == status and
                        s.message.startswith(('following a plan', 'rejected plan')))
    with cli_session('execute') as node:
        pub = node.create_publisher(JointTrajectory, f'{controller.rstrip("/")}/plan', 10)
        node.create_subscription(DiagnosticArray, '/diagnostics', on_diagnostics, 50)
        spin_for(node, wait, lambda: pub.get_subscription_count() > 0)
        if pub.get_subscription_count() == 0:
            raise TimeoutError(f'{controller} does not subscribe to {controller}/plan (is it running in a '
                               'plan mode?)')
        pub.publish(trajectory_msg(joint_names, np.asarray(t), np.asarray(x), np.asarray(u)))
        spin_for(node, wait, lambda: verdicts)
    if not verdicts:
        raise TimeoutError(f'{controller} said nothing about the plan within {wait} s')
    return verdicts[0].startswith('following'), verdicts[0]
