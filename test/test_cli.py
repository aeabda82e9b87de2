"""The ``nmpc-ros`` command line against real node processes: echo, topics, launch; and the launch file."""
import filecmp
import json
import os
import shutil
import signal
import py_compile
import re
import sys
import time
from importlib import metadata
from pathlib import Path

import pytest
import yaml
from rcl_interfaces.msg import Parameter, ParameterEvent, ParameterType, ParameterValue
from sensor_msgs.msg import JointState

from nmpc_ros.cli import processes
from nmpc_ros.cli.arguments import output_file, output_folder
from nmpc_ros.cli.main import parser
from nmpc_ros.cli.recorder import Recorder
from rosproc import CARTPOLE_YAML, REPO, Process, alive, cli, node_argv, run, running

LAUNCH_FILE = REPO / 'launch' / 'nmpc_ros.launch.py'
SCRIPTS = {ep.name for ep in metadata.distribution('nmpc_ros').entry_points if ep.group == 'console_scripts'}


@pytest.fixture(scope='class')
def sim_for_class(ros):
    """A sim_node for one test class, stopped at the class's end (before the launch tests start theirs)."""
    with running(node_argv('sim_node', CARTPOLE_YAML)) as p:
        ros.messages(JointState, '/joint_states', 1, timeout=20.0)
        yield p


POSITIVE = 'must be a finite number of seconds > 0, got '   # (plan --timeout's refusal)


@pytest.mark.usefixtures('sim_for_class')
class TestWithSimNode:
    """echo and topics against a running sim_node."""

    def test_echo_count_prints_that_many_joint_states(self):
        result = run(cli('echo', '/joint_states', '--count', 3), timeout=30.0)
        assert result.returncode == 0, result.stderr
        docs = [d for d in yaml.safe_load_all(result.stdout) if d is not None]
        assert len(docs) == 3, result.stdout
        for d in docs:
            assert list(d) == ['header', 'name', 'position', 'velocity', 'effort']
            assert d['name'] == ['slider', 'hinge'] and len(d['position']) == len(d['velocity']) == 2
        stamps = [d['header']['stamp']['sec'] + d['header']['stamp']['nanosec'] * 1e-9 for d in docs]
        assert stamps == sorted(stamps) and len(set(stamps)) == 3

    def test_echo_once_on_missing_topic_fails(self):
        result = run(cli('echo', '/no_such_topic', '--once', '--wait', 1.0), timeout=30.0)
        assert result.returncode == 1
        assert 'no publisher on /no_such_topic' in result.stderr
        # --timeout bounds the wait for a publisher too: 1 s, not the default --wait of 10 s (said, not timed:
        # a timing bound failed at a high load, the start of a Python process with rclpy taking seconds)
        result = run(cli('echo', '/no_such_topic', '--once', '--timeout', 1.0), timeout=30.0)
        assert result.returncode == 1 and 'no publisher on /no_such_topic after 1 s' in result.stderr

    @pytest.mark.parametrize('sig, code', [(signal.SIGINT, 0), (signal.SIGTERM, 128 + signal.SIGTERM)])
    def test_echo_stops_cleanly_on_a_signal(self, sig, code):
        echo = Process(cli('echo', '/joint_states'))
        echo.wait_for_output('---', timeout=30.0)
        echo.proc.send_signal(sig)
        assert echo.wait(10.0) == code and 'Traceback' not in echo.output, echo.output

    def test_echo_says_how_many_messages_came_within_its_timeout(self):
        result = run(cli('echo', '/joint_states', '--count', 100000, '--timeout', 2.0), timeout=30.0)
        assert result.returncode == 1 and re.search(r'\d+ of 100000 messages on /joint_states within --timeout 2 '
                                                     r's', result.stderr), result.stderr

    @pytest.mark.parametrize('args, problem', [(['echo', '/x', '--count', '-1'], 'argument --count: must be >= 0'),
                                               (['echo', '/x', '--wait', '-5'], 'argument --wait: must be a finite'),
                                               (['echo', '/x', '--timeout', 'nan'], 'argument --timeout: must be'),
                                               (['topics', '--wait', 'abc'], "argument --wait: not a number: 'abc'"),
                                               (['plan', '--service', '--wait', '-1'], 'argument --wait: must be'),
                                               *[(['plan', '--service', '--timeout', v], f'--timeout: {POSITIVE}{v}')
                                                 for v in ('0', '-1', 'inf')],
                                               (['plan', '--timeout', 'abc'], "argument --timeout: not a number")])
    def test_a_number_out_of_range_is_refused(self, args, problem, capsys):
        with pytest.raises(SystemExit) as exit:   # (argparse's refusal, before anything runs)
            parser().parse_args(args)
        assert exit.value.code == 2 and problem in capsys.readouterr().err

    def test_topics_lists_names_and_types(self):
        result = run(cli('topics', '--wait', 5.0), timeout=30.0)
        assert result.returncode == 0, result.stderr
        lines = result.stdout.splitlines()
        for expected in ('/joint_states [sensor_msgs/msg/JointState]', '/clock [rosgraph_msgs/msg/Clock]',
                         '/effort_controller/commands [std_msgs/msg/Float64MultiArray]'):
            assert expected in lines, result.stdout


