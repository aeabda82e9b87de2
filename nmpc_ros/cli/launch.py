"""``nmpc-ros launch``: the project's nodes as separate processes, with one robot's parameters.

Everything given (robot, files, --set values, duration, pushes, rendering) is checked before any node
starts. With the controller among the nodes, the run is recorded from the topics and ends with a summary
(settling time, final state error, max |u|, solve times, achieved rate), a PNG plot, and optionally a
JSON summary and a rendered video. ``--duration`` counts from the controller's first non-zero command (zeros are its safe command while it starts), so a
controller that is still preparing (compiling its solver) is waited for, not cut short. ``--namespace
robot1`` puts the whole robot under /robot1 (its topics, services, nodes and clock; see launch_args), so
that several launches run side by side in one ROS domain.
"""
import json
import sys
import time
from pathlib import Path

import numpy as np
import yaml

from .. import config, launch_args, problems, tracking
from ..closed_loop import control_integral, plan_error, plot_run, summarize, touchdown
from ..control import settings as controller
from ..control.lqr_tree import follower
from ..control.vhc import VHCMode
from ..nodes.parameters import ROS_OWN
from . import bag, processes
from .arguments import output_file, output_folder
from .lifecycle import Activation

NODES = {'sim': 'sim_node', 'planner': 'planner_node', 'nmpc': 'nmpc_node'}
STARTUP_S = 30.0
PREPARE_S = 600.0   # longest wait for the controller's first command (a first JIT compile takes ~30 s)
WAITING_NOTE_S = 30.0   # while that wait lasts, the controller's status is printed this often [s]
LAUNCH_SECTION = 'nmpc_ros_launch'   # config/<robot>.yaml: what "settled" (or "landed") means for the robot
STEP_BAND = 0.05   # a state moved by a live setpoint, not watched, is settled within this fraction of its step
MIN_BAND = 1e-3    # ... but not tighter than this (in its unit): a step of 1e-7 is not timed to within 5e-9
SUMMARY_SCHEMA = [
    config.Param('robot', 'str', '', ''), config.Param('mjcf', 'str', '', ''),
    config.Param('watch', 'strs', None, 'states whose settling the summary times (names)'),
    config.Param('tolerance', 'floats', None, 'settled when every |watched state - goal| < its tolerance, one per '
                 'watched state'),
    config.Param('settle_within', 'float', 0.0, 'success: settled within this many s of the first command '
                 '(0 = any time)', config.non_negative),
    config.Param('hold', 'float', 0.0, 'success: and held settled for at least this many s', config.non_negative),
    config.Param('touchdown', 'str', '', 'a height state: the run is judged when it first comes within '
                 'touchdown_height of its goal (success: every watched state within tolerance then); "" = settling'),
    config.Param('touchdown_height', 'float', 0.0, 'see touchdown [m]', config.non_negative),
    config.Param('track_states', 'strs', [], 'plan modes: the states whose error to the plan is reported (RMS, max)'),
    config.Param('report_min', 'strs', [], 'states whose smallest value over the run is reported'),
    config.Param('fuel', 'floats', [], 'one weight per control: the summary reports ∫ fuel·u dt of the closed '
                 'loop (until touchdown) and of the plan'),
]


