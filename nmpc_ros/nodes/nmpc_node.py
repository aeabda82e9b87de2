"""nmpc_node: the closed loop's controller.

Subscribes joint_states (any joint order; odom for a diff-drive base, see robot_io), runs the control
loop (nmpc_ros.control.supervisor) and publishes effort_controller/commands (cmd_vel for a diff-drive
base), ~/predicted_trajectory and /diagnostics. Every name but /diagnostics (global, its status names
carry the namespace) is relative or private: ``-r __ns:=/robot1`` puts the controller under /robot1.
A control step runs on the first state stamped at most half a period (or half the states' spacing, if
shorter) before the step's due time, on a grid of periods (1/``rate``) in the states' time; a step that ran
later than that moves the grid to its state (control/pacing.py). So commands follow fresh states at the
rate also when the states' spacing jitters around the period (a simulator in 2 ms ticks publishing at 200 Hz
stamps its states 4 and 6 ms apart), and a late step does not make later ones catch up. States are taken
and stepped on a thread
of their own (nodes/dedicated.py), not by the executor, under the loop's lock (taken once it is held: never a
state that aged while an executor callback held it); on a state the command is published first, then the
predicted horizon, then the next step is prepared (ControlLoop.after_command, prepare). A timer at ``rate`` (at
most 50 Hz) on the node's clock (sim time with use_sim_time) steps the loop when no
state comes (the safe command, ERROR). A steady-clock watchdog on a thread of its own (not the executor's)
keeps commanding the safe value if even the timer stops (/clock stopped with the simulator) or a step
never returns (a stuck solve). A second publisher on the command topic (another controller) is reported
on /diagnostics as ERROR.

Test-only hook: with the environment variable NMPC_ROS_TEST_STALL_AFTER_STEPS=N, the N-th commanding
control step blocks for ever (a solve that never returns), so that tests can prove the watchdog.

What changes the robot's behaviour is only what is addressed to this node: in the plan modes the plan it
asked the planner for itself (at start-up, and again on ~/replan), a plan handed to it on ~/plan, a
setpoint on ~/setpoint (setpoint mode), and the live parameters (setpoint, Q, R, Qf, fuel). Plans other
clients ask the planner for are answers to them, never commands to this controller.
"""
import concurrent.futures
import gc
import os
import re
import sys
import threading
import time
import traceback

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from nmpc_interfaces.srv import PlanTrajectory
from rclpy.impl.implementation_singleton import rclpy_implementation
from rclpy.lifecycle import LifecycleNodeMixin, TransitionCallbackReturn
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory
from visualization_msgs.msg import MarkerArray

from .. import config, problems
from ..priority import set_priority, set_realtime
from ..throttle import Throttle
from ..control import pacing, settings
from ..control.supervisor import ControlLoop
from ..control.reference import wrap_near
from . import robot_io
from .configured_node import DEPTH_1, ConfiguredNode
from .dedicated import DedicatedSubscription, dedicated_clock
from .markers import Markers
from .messages import diagnostics, time_msg, trajectory_arrays, writer_for
from .runner import main_for

RCLError = rclpy_implementation.RCLError
STALL_ENV = 'NMPC_ROS_TEST_STALL_AFTER_STEPS'   # test only: this commanding step blocks for ever
STUCK_STEP_S = 1.0   # a control step running longer than this [s] is stuck: the watchdog commands the safe value
TIMER_MIN_PERIOD_S = 0.02  # [s] the timer (steps without a state, plan requests) runs at the rate, at most 50 Hz
STATE_THREAD_STOP_S = 0.5  # [s] a stop waits this long for a step on the state thread to end
MIN_RATE_INTERVALS = 10    # ... once this many intervals between them are known
REPORT_WAIT_S = 0.05       # [s] a diagnostics report waits this long for a running step, else it is skipped
GIL_SWITCH_S = 5e-4  # a state waiting for the GIL while an executor callback runs gets it this soon (default 5 ms)
NUMBER = re.compile(r'(?<![\w.])[-+]?(\d+\.?\d*|\.\d+)(e[-+]?\d+)?|\b(nan|inf)\b')   # a number in a text, not link1's 1