def test_launch_runs_for_duration_and_exits_cleanly(ros, spawn, tmp_path):
    p = spawn(cli('launch', '--robot', 'cartpole', '--duration', 4), cwd=tmp_path)
    ros.messages(JointState, '/joint_states', 10, timeout=20.0)
    p.track_children()
    assert p.wait(timeout=40.0) == 0, p.output
    assert '[sim_node] ' in p.output and '[planner_node] ' in p.output
    # nothing printed at exit: the planner's queued executor callbacks finish first (runner._drain)
    assert 'never retrieved' not in p.output and 'Traceback' not in p.output, p.output


def launched_nodes(p, quiet=2.0, timeout=30.0) -> dict:
    """{pid: executable name} of a launcher's children, once no new one has appeared for ``quiet`` s."""
    seen, changed, deadline = set(), time.monotonic(), time.monotonic() + timeout
    while time.monotonic() - changed < quiet and time.monotonic() < deadline:
        now = set(p.track_children())
        if now - seen:
            seen, changed = seen | now, time.monotonic()
        time.sleep(0.1)
    argv = {pid: Path(f'/proc/{pid}/cmdline').read_bytes().split(b'\0') for pid in seen if alive(pid)}
    return {pid: Path(a[1].decode()).name for pid, a in argv.items() if len(a) > 1}


@pytest.mark.parametrize('sig, code', [(signal.SIGINT, 0), (signal.SIGTERM, 128 + signal.SIGTERM)])
def test_a_plan_stops_cleanly_on_a_signal_during_its_solve(sig, code):
    """Ctrl-C (or SIGTERM) while ipopt iterates in-process: the KeyboardInterrupt raised in its iteration
    callback comes back from CasADi inside a SystemError; the command still ends with 0 (143), no traceback."""
    plan = Process(cli('plan', '--method', 'radau', '--knots', 400, '--horizon', 5, '--progress', 0))
    plan.wait_for_output(r'iteration \d+:', timeout=60.0)
    plan.proc.send_signal(sig)
    assert plan.wait(20.0) == code and 'Traceback' not in plan.output, plan.output


def test_sigint_stops_launch_and_all_its_nodes(ros, spawn, tmp_path):
    p = spawn(cli('launch', '--robot', 'cartpole'), cwd=tmp_path)
    p.wait_for_output(r'\[sim_node\] ', timeout=20.0)
    ros.messages(JointState, '/joint_states', 10, timeout=20.0)
    nodes = launched_nodes(p)
    assert 'sim_node' in nodes.values() and set(nodes.values()) <= SCRIPTS, nodes
    assert p.interrupt(timeout=30.0) == 0, p.output
    assert not [pid for pid in nodes if alive(pid)]
    assert 'Traceback' not in p.output, p.output


STOPPED_SLOWLY = """import signal, sys, time
log, name = sys.argv[1:]
def note(what):
    with open(log, 'a') as f:
        f.write(f'{name} {what}\\n')
def stop(*_):
    note('signalled')
    time.sleep(0.3)
    note('ended')
    sys.exit(0)
signal.signal(signal.SIGINT, stop)
note('up')
while True:
    time.sleep(1)
"""


