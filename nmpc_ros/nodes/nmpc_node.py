"""nmpc_node: the closed loop's controller.

Subscribes /joint_states (any joint order; /odom for a diff-drive base, see robot_io) and the planner's
/planner_node/trajectory (transient-local), runs the control loop (nmpc_ros.control.supervisor) and
publishes /effort_controller/commands (/cmd_vel for a diff-drive base),
~/predicted_trajectory and /diagnostics. A control step runs when a state arrives at least one period
(1/``rate``, in its stamps' time) after the state of the previous step, so that commands follow fresh
states; a timer at ``rate`` on the node's clock (sim time with use_sim_time) steps the loop when no state
comes (the safe command, ERROR). In the plan modes it asks the planner for a plan from the current state
at start-up and follows every plan the planner publishes afterwards. A steady-clock watchdog keeps
commanding the safe value if even the timer stops (e.g. /clock stopped with the simulator).
"""
import time

from diagnostic_msgs.msg import DiagnosticArray
from nmpc_interfaces.srv import PlanTrajectory
from rclpy.clock import Clock, ClockType
from trajectory_msgs.msg import JointTrajectory

from .. import problems
from ..control import settings
from ..control.supervisor import ControlLoop
from . import robot_io
from .configured_node import DEPTH_1, LATCHED, ConfiguredNode
from .messages import diagnostics, time_msg, trajectory_arrays, trajectory_msg
from .runner import main_for

