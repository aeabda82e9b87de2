"""``nmpc-ros launch --bag DIR`` writes a rosbag2 MCAP bag that independent readers open: rosbags (the
rosbag2 folder: metadata.yaml + MCAP, CDR decoding with its own Jazzy type store) and mcap-ros2-support
(Foxglove's decoder, driven by the ros2msg schemas in the file). About 15 s.
"""
from collections import Counter

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore

from rosproc import cli, run

EXPECTED = {'/joint_states': 'sensor_msgs/msg/JointState', '/clock': 'rosgraph_msgs/msg/Clock',
            '/effort_controller/commands': 'std_msgs/msg/Float64MultiArray',
            '/diagnostics': 'diagnostic_msgs/msg/DiagnosticArray',
            '/nmpc_node/predicted_trajectory': 'trajectory_msgs/msg/JointTrajectory'}


@pytest.mark.slow   # 10-17 s: `make test-slow` (CI runs it)
def test_launch_records_every_topic_to_a_bag_others_can_read(tmp_path):
    folder = tmp_path / 'run'
    r = run(cli('launch', '--duration', '5', '--bag', folder, '--out', tmp_path), timeout=120.0)
    assert r.returncode == 0, r.stdout + r.stderr
    assert sorted(p.name for p in folder.iterdir()) == ['metadata.yaml', 'run_0.mcap']
    info = yaml.safe_load((folder / 'metadata.yaml').read_text())['rosbag2_bagfile_information']

    store = get_typestore(Stores.ROS2_JAZZY)
    with Reader(folder) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        assert {t: types.get(t) for t in EXPECTED} == EXPECTED, types
        assert not [t for t in types if '/_' in t]   # hidden topics (the planner action's) left out, as ros2 bag does
        read = Counter(c.topic for c, _, _ in reader.messages())
        listed = {c.topic: c.msgcount for c in reader.connections}
        states = [store.deserialize_cdr(raw, c.msgtype) for c, _, raw in reader.messages()
                  if c.topic == '/joint_states']
    assert read == Counter({t: n for t, n in listed.items() if n}), (read, listed)
    assert info['message_count'] == sum(read.values()) and info['storage_identifier'] == 'mcap'
    assert f'{sum(read.values())} messages on {len(types)} topics' in r.stdout

    # /joint_states at 100 Hz of sim time, none lost while recorded; the cart-pole's joints.
    assert all(list(s.name) == ['slider', 'hinge'] for s in states)
    stamps = np.array([s.header.stamp.sec + s.header.stamp.nanosec * 1e-9 for s in states])
    assert len(stamps) > 200 and np.all(np.diff(stamps) > 0)
    assert abs(len(stamps) - 1 - (stamps[-1] - stamps[0]) * 100.0) <= 2, (len(stamps), stamps[[0, -1]])

    # Every message decodes with the schema stored in the file, and the counts agree.
    decoded = Counter()
    with open(folder / 'run_0.mcap', 'rb') as f:
        mcap = make_reader(f, decoder_factories=[DecoderFactory()])
        assert mcap.get_header().profile == 'ros2'
        for _, channel, _, message in mcap.iter_decoded_messages():
            decoded[channel.topic] += 1
        stored = {m.name: m.metadata for m in mcap.iter_metadata()}
    assert yaml.safe_load(stored['rosbag2']['serialized_metadata']) == {'rosbag2_bagfile_information': info}
    assert decoded == read
