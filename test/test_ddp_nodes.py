"""iLQR/DDP through real processes: planner_node's PlanTrajectory with method ddp against ``nmpc-ros plan``,
and nmpc_node with ``solver: ilqr`` swinging the cart-pole up through ``nmpc-ros launch``."""
import json

import numpy as np
import pytest
from nmpc_interfaces.srv import PlanTrajectory
from std_msgs.msg import Float64MultiArray

from nmpc_ros.nodes.messages import trajectory_arrays
from rosproc import CARTPOLE_YAML, QUERY_RESEND_S, Process, cli, node_argv, run, running

COMMANDS = '/effort_controller/commands'


def test_plan_service_and_cli_give_the_same_ddp_plan(ros, tmp_path):
    out = tmp_path / 'ddp.json'
    assert run(cli('plan', '--robot', 'cartpole', '--method', 'ddp', '--json', out)).returncode == 0
    local = json.loads(out.read_text())
    assert local['success'] and local['method'] == 'ddp'
    with running(node_argv('planner_node', CARTPOLE_YAML)) as p:
        p.wait_for_output('planning for cartpole', timeout=30.0)
        res = ros.call(PlanTrajectory, '/planner_node/plan_trajectory',
                       PlanTrajectory.Request(horizon=2.0, knots=50, method='ddp'), timeout=60.0, resend=QUERY_RESEND_S)
        bad = ros.call(PlanTrajectory, '/planner_node/plan_trajectory',
                       PlanTrajectory.Request(free_final_time=True, knots=50, method='ilqr'), timeout=60.0,
                       resend=QUERY_RESEND_S)
    assert res.success, res.message
    t, x, u = trajectory_arrays(res.trajectory)
    assert np.allclose(x, local['x'], atol=1e-9) and np.allclose(u, local['u'], atol=1e-9)
    assert res.cost == pytest.approx(local['cost'], rel=1e-12) and res.iterations == local['iterations']
    assert not bad.success and 'free_final_time' in bad.message


@pytest.mark.slow   # `make test-slow` (CI runs it)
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
