"""nmpc_node with ``solver: ilqr`` as a real process: the setpoint swing-up through ``nmpc-ros launch``."""
import json

import numpy as np
from std_msgs.msg import Float64MultiArray

from rosproc import Process, cli

COMMANDS = '/effort_controller/commands'


def test_ilqr_closed_loop_swings_up_and_balances(ros, tmp_path, record_property):
    """From hanging rest: |theta - pi| < 0.05 within 5 s of the first command and for >= 3 s after, every
    command finite and within |u| <= 20 N (about 20 s: 12 s of simulation plus start-up)."""
    summary = tmp_path / 'summary.json'
    with ros.record(Float64MultiArray, COMMANDS) as commands:
        launch = Process(cli('launch', '--robot', 'cartpole', '--mode', 'setpoint', '--duration', 12, '--out', tmp_path,
                             '--summary', summary, '--set', 'nmpc_node.solver=ilqr',
                             '--set', 'nmpc_node.min_subscribers=3'))
        ros.spin_until(lambda: launch.proc.poll() is not None, 120.0)
    assert launch.wait(5.0) == 0, launch.output
    s = json.loads(summary.read_text())
    u = np.array([m.data for _, m in commands])
    record_property('figure', f'setpoint, solver ilqr: settled {s["settle_time_s"]} s after the first command, held '
                              f'{s["held_s"]} s, max |u| {np.abs(u).max():.2f} N, solve median '
                              f'{s["solve_time_ms"]["median"]} ms, rate {s["rate_hz"]} Hz')
    assert s['settle_time_s'] is not None and s['settle_time_s'] < 5.0 and s['held_s'] >= 3.0, s
    assert len(u) > 300 and np.all(np.isfinite(u)) and np.max(np.abs(u)) <= 20.0