def test_the_launcher_stops_its_nodes_one_at_a_time_the_controller_first(tmp_path):
    """processes.stop_all: each process gets its SIGINT only once the one before has ended, in STOP_ORDER
    (a name not in it between the controller and the simulator), whatever the start order. All at once, a
    node's DDS participant could be deleted while the others' endpoints went, where Fast DDS 2.14 can spin
    for ever. (Processes that take 0.3 s to stop, each writing to one log.)"""
    log = tmp_path / 'log'
    names = ['sim_node', 'planner_node', 'other', 'nmpc_node']
    procs = [processes.NodeProcess(n, [sys.executable, '-c', STOPPED_SLOWLY, str(log), n]) for n in names]
    try:
        deadline = time.monotonic() + 30.0
        while (not log.exists() or log.read_text().count(' up') < len(names)) and time.monotonic() < deadline:
            time.sleep(0.05)
        codes = processes.stop_all(procs)
    finally:
        for p in procs:
            p.proc.kill()
    assert codes == {n: 0 for n in names}, codes
    order = [line for line in log.read_text().splitlines() if not line.endswith(' up')]
    assert order == [f'{n} {what}' for n in ('nmpc_node', 'planner_node', 'other', 'sim_node')
                     for what in ('signalled', 'ended')], order


@pytest.mark.parametrize('node', ['sim_node', 'nmpc_node', 'planner_node'])
def test_ctrl_c_while_a_node_starts_ends_it_quietly(spawn, node):
    """SIGINT while the node still imports its modules (before its runner handles signals): exit code 0 and
    no KeyboardInterrupt traceback."""
    p = spawn(node_argv(node, CARTPOLE_YAML))
    time.sleep(0.3)   # the interpreter is up, the imports (seconds) are not done
    assert p.interrupt(timeout=20.0) == 0, p.output
    assert 'Traceback' not in p.output, p.output


def test_launch_fails_when_a_node_dies(spawn, tmp_path):
    """A node that refuses to start (here: initial positions that do not fit the model, which only the
    simulator can tell) ends the launch with its reason and the exit code, at once."""
    p = spawn(cli('launch', '--robot', 'cartpole', '--set', 'sim_node.initial_qpos=[0.0, 0.0, 1.0]',
                  '--duration', 60), cwd=tmp_path)
    assert p.wait(timeout=45.0) != 0, p.output
    assert '[sim_node] [FATAL]' in p.output and 'initial_qpos' in p.output, p.output
    assert 'sim_node exited with code 2 before publishing /joint_states' in p.output, p.output


@pytest.mark.parametrize('args, words', [
    (['--set', 'sim_node.publish_rate=abc'], "sim_node: invalid parameters: publish_rate: must be a number, got 'abc'"),
    (['--set', 'nmpc_node.setpoint=[1,'], "setpoint: must be a list of numbers, got '[1,'"),   # (not YAML: a traceback)
    (['--set', 'nmpc_node.rate=-1'], 'nmpc_node: invalid parameters: rate: must be > 0'),
    (['--set', 'simnode.publish_rate=50'], 'no node named simnode'),
    (['--set', 'planner_node.solver_options.ipoptt.max_iter=5'], 'solver_options: no section ipoptt'),
    (['--params', '/nonexistent.yaml'], '--params: no such file /nonexistent.yaml'),
    (['--duration', '-1'], '--duration must be >= 0'),
    (['--set', 'nmpc_ros_launch.watch=[elbow]'], "watch: no state named 'elbow'"),
    (['--mode', 'lqr_tree'], 'lqr_tree mode needs tree_file'),
    (['--mode', 'lqr_tree', '--tree', '/nonexistent.npz'], 'tree_file'),
    (['--set', 'nmpc_node.setpoint=[5.0, 3.14159, 0.0, 0.0]'], 'setpoint: outside the state bounds'),
    (['--set', 'nmpc_ros_launch.tolerance=[0.05, 0.1]'], 'tolerance: needs one value > 0 per watched state (1)'),
])
def test_launch_refuses_bad_input_before_starting_anything(tmp_path, args, words):
    """Issue 7.9: every launch input is checked first: a message, exit code 2, no node started."""
    r = run(cli('launch', '--robot', 'cartpole', *args), cwd=tmp_path, timeout=60.0)
    assert r.returncode == 2 and words in r.stderr, r.stderr
    assert '[sim_node]' not in r.stdout and 'Traceback' not in r.stderr