def add_parser(sub):
    p = sub.add_parser('launch', help='start the nodes for a robot; Ctrl-C stops them all')
    p.add_argument('--robot', default='cartpole', help='config/<robot>.yaml to use (default cartpole)')
    p.add_argument('--mode', choices=controller.MODES, help='controller mode (default: the config\'s)')
    p.add_argument('--tree', metavar='TREE', help='LQR-tree file for --mode lqr_tree (nmpc-ros lqr-tree --out)')
    p.add_argument('--duration', type=float, default=0.0,
                   help='stop this many seconds after the controller\'s first command (0 = until Ctrl-C)')
    p.add_argument('--nodes', nargs='+', choices=sorted(NODES),
                   help='which nodes to start (default: every node the robot\'s config has a section for)')
    p.add_argument('--params', action='append', default=[], metavar='FILE',
                   help='extra ROS parameters file applied after the robot\'s (repeatable)')
    p.add_argument('--set', action='append', default=[], metavar='NODE.PARAM=VALUE',
                   help='override one parameter, e.g. sim_node.body_mass_scale.pole=1.2 (repeatable)')
    p.add_argument('--push', action='append', default=[], metavar='TIME:FX',
                   help='push the simulated robot with FX newtons along x, TIME s (sim time) after the '
                        'controller\'s first command (repeatable)')
    p.add_argument('--out', default='out', help='folder for the plot (default ./out)')
    p.add_argument('--summary', metavar='FILE', help='also write the summary as JSON')
    p.add_argument('--video', metavar='FILE', help='render the run to a GIF (needs MUJOCO_GL=egl and libEGL)')
    p.add_argument('--bag', metavar='DIR', help='record every topic to a new rosbag2 folder (MCAP storage)')
    p.add_argument('--namespace', default='', metavar='NS',
                   help='put the robot\'s nodes under this ROS namespace, e.g. robot1: /robot1/joint_states, '
                        '/robot1/nmpc_node, its clock on /robot1/clock (default: none)')
    p.set_defaults(run=run)


def overrides(settings: list, mode) -> dict:
    """{node: {param: value}} from NODE.PARAM=VALUE strings (and the mode for the controller); values stay
    text, which ROS reads as YAML (see ``config.typed``)."""
    out = {'nmpc_node': {'mode': mode}} if mode else {}
    for s in settings:
        key, sep, value = s.partition('=')
        node, dot, param = key.partition('.')
        if not (sep and dot and param):
            raise ValueError(f'--set needs NODE.PARAM=VALUE, got {s!r}')
        out.setdefault(node, {})[param] = value
    return out


def pushes(specs: list, duration: float, real_time_factor: float) -> list:
    """[(sim time [s] after the first command, force x [N])] from TIME:FX strings, in time order; a time
    before 0 or not before the run's end in sim time (``duration`` [s, wall] x ``real_time_factor``; either
    0: no end), or a force not finite, is refused."""
    try:
        schedule = sorted((float(t), float(f)) for t, f in (s.split(':') for s in specs))
    except ValueError:
        raise ValueError(f'--push needs TIME:FX (seconds:newtons), got {specs}') from None
    end = duration * real_time_factor or np.inf
    for t, f in schedule:
        if not (0 <= t < end and np.isfinite(f)):
            raise ValueError(f'--push {t:g}:{f:g}: needs a time in [0, {end:g}) s of sim time after the first '
                             f'command (--duration {duration:g} s at real_time_factor {real_time_factor:g}) and a '
                             'finite force' if end < np.inf else
                             f'--push {t:g}:{f:g}: needs a time >= 0 s after the first command and a finite force')
    return schedule


def node_schemas() -> dict:
    """Each node's parameter schema, to check a launch's settings before starting anything."""
    from sim_node.node import SCHEMA as SIM
    from .. import planner
    return {'sim_node': SIM, 'planner_node': planner.SCHEMA, 'nmpc_node': controller.SCHEMA,
            LAUNCH_SECTION: SUMMARY_SCHEMA}


def node_settings(robot: str, node: str, params_files, settings: dict) -> dict:
    """The flat values ``node`` gets: the robot's file, then each ``--params`` file, then ``--set``."""
    values = {}
    for path in [config.robot_file(robot)] + list(params_files):
        values.update(config.node_values(path, node))
    values.update({k: config.typed(v) if isinstance(v, str) else v for k, v in settings.get(node, {}).items()})
    return values


