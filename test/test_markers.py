"""nmpc_node's ~/markers: the pole tip's path along the predicted horizon and the plan, placed by MuJoCo's
kinematics, checked against the cart-pole's geometry by hand (tip = (x + l sin θ, 0, -l cos θ), l = 0.5 m)."""
import numpy as np
from sensor_msgs.msg import JointState
from visualization_msgs.msg import Marker, MarkerArray

from nmpc_ros.nodes.markers import Markers
from nmpc_ros.nodes.messages import seconds, time_msg
from rosproc import CARTPOLE_YAML, REPO, node_argv

POLE = 0.5  # m, config/models/cartpole.xml


def tip(x):
    """(M, 3) pole tip positions of cart-pole states x (M, >= 2)."""
    x = np.atleast_2d(x)
    return np.stack([x[:, 0] + POLE * np.sin(x[:, 1]), np.zeros(len(x)), -POLE * np.cos(x[:, 1])], axis=1)


def xyz(points):
    return np.array([[p.x, p.y, p.z] for p in points])


def test_paths_follow_the_pole_tip():
    markers = Markers(REPO / 'config' / 'models' / 'cartpole.xml')
    rng = np.random.default_rng(0)
    predicted = np.column_stack([rng.uniform(-2, 2, 41), rng.uniform(-np.pi, 2 * np.pi, 41), np.zeros((41, 2))])
    plan = np.column_stack([np.linspace(0, 1, 201), np.linspace(0, np.pi, 201), np.zeros((201, 2))])
    msg = markers.msg(time_msg(1.5), predicted, plan)
    by_ns = {m.ns: m for m in msg.markers}
    assert set(by_ns) == {'predicted', 'plan'}
    assert all(m.type == Marker.LINE_STRIP and m.header.frame_id == 'world' and seconds(m.header.stamp) == 1.5
               for m in msg.markers)
    np.testing.assert_allclose(xyz(by_ns['predicted'].points), tip(predicted), atol=1e-12)
    np.testing.assert_allclose(xyz(by_ns['plan'].points), tip(plan), atol=1e-12)
    assert [m.ns for m in markers.msg(time_msg(0.0), predicted).markers] == ['predicted']


def test_nmpc_node_publishes_the_horizon_from_the_current_state(ros, spawn):
    spawn(node_argv('sim_node', CARTPOLE_YAML))
    spawn(node_argv('nmpc_node', CARTPOLE_YAML))
    with ros.record(JointState, '/joint_states') as states:
        # 50 horizons (1 s at 50 Hz): in CI all of the first 10 came from states sent before the
        # recorder's subscription had matched
        msgs = ros.messages(MarkerArray, '/nmpc_node/markers', 50, timeout=30.0)
    recorded = {round(seconds(s.header.stamp), 6): s for _, s in states}   # [s], to the µs: stamps are ns
    # the latest horizon whose state this recorder saw (the first ones may come from states sent before
    # its subscription was matched)
    predicted, state = next((p, recorded[round(seconds(p.header.stamp), 6)]) for m in reversed(msgs)
                            for p in m.markers if p.ns == 'predicted' and round(seconds(p.header.stamp), 6) in recorded)
    assert len(predicted.points) == 41   # horizon_steps + 1
    x = dict(zip(state.name, state.position))
    np.testing.assert_allclose(xyz(predicted.points[:1]), tip([x['slider'], x['hinge']]), atol=1e-9)