def test_a_node_refusing_its_start_up_ends_the_launch_with_its_exit_code(tmp_path):
    """A check only the node makes (knots against max_knots): the node exits 2, so does the launch."""
    r = run(cli('launch', '--robot', 'cartpole', '--nodes', 'planner', '--set', 'planner_node.knots=1',
                '--duration', 20), cwd=tmp_path, timeout=60.0)
    assert r.returncode == 2 and 'knots: must be within [2, max_knots = 400], got 1' in r.stdout + r.stderr, \
        r.stdout + r.stderr
    assert 'planner_node died with exit code 2' in r.stderr and 'Traceback' not in r.stdout + r.stderr


def test_prepare_builds_the_configured_solver_and_every_other_compiled_one(tmp_path):
    """config/cartpole.yaml: rti_split (configured) and fatrop (jit: true) both, codegen's cflags not a jit;
    a robot whose file has no other jit solver builds its configured one alone."""
    r = run(cli('prepare', '--robot', 'cartpole'), cwd=tmp_path, timeout=600.0)
    ready = [line.split('(')[1].split(')')[0] for line in r.stdout.splitlines() if 'controller ready' in line]
    assert r.returncode == 0 and ready == ['rti_split', 'fatrop'], r.stdout + r.stderr
    assert 'qpOASES' not in r.stdout and 'WARNING' not in r.stderr, r.stdout + r.stderr
    r = run(cli('prepare', '--robot', 'pendulum'), cwd=tmp_path, timeout=600.0)
    assert r.returncode == 0 and r.stdout.count('controller ready') == 1 and '(ipopt)' in r.stdout, r.stdout


def test_launch_unknown_robot_says_which_exist(tmp_path):
    result = run(cli('launch', '--robot', 'nosuchrobot'), cwd=tmp_path)
    assert result.returncode == 2
    assert "unknown robot 'nosuchrobot'" in result.stderr and 'cartpole' in result.stderr.split('known robots:')[1]


def test_launch_file_compiles_and_is_installed(tmp_path):
    py_compile.compile(str(LAUNCH_FILE), doraise=True, cfile=str(tmp_path / 'launch.pyc'))
    installed = Path(sys.prefix) / 'share' / 'nmpc_ros' / 'launch' / LAUNCH_FILE.name
    assert installed.is_file() and filecmp.cmp(installed, LAUNCH_FILE, shallow=False)


def test_the_cli_reads_the_config_folder_it_is_given(tmp_path):
    """Issue 7.11: edits to a config folder take effect at once (make sets NMPC_ROS_CONFIG to the
    checkout's config/; here a copy with other knots)."""
    folder = tmp_path / 'config'
    shutil.copytree(REPO / 'config', folder)
    path = folder / 'cartpole.yaml'
    path.write_text(path.read_text().replace('    knots: 50\n', '    knots: 20\n'))
    out = tmp_path / 'plan.json'
    env = dict(os.environ, NMPC_ROS_CONFIG=str(folder))
    r = run(cli('plan', '--robot', 'cartpole', '--json', out), env=env, timeout=120.0)
    assert r.returncode == 0, r.stderr
    assert len(json.loads(out.read_text())['t']) == 21


@pytest.mark.parametrize('option', ['--json', '--plot'])
def test_plan_refuses_an_output_in_no_folder_before_it_solves(tmp_path, option):
    r = run(cli('plan', '--robot', 'cartpole', option, tmp_path / 'nosuch' / 'out'), timeout=60.0)
    assert r.returncode == 1 and f'invalid option: {option}: no folder {tmp_path / "nosuch"}' in r.stderr, r.stderr
    assert 'cost' not in r.stdout, r.stdout


def test_video_is_refused_before_anything_starts_when_rendering_cannot_work(tmp_path):
    """Issue 7.8: a renderer that cannot start (here: GLFW without a display) is found before the run."""
    env = {k: v for k, v in os.environ.items() if k != 'DISPLAY'}
    env['MUJOCO_GL'] = 'glfw'
    r = run(cli('launch', '--robot', 'cartpole', '--duration', 5, '--video', tmp_path / 'x.gif'), env=env,
            cwd=tmp_path, timeout=60.0)
    assert r.returncode == 2 and 'off-screen rendering does not work here' in r.stderr, r.stderr
    assert '[sim_node]' not in r.stdout and 'Traceback' not in r.stderr