def check(args, settings: dict, nodes: list):
    """Refuse, before anything starts, what would fail or be ignored later (raises ValueError)."""
    if not args.duration >= 0:
        raise ValueError(f'--duration must be >= 0 s (0 = until Ctrl-C), got {args.duration}')
    for f in args.params:
        if not Path(f).is_file():
            raise ValueError(f'--params: no such file {f}')
        try:
            yaml.safe_load(Path(f).read_text())
        except yaml.YAMLError as e:
            raise ValueError(f'--params {f}: not a YAML parameters file ({e})') from None
    schemas = node_schemas()
    unknown = sorted(set(settings) - set(schemas))
    if unknown:
        raise ValueError(f'--set: no node named {", ".join(unknown)} (nodes: {", ".join(schemas)})')
    summary = [LAUNCH_SECTION] if 'nmpc' in nodes and 'sim' in nodes else []  # read only for the summary
    for node in [NODES[n] for n in nodes] + summary:
        values = node_settings(args.robot, node, args.params, settings)
        try:
            checked = config.validate(schemas[node], values, ignore=ROS_OWN)
            if node == 'nmpc_node':  # what needs the model too: sizes, names, the LQR-tree file
                model = problems.model_of(checked)
                controller.resolve(model, checked)
                follower(model, checked)
        except config.ParameterError as e:
            raise ValueError(f'{node}: {e}') from None
    if args.push and not ('nmpc' in nodes and 'sim' in nodes):
        raise ValueError('--push: pushes the simulated robot during a closed loop: needs the sim and nmpc nodes')
    output_folder('--out', args.out)
    for option in ('--summary', '--video'):
        output_file(option, getattr(args, option[2:]), made=[args.out])
    output_folder('--bag', args.bag, new=True)
    if args.video:
        from sim_node.render import check as rendering_works
        rendering_works()


def configured_nodes(path) -> list:
    """The short names of the nodes that config file ``path`` has a section for."""
    return [short for short, node in NODES.items() if config.has_section(path, node)]


def start_nodes(args, nodes: list, settings: dict, ns: str) -> list:
    """Start ``nodes`` (executable names) in namespace ``ns`` ('' = none). In a namespace each gets one
    parameters file keyed by its full name with what the robot's file, the --params files and --set give it
    (a plain ``nmpc_node:`` section or ``-p nmpc_node:...`` does not reach /robot1/nmpc_node), and its
    simulator's clock (launch_args)."""
    if not ns:
        return processes.start(args.robot, nodes, args.params, settings)
    ros_args = ['-r', f'__ns:={ns}'] + [a for old, new in launch_args.remappings(ns) for a in ('-r', f'{old}:={new}')]
    procs = []
    for n in nodes:
        file = launch_args.node_file(f'{ns}/{n}', node_settings(args.robot, n, args.params, settings))
        try:
            procs.append(processes.NodeProcess(n, processes.node_argv(n, [file], {}) + ros_args, files=[file]))
        except BaseException:   # (no such executable: the file is not the process's to remove)
            Path(file).unlink()
            raise
    return procs


def launch_settings(args):
    """What this launch starts, checked: (nodes (short names), settings (node -> name -> value, with the
    --set, --mode and --tree values and the defaults the launcher adds), the summary's set-up or None
    when nothing is recorded (no sim or no nmpc))."""
    settings = overrides(args.set, args.mode)
    if args.tree:
        settings.setdefault('nmpc_node', {})['tree_file'] = str(Path(args.tree).resolve())
    path = config.robot_file(args.robot)
    nodes = args.nodes or configured_nodes(path)
    check(args, settings, nodes)
    recording = 'nmpc' in nodes and 'sim' in nodes
    what = summary_setup(args.robot, args.params, settings) if recording else None
    if what and what['nmpc']['mode'] == 'vhc':  # the orbit is local: start upright on the constraint (unless --set)
        start = VHCMode(what['model'], what['nmpc']).start()
        settings.setdefault('sim_node', {}).setdefault('initial_qpos', str(start))
    if args.video and what and what['model'].order == 1:
        raise config.ParameterError(f'--video: renders joint positions; {args.robot} is a mobile base (not supported)')
    if 'sim' in nodes:  # the simulator is the clock: the other nodes time and stamp in sim time
        for node in launch_args.SIM_TIME_NODES:
            settings.setdefault(node, {}).setdefault('use_sim_time', 'true')
    if recording:  # the controller acts once the simulator and the recorder take its commands (start_recorded)
        settings.setdefault('nmpc_node', {}).setdefault('min_subscribers', 2)
        settings['nmpc_node'].setdefault('autostart', 'false')  # the launcher drives its lifecycle
    return nodes, settings, what


