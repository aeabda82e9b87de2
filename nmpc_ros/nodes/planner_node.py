"""planner_node: offline trajectory optimization as the ~/plan_trajectory service and action.

A request is a query: the answer goes back to its caller. The action (nmpc_interfaces/action/
PlanTrajectory) takes the service's request as its goal, sends one feedback per solver iteration (ipopt,
sqpmethod), stops the solve when the goal is cancelled, and returns the service's response as its
result. A successful plan is also published on ~/trajectory (transient-local: late subscribers get the
last plan) for display (RViz, ros2 topic echo); no controller follows that topic. Every request's
outcome goes to /diagnostics. Requests are solved one at a time, in arrival order: a request arriving
during a solve waits for it to finish. Each waiting request holds an executor thread, so at most
MAX_WAITING wait and a further one is refused at once ("planner busy"); one thread beyond the solve and
the waiting ones stays free, so a solve never blocks the node's other callbacks (parameters, graph
queries, cancel requests). After a service call the display trajectory and the diagnostics are published
by a thread of their own, REPORT_DELAY_S after the answer: the resampled display trajectory takes
milliseconds to build, which are then neither on the caller's round trip nor contending for the GIL while
the answer goes out. At start-up that thread first builds the solver of the configured problem (the
request "{}") and solves it once, holding the solver's turn, and logs "ready: ..."; see Planner.prepare.

Test-only hook: the environment variable NMPC_ROS_TEST_SLOW_ITERATION_S=S makes each iteration of an
action goal's solve take S s longer (a long solve, for the tests that kill the planner during one).
"""
import contextlib
import os
import queue
import threading
import time
import traceback
from collections import deque

from diagnostic_msgs.msg import DiagnosticArray
from nmpc_interfaces.action import PlanTrajectory as PlanTrajectoryAction
from nmpc_interfaces.srv import PlanTrajectory
from rclpy.action import ActionServer, CancelResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from trajectory_msgs.msg import JointTrajectory

from .. import planner, solvers
from .configured_node import LATCHED, ConfiguredNode
from .messages import diagnostics, trajectory_msg, writer_for
from .runner import main_for

SLOW_ENV = 'NMPC_ROS_TEST_SLOW_ITERATION_S'   # test only: seconds added to each iteration of an action's solve
MAX_WAITING = 4   # requests (service calls and action goals) that may wait behind the running solve
REPORT_DELAY_S = 0.005   # [s] from a service's answer to its plan's ~/trajectory and /diagnostics
FEEDBACK_WAIT_S = 1.0    # [s] a goal's solve waits at most this for a subscriber of the action's feedback


class Busy(Exception):
    """A request the planner does not take: MAX_WAITING requests already wait for the solver, or it stops."""