@pytest.mark.parametrize('args, problem', [
    (['launch', '--duration', 1, '--out', 'afile'], "--out: 'afile' is a file; it needs a folder"),
    (['launch', '--duration', 1, '--bag', 'afile/sub'], '--bag: cannot make afile/sub: '),
    (['launch', '--duration', 1, '--summary', 'nodir/s.json'], '--summary: no folder '),
    (['codegen', '--out', 'afile'], "--out: 'afile' is a file"),
    (['roa', '--robot', 'pendulum', '--plot', 'nodir/r.png'], '--plot: no folder '),
    (['lqr-tree', '--robot', 'pendulum', '--out', 'nodir/t.npz'], '--out: no folder '),
    (['launch', '--duration', 2, '--push', '5:10'], '--push 5:10: needs a time in [0, 2) s of sim time after the '
     'first command (--duration 2 s at real_time_factor 1)'),  # never
    (['launch', '--duration', 6, '--push', '4:10', '--set', 'sim_node.real_time_factor=0.5'],
     '--push 4:10: needs a time in [0, 3) s of sim time'),  # (sim time, at half the wall time's pace)
    (['launch', '--push=-1:5'], '--push -1:5: needs a time >= 0 s'),
    (['launch', '--nodes', 'planner', '--push', '1:5'], '--push: pushes the simulated robot'),
])
def test_what_cannot_take_effect_is_refused_before_any_work(tmp_path, args, problem):
    """An output path that cannot be written, a push that would never happen."""
    (tmp_path / 'afile').write_text('')
    r = run(cli(*args), cwd=tmp_path, timeout=60.0)
    assert r.returncode == 2 and problem in r.stderr, r.stderr
    assert '[sim_node]' not in r.stdout + r.stderr and 'Traceback' not in r.stderr, r.stdout + r.stderr


def test_output_paths_are_checked_as_they_will_be_written(tmp_path):
    (tmp_path / 'afile').write_text('')
    output_file('--json', tmp_path / 'x.json')
    output_file('--summary', tmp_path / 'out' / 's.json', made=[tmp_path / 'out'])   # the run makes --out first
    output_folder('--bag', tmp_path / 'new' / 'bag', new=True)                      # (parents are made)
    for check, path, problem in [(output_file, '', 'needs a file name'), (output_file, tmp_path, '(a folder)'),
                                 (output_folder, '', 'is empty'), (output_folder, tmp_path / 'afile' / 'x', 'is a file')]:
        with pytest.raises(ValueError, match=re.escape(problem)):
            check('--x', path)
    with pytest.raises(ValueError, match='exists already; it needs a new folder'):
        output_folder('--bag', tmp_path, new=True)


def test_the_recorder_keeps_the_setpoints_its_controller_took():
    """Of /parameter_events, the recorder keeps changes of its own controller's setpoint (by full name), at the
    latest state's sim time, while it records; not another robot's, another node's, a declaration or a weight."""
    def event(node, name, new=False, **value):
        changed = Parameter(name=name, value=ParameterValue(**value))
        return ParameterEvent(node=node, **{'new_parameters' if new else 'changed_parameters': [changed]})
    floats = dict(type=ParameterType.PARAMETER_DOUBLE_ARRAY, double_array_value=[0.5, 3.1, 0.0, 0.0])
    me = type('Me', (), {'recording': True, 'controller': '/robot1/nmpc_node', 'setpoints': [],
                         'sim_time': lambda self: 2.5})()
    for msg in (event('/robot1/nmpc_node', 'setpoint', **floats), event('/robot2/nmpc_node', 'setpoint', **floats),
                event('/robot1/planner_node', 'setpoint', **floats), event('/robot1/nmpc_node', 'setpoint', True, **floats),
                event('/robot1/nmpc_node', 'Q', **floats),
                event('/robot1/nmpc_node', 'setpoint', type=ParameterType.PARAMETER_INTEGER_ARRAY,
                      integer_array_value=[1, 3, 0, 0])):   # (ros2 param set with whole numbers)
        Recorder.on_parameter_event(me, msg)
    assert [t for t, _ in me.setpoints] == [2.5, 2.5]
    assert me.setpoints[0][1].tolist() == [0.5, 3.1, 0.0, 0.0] and me.setpoints[1][1].tolist() == [1.0, 3.0, 0.0, 0.0]
    me.recording = False
    Recorder.on_parameter_event(me, event('/robot1/nmpc_node', 'setpoint', **floats))
    assert len(me.setpoints) == 2