def start_recorded(args, settings: dict, ns: str, what: dict, stop):
    """Record the whole motion: start the simulator and wait until its states are heard (or it died, or
    ``stop``). Returns (the recorder, [the simulator's process])."""
    from .recorder import Recorder
    recorder = Recorder(what['model'], ns)
    procs = start_nodes(args, ['sim_node'], settings, ns)
    if not recorder.wait_for(lambda: recorder.t, STARTUP_S, lambda: stop.is_set() or procs[0].died()):
        code = procs[0].proc.poll()
        print(f'[launch] sim_node exited with code {code} before publishing /joint_states'
              if code is not None else f'[launch] no /joint_states from sim_node within {STARTUP_S} s',
              file=sys.stderr)
    return recorder, procs


def run(args) -> int:
    ns = launch_args.namespace(args.namespace)
    nodes, settings, what = launch_settings(args)
    schedule = pushes(args.push, args.duration, node_settings(args.robot, 'sim_node', args.params, settings).get(
        'real_time_factor', 1.0)) if args.push else []   # (with pushes, check() has checked sim_node's settings)
    with processes.stop_signals() as stop, bag.recording(args.bag):
        recorder, procs = None, []
        try:
            if what:
                recorder, procs = start_recorded(args, settings, ns, what, stop)
                nodes = [n for n in nodes if n != 'sim']
            if not stop.is_set():
                procs += start_nodes(args, [NODES[n] for n in nodes], settings, ns)

            managed = recorder and str(settings['nmpc_node']['autostart']).lower() == 'false'
            activation = Activation(recorder.node, f'{ns}/nmpc_node') if managed else None

            next_note = [time.monotonic() + WAITING_NOTE_S]

            def on_tick():
                if recorder and not recorder.acting and time.monotonic() >= next_note[0]:
                    next_note[0] += WAITING_NOTE_S
                    print('[launch] no non-zero command from the controller yet (starting or holding, it sends '
                          f'zeros); its status: {recorder.status()}',
                          file=sys.stderr, flush=True)
                if activation:
                    activation.step()
                    if activation.failed:
                        stop.set()
                while recorder and recorder.acting and schedule and \
                        recorder.sim_time() - recorder.acting_since >= schedule[0][0]:
                    recorder.push([schedule.pop(0)[1], 0.0, 0.0])

            ready = (lambda: recorder.acting and (activation is None or activation.done)) if recorder else None
            if recorder and what['nmpc']['mode'] == 'vhc':  # its start (upright) is unstable: restart there
                ready = _then(ready, recorder.reset_sim)     # when the controller's first command arrives
            code = processes.supervise(procs, args.duration, stop, on_tick, ready, PREPARE_S,
                                       on_stop=recorder.freeze if recorder else None)
            code = 1 if activation and activation.failed else code
        except BaseException:
            processes.stop_all(procs)
            raise
        finally:
            if recorder:
                recorder.close(departed=[(p.name, ns or '/') for p in procs])
    if recorder and not (activation and activation.failed):   # (after a clash it recorded another robot too)
        report(args, recorder, what, ns)
    return code


def _then(ready, action):
    """``ready`` that calls ``action`` once, the first time it holds."""
    done = []

    def check():
        if not done and ready():
            done.append(action())
        return bool(done)
    return check


def summary_setup(robot: str, params_files, settings: dict) -> dict:
    """What the summary of this run needs, checked now: the controller's parameters (with the --params
    files and --set values), its model, the goal (setpoint, or the plan's goal), and the robot's
    nmpc_ros_launch section with state names turned into indices."""
    nmpc = config.validate(controller.SCHEMA, node_settings(robot, 'nmpc_node', params_files, settings), ROS_OWN)
    model = problems.model_of(nmpc)
    checked = controller.resolve(model, nmpc)
    goal = checked['setpoint'] if nmpc['mode'] in ('setpoint', 'vhc') else \
        (nmpc['plan_goal'] or node_settings(robot, 'planner_node', params_files, settings)['goal'])
    sec = config.validate(SUMMARY_SCHEMA, node_settings(robot, LAUNCH_SECTION, params_files, settings))

    def index(key, names):
        unknown = [n for n in names if n not in model.state_names]
        if unknown:
            raise config.ParameterError(f'{LAUNCH_SECTION}.{key}: no state named {unknown[0]!r} '
                                        f'(states: {", ".join(model.state_names)})')
        return [model.state_names.index(n) for n in names]

    if len(sec['tolerance']) != len(sec['watch']) or min(sec['tolerance'], default=0) <= 0:
        raise config.ParameterError(f'{LAUNCH_SECTION}.tolerance: needs one value > 0 per watched state '
                                    f'({len(sec["watch"])})')
    if sec['fuel'] and len(sec['fuel']) != model.nu:
        raise config.ParameterError(f'{LAUNCH_SECTION}.fuel: needs {model.nu} values, one per control')
    return {'nmpc': nmpc, 'model': model, 'goal': np.asarray(goal, float), 'section': sec,
            'watch': index('watch', sec['watch']), 'track': index('track_states', sec['track_states']),
            'minimum': index('report_min', sec['report_min']),
            'touchdown': index('touchdown', [sec['touchdown']])[0] if sec['touchdown'] else None,
            'angles': checked['angles']}


