"""Message conversions (nmpc_ros/nodes/messages.py): a JointTrajectory rewritten in place is the one built
afresh, also through serialization, and reads back as the arrays written."""
import numpy as np
from rclpy.serialization import deserialize_message, serialize_message
from trajectory_msgs.msg import JointTrajectory

from nmpc_ros.nodes.messages import TrajectoryWriter, time_msg, trajectory_arrays, trajectory_msg, writer_for

JOINTS = ['slider', 'hinge']


def test_a_rewritten_trajectory_serializes_as_one_built_afresh():
    rng = np.random.default_rng(0)
    writer = TrajectoryWriter(JOINTS, 41, True, 1)
    for k in range(3):   # the same horizon times each step, then other ones
        t = 0.05 * np.arange(41) * (1 if k < 2 else 2)
        x, u = rng.normal(size=(41, 4)), rng.normal(size=(41, 1))
        msg = writer.write(t, x, u, stamp=time_msg(1.5 + k))
        fresh = trajectory_msg(JOINTS, t, x, u, stamp=time_msg(1.5 + k))
        assert msg == fresh and deserialize_message(serialize_message(msg), JointTrajectory) == fresh
        back = trajectory_arrays(msg)
        assert np.array_equal(back[1], x) and np.array_equal(back[2], u) and np.allclose(back[0], t, atol=1e-9)


def test_writer_for_keeps_a_writer_of_the_same_sizes_and_replaces_one_of_others():
    rng = np.random.default_rng(1)
    writer = None
    for points, nx, nu, kept in ((11, 4, 1, False), (11, 4, 1, True), (21, 4, 1, False), (21, 2, 1, False),
                                 (21, 2, 2, False), (21, 2, 2, True)):
        t, x, u = np.linspace(0.0, 1.0, points), rng.normal(size=(points, nx)), rng.normal(size=(points, nu))
        previous, writer = writer, writer_for(writer, JOINTS, t, x, u)
        assert (writer is previous) == kept
        assert writer.write(t, x, u) == trajectory_msg(JOINTS, t, x, u)


def test_a_trajectory_without_velocities_reads_back_positions_only():
    t, x, u = np.array([0.0, 0.5]), np.array([[1.0, 2.0], [3.0, 4.0]]), np.array([[0.1, 0.2], [0.3, 0.4]])
    msg = trajectory_msg(JOINTS, t, x, u)
    assert [len(p.velocities) for p in msg.points] == [0, 0]
    back_t, back_x, back_u = trajectory_arrays(msg)
    assert np.array_equal(back_x, x) and np.array_equal(back_u, u) and np.array_equal(back_t, t)


def test_echo_prints_a_byte_field_as_its_number():
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

    from nmpc_ros.cli.echo import format_message
    msg = DiagnosticArray(status=[DiagnosticStatus(level=DiagnosticStatus.WARN, name='x')])
    assert '- level: 1\n  name: x' in format_message(msg)