class NMPCNode(ConfiguredNode):
    def __init__(self):
        super().__init__('nmpc_node', settings.SCHEMA)
        p = self.p
        self.model = problems.model_of(p)
        self.loop = ControlLoop(self.model, p)
        self.io = robot_io.for_model(self.model)
        self.state = None            # (stamp [s], x (nx,), receive time on the node clock [s])
        self.state_problem = f'no {self.io.state_topic} received yet'
        self.plan_problem = None
        self.last_step_wall = time.monotonic()
        self.last_step_stamp, self.last_step_clock = -float('inf'), -float('inf')
        self.last_level, self.last_message = None, ''
        self.plan_requested_at = None
        self.pending_plan = None      # (t, x, u) received while holding: its clock starts with the commands

        self.cmd_pub = self.create_publisher(self.io.command_type, self.io.command_topic, DEPTH_1)
        self.pred_pub = self.create_publisher(JointTrajectory, '~/predicted_trajectory', DEPTH_1)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_subscription(self.io.state_type, self.io.state_topic, self.on_state, DEPTH_1)
        if self.loop.needs_plan:
            self.create_subscription(JointTrajectory, p['plan_topic'], self.on_plan, LATCHED)
            self.plan_client = self.create_client(PlanTrajectory, p['plan_service'])
        self.create_timer(1.0 / p['rate'], self.on_timer)
        self.create_timer(1.0 / p['diagnostics_rate'], self.on_report)
        self.create_timer(p['state_timeout'], self.on_watchdog, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(f'{p["mode"]} mode at {p["rate"]} Hz for {p["robot"]}; solver {p["solver"]}, '
                               f'N = {p["horizon_steps"]}, dt = {p["dt"]} s')

    # -- inputs ---------------------------------------------------------------------------------------
    def now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def on_state(self, msg):
        try:
            stamp, x = self.io.state(msg)
        except ValueError as e:
            self.state_problem = f'rejected {self.io.state_topic}: {e}'
            self.get_logger().warn(self.state_problem, throttle_duration_sec=1.0)
            return
        self.state = (stamp, x, self.now())
        self.state_problem = None
        if self.state[0] - self.last_step_stamp >= self.loop.period - 1e-6:
            self.control_step()

    def on_plan(self, msg: JointTrajectory):
        if list(msg.joint_names) != list(self.model.joint_names):
            return self._reject_plan(f'joints {list(msg.joint_names)}, expected {list(self.model.joint_names)}')
        try:
            plan = trajectory_arrays(msg)
        except ValueError as e:
            return self._reject_plan(str(e))
        if self.holding():
            self.pending_plan = plan
        else:
            self.follow(plan, self.state[0] if self.state else 0.0)

    def follow(self, plan, start: float):
        """Follow ``plan`` (t, x, u) from time ``start`` [s] on, or say why not."""
        try:
            self.loop.set_plan(*plan, start)
        except ValueError as e:
            return self._reject_plan(str(e))
        self.get_logger().info(f'following a plan of {len(plan[0])} points over {plan[0][-1]:.3f} s '
                               f'from t = {start:.3f} s')

    def _reject_plan(self, why: str):
        self._publish_diag('ERROR', f'rejected plan: {why}', {})
        self.get_logger().error(f'rejected plan: {why}')

    def request_plan(self):
        """Ask the planner for a plan from the current state (once per plan_retry while none is there)."""
        now = time.monotonic()
        if self.state is None or (self.plan_requested_at and now - self.plan_requested_at < self.p['plan_retry']):
            return
        self.plan_requested_at = now
        if not self.plan_client.service_is_ready():
            self.plan_problem = f'planner service {self.p["plan_service"]} is not available'
            return
        self.plan_problem = 'plan requested'
        p = self.p
        req = PlanTrajectory.Request(start=self.state[1].tolist(), goal=p['plan_goal'], horizon=p['plan_horizon'],
                                     knots=p['plan_knots'], method=p['plan_method'], dense_samples=0)
        self.plan_client.call_async(req).add_done_callback(self.on_plan_response)

    def on_plan_response(self, future):
        res = future.result()
        if not res.success:
            self.get_logger().error(f'planner refused the start-up plan: {res.message}')
            self.plan_problem = f'planner: {res.message}'

    # -- the loop -------------------------------------------------------------------------------------
    def on_timer(self):
        if self.loop.needs_plan and self.loop.plan is None and self.pending_plan is None:
            self.request_plan()
        if self.now() - self.last_step_clock > 1.5 * self.loop.period:  # no state has triggered a step
            self.control_step()

    def holding(self) -> bool:
        return self.cmd_pub.get_subscription_count() < self.p['min_subscribers']

    def control_step(self):
        """One period of the loop on the latest state; publishes the command (and the horizon)."""
        started = time.perf_counter()
        now = self.now()
        stamp, x, received = self.state if self.state else (now, None, now)
        holding = self.holding()
        if self.pending_plan is not None and not holding:
            self.follow(self.pending_plan, stamp)
            self.pending_plan = None
        cmd = self.loop.step(stamp, x, now - received, now)
        if holding:  # keep the solution warm, but command nothing yet
            cmd.u, cmd.level, cmd.prediction = self.loop.safe.copy(), 'ERROR', None
            cmd.message = f'holding: {self.io.command_topic} has fewer than {self.p["min_subscribers"]} subscribers'
        else:
            waiting_plan = self.loop.needs_plan and self.loop.plan is None
            reasons = [q for q in (self.state_problem, self.plan_problem if waiting_plan else None) if q]
            if cmd.level == 'ERROR' and reasons:
                cmd.message += f' ({"; ".join(reasons)})'
        self.cmd_pub.publish(self.io.command(cmd.u, self.get_clock().now().to_msg()))
        if cmd.prediction is not None and self.pred_pub.get_subscription_count() > 0:
            t, x, u = cmd.prediction
            self.pred_pub.publish(trajectory_msg(self.model.joint_names, t - t[0], x, u, stamp=time_msg(t[0])))
        if time.perf_counter() - started > self.loop.period and not holding:
            self.loop.deadline_missed()  # (a warm-up step while holding delays no command)
        self.last_step_wall, self.last_step_clock = time.monotonic(), now
        self.last_step_stamp = stamp if x is not None else self.last_step_stamp
        if cmd.level != 'OK' and cmd.level != self.last_level:
            self._publish_diag(cmd.level, cmd.message, {})
            if cmd.level == 'WARN':  # (rclpy ties a severity to each logging call site)
                self.get_logger().warn(cmd.message)
            else:
                self.get_logger().error(cmd.message)
        self.last_level, self.last_message = cmd.level, cmd.message

    def on_watchdog(self):
        if time.monotonic() - self.last_step_wall > self.p['state_timeout']:
            self.cmd_pub.publish(self.io.command(self.loop.safe, self.get_clock().now().to_msg()))
            self._publish_diag('ERROR', 'control loop stalled (no clock or timer): safe command', {})

    def on_report(self):
        if self.last_level is None:
            return
        self._publish_diag(self.last_level, self.last_message, self.loop.report())

    def _publish_diag(self, level, message, values):
        values = dict(values, mode=self.p['mode'])
        self.diag_pub.publish(diagnostics(f'{self.get_name()}: control', level, message, values,
                                          stamp=self.get_clock().now().to_msg()))


main = main_for(NMPCNode)