class NMPCNode(LifecycleNodeMixin, ConfiguredNode):
    """A managed (lifecycle) node: configure builds or loads the solver and wires the topics, activate
    starts commanding, deactivate commands the safe value again. With ``autostart`` (the default) it
    configures and activates itself, for users without a lifecycle manager. With use_sim_time its clock
    follows /clock on a thread of its own (dedicated_clock), and use_sim_time is fixed while it runs."""

    FIXED = ('use_sim_time',)

    def __init__(self):
        ConfiguredNode.__init__(self, 'nmpc_node', settings.SCHEMA)
        self.clock_sub = dedicated_clock(self, 'nmpc_clock')
        LifecycleNodeMixin.__init__(self, enable_communication_interface=True)
        self._answer_invalid_transitions()
        self.loop, self.active, self.building = None, False, False
        if self.p['autostart']:
            self.configure()  # a refused start-up raises here: exit code 2
            self.trigger_configure()
            self.trigger_activate()

    # -- lifecycle ------------------------------------------------------------------------------------
    def _answer_invalid_transitions(self):
        """rclpy's ChangeState service raises on a transition id not valid from the current state, leaving
        the caller unanswered: here that request is answered success: false, with a WARN."""
        service = self._service_change_state
        answer = service.callback

        def change_state(req, resp):
            try:
                return answer(req, resp)
            except RCLError as e:
                self.get_logger().warn(f'lifecycle transition {req.transition.id} refused in state '
                                       f'{self._state_machine.current_state[1]}: {e}')
                resp.success = False
                return resp
        service.callback = change_state

    def on_configure(self, state) -> TransitionCallbackReturn:
        if self.loop is None:
            self.building = True  # a signal meanwhile stops the node once this returns (runner)
            try:
                self.configure()
            except (ValueError, FileNotFoundError) as e:
                self.get_logger().error(f'configure failed: {e}')
                return TransitionCallbackReturn.FAILURE
            finally:
                self.building = False
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state) -> TransitionCallbackReturn:
        self.active = True
        with self.lock:   # (the state thread reads them for the step window)
            self.grid.stamps.clear()  # (those of a busy configure are sparse: see _report_rate)
        self.get_logger().info('active: commanding')
        return TransitionCallbackReturn.SUCCESS

    def on_deactivate(self, state) -> TransitionCallbackReturn:
        self.active = False
        self.get_logger().info('inactive: the safe command until activated again')
        return TransitionCallbackReturn.SUCCESS

    def on_cleanup(self, state) -> TransitionCallbackReturn:
        self.get_logger().error('cleanup is not supported: restart nmpc_node to configure it anew')
        return TransitionCallbackReturn.FAILURE

    def configure(self):
        """Build the controller (solver compiled or loaded from the cache) and its topics and timers."""
        p = self.p
        set_priority(self, p['nice'])  # before the solver process and the loop's threads start
        self.model = problems.model_of(p)
        loop = ControlLoop(self.model, p)
        try:
            loop.warm_up()  # the first real step then takes as long as any other
            self.io = robot_io.for_model(self.model)
            markers = Markers(config.resolve(p['mjcf']))
        except BaseException:  # refused (or interrupted) before anything of ROS was made: nothing is left
            loop.close()
            raise
        self.loop = loop
        self.state = None            # (stamp [s], x (nx,), receive time on the node clock [s])
        self.state_problem = None     # why the latest state message was rejected (a fault: ERROR)
        self.plan_problem = None
        self.last_step_wall, self.step_started, self.step_thread = time.monotonic(), None, None
        self.stuck_reported = None    # the start time of the stuck step whose stack was logged
        self.configured_at, self.stepped = time.monotonic(), False
        self.last_step_stamp, self.last_step_clock = -float('inf'), -float('inf')
        self.grid = pacing.StepGrid(self.loop.period)  # the steps' due times, in the states' time
        self.last_level, self.last_message = None, ''
        self.plan_requested_at, self.plan_future = None, None
        self.commanding_steps, self.stall_after = 0, int(os.environ.get(STALL_ENV, '0'))
        self.pending_plan = None      # ((t, x, u), built) received while holding: its clock starts with the commands
        self.sim_time = bool(self.get_parameter('use_sim_time').value)
        self.plans_building = 0       # plans whose gains are being built (plan_builder): each counts as pending
        self.timeline = 0             # counts the state's time going back (a restarted simulator)
        self.plan_builder = concurrent.futures.ThreadPoolExecutor(1, thread_name_prefix='nmpc_plan')

        self.cmd_pub = self.create_publisher(self.io.command_type, self.io.command_topic, DEPTH_1)
        self.command_topic = self.cmd_pub.topic_name   # resolved: /effort_controller/commands, /robot1/...
        self.cmd_msg = self.io.command(self.loop.safe, self.get_clock().now().to_msg())  # filled by each step
        self.pred_pub = self.create_publisher(JointTrajectory, '~/predicted_trajectory', DEPTH_1)
        self.pred_writer = None   # the predicted horizon's message, rewritten each step
        self.markers = markers
        self.marker_pub = self.create_publisher(MarkerArray, '~/markers', DEPTH_1)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.lock = threading.RLock()   # the loop, stepped by the state thread and by executor callbacks
        if self.loop.needs_plan:
            self.create_subscription(JointTrajectory, '~/plan', self.on_plan, 10)
            self.plan_client = self.create_client(PlanTrajectory, p['plan_service'])
            self.plan_service = self.plan_client.service_name
            self.create_service(Trigger, '~/replan', self.on_replan)
        # (in every mode: outside setpoint mode a setpoint message is refused with the reason, not unheard)
        self.create_subscription(JointState, '~/setpoint', self.on_setpoint, 10)
        self.setpoint_warnings = Throttle(1.0)   # a flood of one kind is said once a second, each other at once
        live = {'setpoint': self.set_setpoint,
                **{w: (lambda v, w=w: self.loop.set_weights(w, v)) for w in ('Q', 'R', 'Qf', 'fuel')},
                **{f'solver_options.{p["solver"]}.{key}': (lambda v, key=key: self.set_iteration_limit(key, v))
                   for key in settings.ITERATION_LIMITS.get(p['solver'], ())}}
        self.live = {name: self.locked(apply) for name, apply in live.items()}
        self.create_timer(max(1.0 / p['rate'], TIMER_MIN_PERIOD_S), self.on_timer)
        self.create_timer(1.0 / p['diagnostics_rate'], self.on_report)
        self.watchdog_stop = threading.Event()
        self.watchdog = threading.Thread(target=self.watch, name='nmpc_watchdog', daemon=True)
        self.watchdog.start()
        sys.setswitchinterval(GIL_SWITCH_S)
        gc.collect()
        gc.freeze()  # the ~70 000 objects of the imports and the solver out of the collector's scans (a full
        #              collection of them took 36 ms on a busy machine: a step that met one missed its deadline)
        with self.lock:  # last: its thread steps the loop from now on
            self.state_sub = DedicatedSubscription(self, self.io.state_type, self.io.state_topic, self.on_state,
                                                   DEPTH_1, 'nmpc_state', self.lock, self.realtime)
            self.state_topic = self.state_sub.topic_name
        self.get_logger().info(f'{p["mode"]} mode at {p["rate"]} Hz for {p["robot"]}; solver {p["solver"]}, '
                               f'N = {p["horizon_steps"]}, dt = {p["dt"]} s; nice {os.getpriority(os.PRIO_PROCESS, 0)}')

    def realtime(self, thread: str = 'state thread', above: int = 0):
        """On the state thread, before its first state, SCHED_FIFO at ``realtime_priority`` (0: not asked); on
        the watchdog thread (``above`` 1) one higher (at most 99): it must run while a step is stuck, also
        on one core."""
        priority = self.p['realtime_priority'] and min(self.p['realtime_priority'] + above, 99)
        refused = set_realtime(priority, thread) if priority else None
        if refused:
            self.get_logger().warn(refused)
        elif priority:
            self.get_logger().info(f'{thread}: SCHED_FIFO priority {priority}')

    # -- inputs ---------------------------------------------------------------------------------------
    def now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def locked(self, apply):
        """``apply(value)`` under the loop's lock."""
        def call(value):
            with self.lock:
                return apply(value)
        return call

    def on_state(self, msg):
        """A state (on the state thread, under the lock, DedicatedSubscription): a control step when it is due."""
        arrived = time.perf_counter()
        try:
            stamp, x = self.io.state(msg)
        except ValueError as e:
            self.state_problem = f'rejected {self.state_topic}: {e}'
            self.get_logger().warn(self.state_problem, throttle_duration_sec=1.0)
            return
        if stamp < self.last_step_stamp - self.loop.period:  # e.g. a restarted simulator, from t = 0
            self.get_logger().warn(f'the state\'s time went back from {self.last_step_stamp:.3f} s to {stamp:.3f} s '
                                   '(simulator restarted?): the loop starts over' +
                                   (', with a new plan' if self.loop.needs_plan else ''))
            self.loop.restart()
            self.pending_plan, self.plan_requested_at = None, None
            self.timeline += 1   # (a plan being built for the old time line is dropped)
            self.last_step_stamp = self.last_step_clock = -float('inf')
            self.grid.restart()
        # received: with sim time not before the state's own stamp (the state and the /clock message of its tick
        # come on two threads, in either order)
        now = self.now()
        self.state = (stamp, x, max(now, stamp) if self.sim_time else now)
        if self.grid.arrived(stamp):   # (it keeps the latest stamps: the window, the states' rate)
            self.control_step(arrived)

    def on_plan(self, msg: JointTrajectory):
        """A plan handed to this controller on ~/plan: followed from now if it starts near the state."""
        if list(msg.joint_names) != list(self.model.joint_names):
            return self._reject_plan(f'joints {list(msg.joint_names)}, expected {list(self.model.joint_names)}')
        try:
            plan = trajectory_arrays(msg)
        except ValueError as e:
            return self._reject_plan(str(e))
        if len(plan[0]) == 0:
            return self._reject_plan('no points')
        if self.state is None:
            return self._reject_plan('no valid state yet to check where it starts')
        start = wrap_near(plan[1][0], self.state[1], self.loop.angles)
        gap = float(np.linalg.norm(start - self.state[1]))
        if gap > self.p['plan_start_tolerance']:
            return self._reject_plan(f'it starts {gap:.3g} from the current state (plan_start_tolerance '
                                     f'{self.p["plan_start_tolerance"]}); ask ~/replan for one from here')
        self.accept(plan)

    def accept(self, plan):
        """Follow ``plan`` from the next state on (the plan's time starts when it is first used), or from the
        first command when still holding. Its gains (TVLQR: ~0.25 s for 2 s of plan, more on a busy machine)
        are built on a thread of their own (plan_builder), then installed under the loop's lock: neither the
        loop (it stalled while they were built under the lock) nor the executor waits for them."""
        with self.lock:
            self.plans_building += 1
            timeline = self.timeline
        self.plan_builder.submit(self._build_and_follow, plan, timeline)

    def _build_and_follow(self, plan, timeline: int):
        """(plan_builder's thread) build ``plan``'s gains and follow it, unless the state's time went back
        meanwhile (a restarted simulator: the loop asks for a new plan)."""
        built, why = None, None
        try:
            built = self.loop.build_plan(*plan)
        except ValueError as e:
            why = str(e)
        except Exception as e:   # (a thread's exception is otherwise lost in its future)
            why = f'building its gains failed: {type(e).__name__}: {e}'
        if why:
            self._reject_plan(why)
        with self.lock:
            self.plans_building -= 1
            if built is None:
                return
            if timeline != self.timeline:
                self.get_logger().warn('dropped a plan built for the time line before the simulator restarted')
            elif self.holding():
                self.pending_plan = (plan, built)
            else:
                self.follow(plan, built, None)

    def set_iteration_limit(self, key: str, value):
        started = time.monotonic()

        def done(error):
            if error is None:
                self.get_logger().info(f'solver_options.{self.p["solver"]}.{key} = {value} in effect after '
                                       f'{time.monotonic() - started:.1f} s')
            else:
                self.get_logger().error(f'solver_options.{self.p["solver"]}.{key} = {value} refused: {error}')
        self.loop.set_iteration_limit(key, value, done)

    def on_setpoint(self, msg: JointState):
        """A setpoint on ~/setpoint: the same as setting the parameter (which then shows it). No velocities
        (an empty list) is a setpoint at rest: velocities 0."""
        rest = len(msg.velocity) == 0 and len(msg.position) == len(msg.name)
        try:
            x = self.model.state_from_joints(msg.name, msg.position, [0.0] * len(msg.name) if rest else msg.velocity)
        except ValueError as e:
            return self._warn_setpoint(f'rejected setpoint: {e}')
        unknown = sorted(set(msg.name) - set(self.model.joint_names))   # (e.g. copied from a fuller state; a typo)
        if unknown:
            self._warn_setpoint(f'setpoint: joint {", ".join(unknown)} ignored: {self.p["robot"]} has '
                                f'{", ".join(self.model.joint_names)}')
        result = self.set_parameters([Parameter('setpoint', Parameter.Type.DOUBLE_ARRAY, x.tolist())])[0]
        if not result.successful:
            self._warn_setpoint(f'rejected setpoint: {result.reason.removeprefix("setpoint: ")}')

    def set_setpoint(self, value):
        """The live setpoint parameter (a ros2 param set, or a ~/setpoint message), logged."""
        before = self.loop.setpoint.x_ref
        self.loop.set_setpoint(value)
        after = self.loop.setpoint.x_ref
        self.get_logger().info(f'{"setpoint already in effect" if np.array_equal(before, after) else "new setpoint"} '
                               f'{np.round(after, 6).tolist()}')

    def _warn_setpoint(self, why: str):
        """A setpoint's warning, throttled by its kind: the text without its numbers (a stream of setpoints just
        out of bounds, each a little further, is one kind)."""
        if self.setpoint_warnings.ready(NUMBER.sub('#', why)):
            self.get_logger().warn(why)

    def on_replan(self, request, response):
        if self.state is None:
            response.success, response.message = False, 'no valid state yet to plan from'
            return response
        self.plan_requested_at = None
        response.success = self.request_plan()
        response.message = self.plan_problem
        return response

    def follow(self, plan, built, start):
        """Follow ``plan`` (t, x, u), ``built`` by the loop (ControlLoop.build_plan), from time ``start`` [s] on
        (None: from the next step's state)."""
        self.loop.use_plan(built, start)
        when = 'the next state on' if start is None else f't = {start:.3f} s'
        message = f'following a plan of {len(plan[0])} points over {plan[0][-1]:.3f} s from {when}'
        self._publish_diag('OK', message, {})
        self.get_logger().info(message)

    def _reject_plan(self, why: str):
        self._publish_diag('ERROR', f'rejected plan: {why}', {})
        self.get_logger().error(f'rejected plan: {why}')

    def request_plan(self) -> bool:
        """Ask the planner for a plan from the current state (at most once per plan_retry, one request at
        a time); its answer is followed. A request the planner does not answer (it went away during the
        solve, or plan_timeout passed) is given up and reported. Returns whether a request went out (else
        ``plan_problem`` says why)."""
        now = time.monotonic()
        if self.plan_future is not None and not self.plan_future.done():
            gone = not self.plan_client.service_is_ready()
            if not gone and now - self.plan_requested_at < self.p['plan_timeout']:
                return False  # still solving
            self.plan_client.remove_pending_request(self.plan_future)
            self.plan_future = None
            self.plan_problem = (f'planner lost: {self.plan_service} ' +
                                 ('went away during the solve' if gone else
                                  f'did not answer within plan_timeout {self.p["plan_timeout"]:g} s'))
            self.get_logger().error(self.plan_problem)
        if self.state is None or (self.plan_requested_at and now - self.plan_requested_at < self.p['plan_retry']):
            return False
        self.plan_requested_at = now
        if not self.plan_client.service_is_ready():
            self.plan_problem = f'planner service {self.plan_service} is not available'
            return False
        self.plan_problem = f'plan requested from {self.plan_service}'
        p = self.p
        req = PlanTrajectory.Request(start=self.state[1].tolist(), goal=p['plan_goal'], horizon=p['plan_horizon'],
                                     knots=p['plan_knots'], method=p['plan_method'], dense_samples=p['plan_samples'],
                                     robot=p['robot'])
        self.plan_future = self.plan_client.call_async(req)
        self.plan_future.add_done_callback(self.on_plan_response)
        return True

    def on_plan_response(self, future):
        res = future.result()
        if not res.success:
            self.get_logger().error(f'planner refused the plan: {res.message}')
            self.plan_problem = f'planner refused: {res.message}'
            return
        self.plan_problem = None
        self.accept(trajectory_arrays(res.dense_trajectory if res.dense_trajectory.points else res.trajectory))

    # -- the loop -------------------------------------------------------------------------------------
    def on_timer(self):
        if not self.lock.acquire(blocking=False):
            return  # a step is running on the state thread
        try:
            if self.loop.needs_plan and self.loop.plan is None and self.pending_plan is None \
                    and not self.plans_building:
                self.request_plan()
            # no state has triggered a step for 1.5 of the timer's periods (not the rate's: with states slower
            # than the rate, it would step each state again before the next one came)
            if self.now() - self.last_step_clock > 1.5 * max(self.loop.period, TIMER_MIN_PERIOD_S):
                self.control_step()
        finally:
            self.lock.release()

    def holding(self) -> bool:
        return not self.active or self.cmd_pub.get_subscription_count() < self.p['min_subscribers']

    def control_step(self, arrived: float = None):
        """One period of the loop on the latest state; publishes the command (and the horizon). arrived: when
        that state came (perf_counter [s]) if it triggered the step."""
        started, self.step_started, self.step_thread = time.perf_counter(), time.monotonic(), threading.get_ident()
        now = self.now()
        stamp, x, received = self.state if self.state else (now, None, now)
        holding = self.holding()
        self.commanding_steps += not holding
        if self.commanding_steps == self.stall_after and not holding:
            self.get_logger().warn(f'{STALL_ENV}: this step blocks for ever (test hook)')
            threading.Event().wait()
        if self.pending_plan is not None and not holding:
            self.follow(*self.pending_plan, None)   # from the next state on
            self.pending_plan = None
            self.last_step_clock = self.now()
            return
        cmd = self.loop.step(stamp, x, now - received, now)
        if holding:  # keep the solution warm, but command nothing yet
            cmd.u, cmd.level, cmd.prediction = self.loop.safe.copy(), 'WAIT', None
            cmd.message = (f'holding: {self.command_topic} has {self.cmd_pub.get_subscription_count()} of the '
                           f'{self.p["min_subscribers"]} subscribers it waits for (min_subscribers)'
                           if self.active else 'inactive (lifecycle): the safe command until activated')
        else:
            waiting_plan = self.loop.needs_plan and self.loop.plan is None
            reasons = [q for q in (self.state_problem if x is None else None,
                                   self.plan_problem if waiting_plan else None) if q]
            if cmd.level in ('WAIT', 'ERROR') and reasons:
                cmd.message += f' ({"; ".join(reasons)})'
            if cmd.level == 'WAIT' and any(q.startswith(('rejected', 'planner refused', 'planner lost'))
                                           for q in reasons):
                cmd.level = 'ERROR'  # bad input or a refusal is a fault, start-up or not
        stamp_msg = self.get_clock().now().to_msg() if self.io.stamped else None
        self.cmd_pub.publish(self.io.command(cmd.u, stamp_msg, self.cmd_msg))
        if arrived is not None and not holding:
            self.loop.command_path(time.perf_counter() - arrived)
        # the command is out: the rest of the step (the horizon, the next step's preparation, reports)
        prediction = self.loop.after_command()
        if prediction is not None and not holding:
            self.publish_prediction(stamp, prediction)
        self.loop.prepare()
        if time.perf_counter() - started > self.loop.period and not holding:
            self.loop.deadline_missed()  # (a warm-up step while holding delays no command)
        self.last_step_wall, self.last_step_clock, self.step_started = time.monotonic(), now, None
        self.stepped = True
        if x is not None and stamp > self.last_step_stamp:  # (a timer step on the same state moves nothing)
            if self.grid.is_due(stamp):   # (nor does one on a newer state not yet due)
                self.grid.stepped(stamp)
            self.last_step_stamp = stamp
        # a new level, or a new reason to wait (e.g. holding after the activation)
        if cmd.level != 'OK' and (cmd.level != self.last_level or
                                  cmd.level == 'WAIT' and cmd.message != self.last_message):
            self._publish_diag(cmd.level, cmd.message, {})
            if cmd.level == 'WAIT':  # (rclpy ties a severity to each logging call site)
                self.get_logger().info(cmd.message)
            elif cmd.level == 'WARN':
                self.get_logger().warn(cmd.message)
            else:
                self.get_logger().error(cmd.message)
        self.last_level, self.last_message = cmd.level, cmd.message

    def publish_prediction(self, stamp: float, prediction):
        """The horizon (absolute t (N+1,), x, u) of the step on the state stamped ``stamp`` [s], and its markers."""
        t, x, u = prediction
        if self.pred_pub.get_subscription_count() > 0:
            self.pred_writer = writer_for(self.pred_writer, self.model.joint_names, t, x, u)
            self.pred_pub.publish(self.pred_writer.write(t - t[0], x, u, stamp=time_msg(t[0])))
        if self.marker_pub.get_subscription_count() > 0:
            plan_x = self.loop.plan.x if self.loop.plan is not None else None
            self.marker_pub.publish(self.markers.msg(time_msg(stamp), x, plan_x))

    def watch(self):
        """The steady-clock watchdog (its own thread): every state_timeout s without a control step, or
        while a step has run for more than STUCK_STEP_S (a solve not returning), the safe command and
        ERROR. Runs whatever the executor does. (A slow step under that limit is not cut in on: its
        command follows, and the simulator holds the previous one meanwhile.)"""
        self.realtime('watchdog thread', above=1)
        period = self.p['state_timeout']
        while not self.watchdog_stop.wait(period):
            now, step_started = time.monotonic(), self.step_started
            stalled = now - self.last_step_wall
            if (now - step_started > STUCK_STEP_S) if step_started is not None else stalled > period:
                self.cmd_pub.publish(self.io.command(self.loop.safe, self.get_clock().now().to_msg()))
                if not self.stepped and now - self.configured_at < self.p['startup_grace']:  # a normal start-up
                    self._publish_diag('WAIT', 'starting: no state or clock yet, safe command', {})
                    continue
                why = f'control loop stalled for {stalled:.1f} s (clock stopped, or a step running for longer than {STUCK_STEP_S:g} s): safe command'
                self._publish_diag('ERROR', why, {})
                self.get_logger().error(why, throttle_duration_sec=1.0)
                if step_started is not None and step_started != self.stuck_reported:
                    self.stuck_reported = step_started
                    self.get_logger().error(f'the step running for {now - step_started:.1f} s is at:\n{self._stack()}')

    def _stack(self) -> str:
        """Where the thread running the current control step is now (for a stuck step's log)."""
        frame = sys._current_frames().get(self.step_thread)
        return ''.join(traceback.format_stack(frame)[-8:]) if frame is not None else '(the step has just ended)'

    def close(self):
        """Stop the state and watchdog threads and the solver process (runner calls this before the node is
        destroyed)."""
        if self.loop is not None:
            stuck = not self.state_sub.close(STATE_THREAD_STOP_S)
            if not stuck:  # (a build in progress ends by taking the loop's lock, which a stuck step holds)
                self.plan_builder.shutdown(cancel_futures=True)
            self.watchdog_stop.set()
            self.watchdog.join(2.0)
            self.loop.close()
            if stuck:  # as runner.run does for a callback of the executor's that does not return
                print(f'[nmpc_ros] a control step has not returned {STATE_THREAD_STOP_S:g} s after the stop: '
                      'stopping the node without it, exit code 1', file=sys.stderr, flush=True)
                rclpy.try_shutdown()
                os._exit(1)
        if self.clock_sub is not None:
            self.clock_sub.close(STATE_THREAD_STOP_S)

    def destroy_node(self):
        """The node and its lifecycle state machine, which rclpy 7.1's destroy_node leaves alive: it holds the rcl
        node, and with it the DDS participant, whose deletion (the peers see the node leave) would wait for
        the interpreter's finalization (runner.exit_now skips it: the peers would see it leave only when its
        lease ran out)."""
        super().destroy_node()
        self._state_machine.destroy_when_not_in_use()

    def on_report(self):
        if self.last_level is None:
            return
        if not self.lock.acquire(timeout=REPORT_WAIT_S):
            return  # a step that does not return (the watchdog reports it)
        try:
            values, stamps = self.loop.report(), list(self.grid.stamps)  # (the state thread appends under the lock)
        finally:
            self.lock.release()
        self._publish_diag(self.last_level, self.last_message, values)
        self._report_rate(stamps)
        others = self.count_publishers(self.command_topic) - 1
        if others > 0:  # two controllers on one robot
            why = (f'{others} other publisher(s) on {self.command_topic}: another controller is commanding '
                   f'this robot')
            self._publish_diag('ERROR', why, {}, 'command topic')
            self.get_logger().error(why, throttle_duration_sec=5.0)

    def _report_rate(self, stamps: list):
        """WARN when the configured rate is above the states' rate (the loop steps each state once, so it runs
        at theirs): the parameter does not take the effect asked for. The states' rate is that of the shortest
        interval between the latest ``stamps`` [s] received while active: a state that came while the node was
        busy is skipped for the newest one (no lower estimate from those)."""
        intervals = np.diff(stamps)
        intervals = intervals[intervals > 0]
        if not self.active or intervals.size < MIN_RATE_INTERVALS:
            return
        states_hz = 1.0 / intervals.min()
        if self.p['rate'] > 1.05 * states_hz:
            why = (f'rate {self.p["rate"]:g} Hz is above the rate of the states on {self.state_topic} '
                   f'({states_hz:.0f} Hz): each state is stepped once, so the loop runs at {states_hz:.0f} Hz; '
                   'raise the states\' rate (sim_node: publish_rate) or lower rate')
            self._publish_diag('WARN', why, {'states_rate_hz': round(states_hz, 1)}, 'rate')
            self.get_logger().warn(why, throttle_duration_sec=30.0)

    def _publish_diag(self, level, message, values, what='control'):
        values = dict(values, mode=self.p['mode'])
        self.diag_pub.publish(diagnostics(self.status_name(what), level, message, values,
                                          stamp=self.get_clock().now().to_msg()))


main = main_for(NMPCNode)