def judge(s: dict, what: dict, t, x, tu, u, plan, plan_start):
    """Adds the robot's own figures to summary ``s`` (touchdown, minima, error to the plan, fuel) and its
    verdict ``success`` by the config's criterion, within the actuator limits and without NaN; ``failed``:
    why not, one reason per criterion missed ([] on success)."""
    sec, model, goal = what['section'], what['model'], np.asarray(s['goal'])
    end, failed = t[-1], []
    if what['touchdown'] is not None:
        s['touchdown'] = touchdown(t, x, goal, what['touchdown'], sec['touchdown_height'], what['watch'],
                                   sec['tolerance'], s['control_start_s'], what['angles'])
        if s['touchdown']:
            end = s['control_start_s'] + s['touchdown']['time_s']
            failed += [] if s['touchdown']['landed'] else ['came down with a watched state outside its tolerance']
        else:
            failed.append(f'{sec["touchdown"]} never came within touchdown_height of the goal')
    elif what['nmpc']['mode'] == 'vhc':   # a periodic motion: judged on its orbit, not by settling
        s['orbit'] = VHCMode(model, what['nmpc']).on_orbit(t, x)
        failed += [] if s['orbit']['on_orbit'] else ['not on the orbit']
    else:
        settled, held = s['settle_time_s'], s['held_s']
        if settled is None:
            failed.append('never settled')
        elif sec['settle_within'] and settled > sec['settle_within']:
            failed.append(f'settled after {settled:.2f} s, beyond settle_within {sec["settle_within"]:g} s')
        if settled is not None and held < sec['hold']:
            failed.append(f'held {held:.2f} s, under hold {sec["hold"]:g} s')
    if what['minimum']:
        s['minimum'] = {model.state_names[i]: float(x[:, i].min()) for i in what['minimum']}
    if what['track'] and plan is not None and plan_start is not None:
        s['plan_error'] = plan_error(t, x, plan, plan_start, what['track'], what['angles'])
    if sec['fuel']:
        s['fuel'] = {'closed_loop': control_integral(tu, u, sec['fuel'], s['control_start_s'], end)}
        if plan is not None:   # until its own touchdown, like the closed loop
            tp, xp = np.asarray(plan[0]), np.asarray(plan[1])
            down = np.flatnonzero(xp[:, what['touchdown']] <= goal[what['touchdown']] + sec['touchdown_height']) \
                if what['touchdown'] is not None else []
            s['fuel']['plan'] = control_integral(tp, plan[2], sec['fuel'], tp[0], tp[down[0]] if len(down) else tp[-1])
    lo, hi = np.asarray(model.u_min) - 1e-9, np.asarray(model.u_max) + 1e-9
    s['within_limits'] = bool(len(u) and np.all((u >= lo) & (u <= hi)))
    failed += [] if s['within_limits'] else ['a command outside the actuator limits' if len(u) else 'no command']
    failed += ['a NaN command'] if s['any_nan_command'] else []
    s['failed'], s['success'] = failed, not failed