class PlannerNode(ConfiguredNode):
    def __init__(self):
        super().__init__('planner_node', planner.SCHEMA)
        p = self.p
        self.planner = planner.Planner(p)
        self.planner.check_options()   # refused options: a bad parameter, exit code 2
        self.samples = p['trajectory_samples']
        self.traj_pub = self.create_publisher(JointTrajectory, '~/trajectory', LATCHED)
        # its message, rewritten for each plan by the thread holding the lock (a publish copies it): 0.2 ms
        # for the 201 points instead of 2.5 ms built afresh
        self.display, self.display_lock = None, threading.Lock()
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.turns, self.turns_lock = deque(), threading.Lock()   # an Event per request: the solving one first
        self.reports = queue.SimpleQueue()   # (due time [s, monotonic], publish) in answer order; None: stop
        # the start-up build runs on the reporter's thread, which lives as long as the node: a fatrop solver
        # process forked there (its warm-up solve) dies with the thread that forked it (solver_process)
        self.reporter = threading.Thread(target=lambda: (self._prepare(), self._publish_reports()),
                                         name='planner_reports', daemon=True)
        self.slow = float(os.environ.get(SLOW_ENV, '0'))
        self.stopping = threading.Event()   # set by interrupt(): the solves stop, waiting requests are refused
        self.create_service(PlanTrajectory, '~/plan_trajectory', self.on_plan, callback_group=ReentrantCallbackGroup())
        self.feedback_topic = self.resolve_topic_name('~/plan_trajectory') + '/_action/feedback'
        self.action = ActionServer(self, PlanTrajectoryAction, '~/plan_trajectory', self.on_goal,
                                   cancel_callback=lambda _: CancelResponse.ACCEPT,
                                   callback_group=ReentrantCallbackGroup())
        self.get_logger().info(f'planning for {p["robot"]} ({", ".join(self.planner.model.state_names)}); '
                               f'default {p["method"]}, N = {p["knots"]}, solver {p["solver"]}')
        self.reporter.start()

    def _prepare(self):
        """Build the defaults' solver before the first request needs it, holding the solver's turn: a request
        that comes meanwhile waits for it, as it would for its own build."""
        started = time.monotonic()
        try:
            with self._turn():
                built = self.planner.prepare()
        except solvers.SolverOptionError as e:  # (those check_options cannot see: a solve's)
            self.get_logger().error(f'{e}: every request with {self.p["solver"]} is refused until it is fixed')
            return
        except ValueError as e:
            self.get_logger().warn(f'the configured defaults cannot be planned ({e}); requests that change '
                                   'them still can')
            return
        except Exception:  # the request that needs it gets the same error as its answer
            self.get_logger().error(f'building the defaults\' solver failed:\n{traceback.format_exc()}')
            return
        self.get_logger().info(f'ready: {built} ({time.monotonic() - started:.2f} s)')

    def on_plan(self, req, res):
        res, publish = self._plan(req, res)
        self.reports.put((time.monotonic() + REPORT_DELAY_S, publish))
        return res

    def _publish_reports(self):
        while (report := self.reports.get()) is not None:
            due, publish = report
            time.sleep(max(0.0, due - time.monotonic()))
            try:
                publish()
            except Exception:  # a report that fails must not stop the ones after it
                self.get_logger().error(traceback.format_exc())

    def on_goal(self, goal):
        """The action: the service's answer as the result, a feedback per iteration, stopped on cancel."""
        def feedback(iteration, objective, violation, elapsed):
            time.sleep(self.slow)
            goal.publish_feedback(PlanTrajectoryAction.Feedback(
                iteration=iteration, objective=objective, constraint_violation=violation, elapsed=elapsed))
            return goal.is_cancel_requested

        res, publish = self._plan(goal.request, PlanTrajectoryAction.Result(), feedback)
        publish()
        if goal.is_cancel_requested:
            res.success, res.message = False, f'cancelled after {res.iterations} iterations'
            goal.canceled()
        elif res.success:
            goal.succeed()
        else:
            goal.abort()
        return res

    def _plan(self, req, res, listener=None):
        """Fill ``res`` (the service response or the action result: same fields) for request ``req``;
        returns it and the publishing of its display trajectory and diagnostics, to be called."""
        res.robot = self.p['robot']
        joints = self.planner.model.joint_names
        try:
            with self._turn():
                if self.stopping.is_set():
                    raise Busy('planner stopping: the node is shutting down')
                if listener is not None:
                    self._await_feedback_reader()
                plan = self.planner.plan(start=list(req.start), goal=list(req.goal), horizon=req.horizon,
                                         knots=req.knots or None, method=req.method or None,
                                         dense_samples=req.dense_samples,
                                         free_final_time=True if req.free_final_time else None,
                                         robot=req.robot, listener=listener)
        except Busy as e:
            return self._refuse(res, str(e))
        except planner.PlanRequestError as e:
            return self._refuse(res, f'invalid request: {e}')
        except solvers.SolverOptionError as e:   # the node's configuration, not the request
            return self._refuse(res, f'configuration error: {e}')
        except Exception as e:  # a solver crash must not take the node down
            self.get_logger().error(traceback.format_exc())
            return self._refuse(res, f'solver error: {e}')
        tr = plan.trajectory
        res.success, res.message = plan.success, plan.message
        res.trajectory = trajectory_msg(joints, tr.t, tr.x, tr.u)
        if plan.dense is not None:
            res.dense_trajectory = trajectory_msg(joints, *plan.dense)
        res.cost, res.solve_time, res.iterations = float(tr.cost), float(tr.solve_time), int(tr.iterations)

        def publish():
            if plan.success:
                published = tr.dense(self.samples) if self.samples > 0 else (tr.t, tr.x, tr.u)
                with self.display_lock:
                    self.display = writer_for(self.display, joints, *published)
                    self.traj_pub.publish(self.display.write(*published, stamp=self.get_clock().now().to_msg()))
            self._report('OK' if plan.success else 'ERROR', plan.message,
                         {'method': plan.method, 'knots': len(tr.t) - 1, 'horizon_s': f'{tr.T:.4f}', 'cost': tr.cost,
                          'solve_time_ms': f'{1e3 * tr.solve_time:.3f}', 'iterations': tr.iterations})
        return res, publish

    def _await_feedback_reader(self):
        """Wait, FEEDBACK_WAIT_S at most, until this node has discovered a reader of the action's feedback. A
        fresh client's goal can arrive before that, and a fast solve's feedback would all go to nobody. A
        heuristic: any client's reader counts, and discovering a reader is not yet matching it."""
        deadline = time.monotonic() + FEEDBACK_WAIT_S
        while self.count_subscribers(self.feedback_topic) == 0 and time.monotonic() < deadline:
            time.sleep(0.005)

    @contextlib.contextmanager
    def _turn(self):
        """Hold the solver for one request, after those that came before it; Busy if MAX_WAITING wait."""
        mine = threading.Event()
        with self.turns_lock:
            if len(self.turns) > MAX_WAITING:
                raise Busy(f'planner busy: a solve is running and {MAX_WAITING} requests wait for it; '
                           'ask again later')
            self.turns.append(mine)
            if len(self.turns) == 1:
                mine.set()
        mine.wait()
        try:
            yield
        finally:
            with self.turns_lock:
                self.turns.popleft()
                if self.turns:
                    self.turns[0].set()

    def _refuse(self, res, message):
        self.get_logger().warn(message)
        res.success, res.message = False, message
        return res, lambda: self._report('ERROR', message, {})

    def _report(self, level, message, values):
        self.diag_pub.publish(diagnostics(self.status_name('plan_trajectory'), level, message, values,
                                          stamp=self.get_clock().now().to_msg()))

    def interrupt(self):
        """At a stop: the running solve ends (Planner.stop) and the waiting requests are refused, so that the
        stop does not wait for them."""
        self.stopping.set()
        self.planner.stop()

    def answering(self) -> bool:
        """A request is being planned or waits (the runner lets their answers out at a stop)."""
        return bool(self.turns)

    def close(self):
        """The reports still due, then the action server: destroyed with the node, its pending futures
        complain at exit."""
        self.reports.put(None)
        self.reporter.join(timeout=1.0)
        self.action.destroy()


main = main_for(PlannerNode, threads=MAX_WAITING + 2)