def report(args, recorder, what, ns=''):
    """Print the summary of the recorded run and write its plot (and JSON, video)."""
    t, x, tu, u = recorder.arrays()
    if len(t) < 2:
        print('[launch] no closed-loop data recorded')
        return
    model, goal, nmpc = what['model'], what['goal'], what['nmpc']
    changes = changed(recorder.setpoints, goal) if nmpc['mode'] == 'setpoint' else []   # (live in that mode only)
    watch, tolerance = settle_criteria(what, changes)
    if changes:   # judged against the setpoint in effect at the end, from when it was set
        goal = changes[-1][1]
    s = summarize(t, x, tu, u, goal, watch, tolerance, what['angles'], since=changes[-1][0] if changes else None)
    s['watched'] = {model.state_names[i]: tol for i, tol in zip(watch, tolerance)}
    s['setpoint_changes'] = [{'time_s': tc, 'setpoint': g.tolist()} for tc, g in changes]
    st = np.array(recorder.solve_times)
    rates = [float(r[2]['rate_hz']) for r in recorder.reports if 'rate_hz' in r[2]]
    s.update(robot=args.robot, mode=nmpc['mode'], namespace=ns or '/',
             solve_time_ms={'median': float(np.median(st)) if st.size else None,
                            'p95': float(np.percentile(st, 95)) if st.size else None,
                            'max': float(st.max()) if st.size else None, 'steps': int(st.size)},
             rate_hz=float(np.median(rates)) if rates else None,
             deadline_misses=int(sum(int(r[2].get('deadline_misses', 0)) for r in recorder.reports)),
             last_status=recorder.reports[-1][1] if recorder.reports else '')
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    plot = out / f'{ns.strip("/").replace("/", "_") + "_" if ns else ""}{args.robot}_{s["mode"]}.png'
    plan_start = followed_plan(recorder)
    judge(s, what, t, x, tu, u, recorder.plan, plan_start)
    follows = plan_start if model.order == 1 and plan_start is not None else None
    if follows:   # a mobile base along a planned path: x-y plot, tracking errors
        s['tracking'] = tracking.errors(t, x, recorder.plan, follows)
        tracking.plot_path(plot, t, x, tu, u, recorder.plan, follows, model.control_names,
                           f'{args.robot} closed loop, {s["mode"]} mode')
    else:
        plot_run(plot, t, x, tu, u, what['goal'], model.state_names, model.control_names,
                 f'{args.robot} closed loop, {s["mode"]} mode',
                 None if s['settle_time_s'] is None else s['judged_from_s'] + s['settle_time_s'], what['angles'],
                 changes)
    s['plot'] = str(plot)
    print(format_summary(s, what['section'], model))
    if follows:
        print(tracking.format_errors(s['tracking']))
    if args.summary:
        Path(args.summary).write_text(json.dumps(s, indent=1))
    if args.video:
        from sim_node.render import render_gif
        render_gif(config.resolve(nmpc['mjcf']), t, x[:, :model.nq], args.video)
        print(f'  video: {args.video}')


def changed(setpoints, goal) -> list:
    """Of the setpoints set live ((sim time [s], state (nx,)) in order), those that changed the one in effect
    (starting from ``goal``): setting the current value again changes nothing."""
    out = []
    for t, x in setpoints:
        if not np.array_equal(x, out[-1][1] if out else goal):
            out.append((t, x))
    return out


def settle_criteria(what, changes) -> tuple:
    """(indices, tolerances) of the states whose settling is timed: the config's ``watch``, and when the setpoint
    changed live (``changes``, as from ``changed``), every other state a change moved (an earlier one too: the
    state may still be on its way when the last comes), settled within STEP_BAND of its last step, MIN_BAND at
    least (moving the cart 0.5 m: |slider - goal| < 0.025); not for a robot judged by its touchdown (by the
    config's watch)."""
    watch, tolerance = list(what['watch']), list(what['section']['tolerance'])
    if changes and what['touchdown'] is None:
        goals = np.array([what['goal']] + [g for _, g in changes])
        steps = np.abs(np.diff(goals, axis=0))
        for i in np.flatnonzero(steps.any(axis=0)):
            if i not in watch:
                watch.append(int(i))
                tolerance.append(max(STEP_BAND * float(steps[steps[:, i] > 0, i][-1]), MIN_BAND))
    return watch, tolerance


def followed_plan(recorder):
    """The time [s] from which the controller followed the recorded plan (it reports it), or None."""
    starts = [float(r[2]['plan_start']) for r in recorder.reports if 'plan_start' in r[2]]
    return starts[-1] if recorder.plan is not None and starts else None


def format_summary(s, sec, model) -> str:
    tolerances = s['watched']
    watched = ', '.join(f'|{n} - goal| < {tol:g}' for n, tol in tolerances.items())
    moved = [n for n in tolerances if n not in sec['watch']]
    if moved:
        watched += f'; {", ".join(moved)}: {STEP_BAND:.0%} of the live setpoint\'s step'
    st = s['solve_time_ms']
    solve = 'n/a' if st['median'] is None else f'median {st["median"]:.2f} ms, p95 {st["p95"]:.2f} ms, ' \
                                               f'max {st["max"]:.2f} ms over {st["steps"]} steps'
    limits = ', '.join(f'{a:.3g}' for a in np.maximum(np.abs(model.u_min), np.abs(model.u_max)))
    if sec['touchdown']:
        td = s['touchdown']
        verdict = (f'  touchdown ({sec["touchdown"]} within {sec["touchdown_height"]:g} of the goal): never' if td is None
                   else f'  touchdown {td["time_s"]:.2f} s after the first command, {"landed" if td["landed"] else "NOT landed"} '
                        f'({watched}): errors {np.round(td["error"], 4).tolist()}, state {np.round(td["state"], 4).tolist()}')
    elif 'orbit' in s:
        o = s['orbit']
        verdict = (f'  on the orbit over the last {o["window_s"]:g} s: {"yes" if o["on_orbit"] else "NO"} (amplitude '
                   f'{o["amplitude"]:.4f} rad, configured {o["configured_amplitude"]:g}; max |x - Φ(θ)| '
                   f'{o["max_constraint_error"]:.4f} m)')
    else:
        changes = s.get('setpoint_changes')
        since = 'the first command' + (' (the setpoint was set live before it)' if changes else '')
        if changes and s['judged_from_s'] > s['control_start_s']:
            since = (f'the setpoint set live at {s["judged_from_s"]:.2f} s of sim time' +
                     (f' (the last of {len(changes)} changes)' if len(changes) > 1 else ''))
        verdict = f'  settled ({watched}): ' + (f'never after {since}' if s['settle_time_s'] is None else
                                              f'{s["settle_time_s"]:.2f} s after {since} (held {s["held_s"]:.2f} s)')
    lines = [
        f'[launch] closed loop: {s["robot"]}, {s["mode"]} mode, {s["duration_s"]:.2f} s of sim time: '
        f'{"success" if s["success"] else "FAILED (" + "; ".join(s.get("failed", [])) + ")"}', verdict,
        f'  final error: {dict(zip(tolerances, np.round(s["final_error"], 4).tolist()))}; whole state |x - goal| '
        f'{s["final_state_error_norm"]:.4g} (per state {np.round(s["final_state_error"], 4).tolist()})',
        f'  final state {np.round(s["final_state"], 4).tolist()}, goal {np.round(s["goal"], 4).tolist()}',
        f'  max |u|: {np.round(s["max_abs_u"], 3).tolist()} (limits {limits})']
    if 'minimum' in s:
        lines.append('  minimum over the run: ' + ', '.join(f'{k} {v:.4g}' for k, v in s['minimum'].items()))
    if s.get('plan_error'):
        e = s['plan_error']
        lines.append(f'  error to the plan ({", ".join(sec["track_states"])}) over {e["tracked_s"]:.2f} s of its '
                     f'{e["plan_duration_s"]:.2f} s: RMS {e["rms"]:.4g}, max {e["max"]:.4g}')
    if 'fuel' in s:
        f = s['fuel']
        lines.append(f'  fuel (∫ fuel·u dt): closed loop {f["closed_loop"]:.4g}' +
                     (f', plan {f["plan"]:.4g} ({100 * (f["closed_loop"] / f["plan"] - 1):+.1f} %)' if f.get('plan') else ''))
    lines += [f'  solve time: {solve}',
              f'  achieved rate: {s["rate_hz"] or 0:.1f} Hz, deadline misses: {s["deadline_misses"]}',
              f'  plot: {s["plot"]}']
    return '\n'.join(lines)
