"""``nmpc-ros launch --bag DIR``: every topic of the run as a rosbag2 bag, MCAP storage.

The layout ``ros2 bag record -a -s mcap`` (Jazzy) writes: ``DIR/DIR_0.mcap`` (profile ``ros2``; per type a
``ros2msg`` schema holding the .msg definition with its dependencies; per topic a ``cdr`` channel with the
publishers' QoS and type hash) and ``DIR/metadata.yaml`` (bag format version 9), so ``ros2 bag info/play``,
Foxglove and PlotJuggler open it. Topics are found while the run goes on (every 0.1 s) and subscribed as
raw CDR with a QoS that hears their publishers (latched ones included); log time = arrival (wall clock).
Hidden topics (a name part starting with ``_``, e.g. an action's ``_action/feedback``) are left out, as
``ros2 bag record -a`` leaves them out; a topic whose type has no .msg definition installed is left out
with a warning.
"""
import contextlib
import re
import sys
import threading
import time
from pathlib import Path

import rclpy
import yaml
from ament_index_python.packages import get_package_share_directory
from mcap.writer import Writer
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from .graph import cli_node, matching_qos, message_class

PRIMITIVES = {'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16', 'int32',
              'uint32', 'int64', 'uint64', 'string', 'wstring'}
FIELD_TYPE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+')  # 'pkg/Type' in 'pkg/Type[] name'
SEPARATOR = '=' * 80


def message_definition(type_name: str) -> str:
    """The ros2msg text of ``type_name`` ('pkg/msg/Name'), as rosbag2 stores it: the .msg file, then each
    message type it uses (recursively, once each), after a separator line and ``MSG: pkg/Name``."""
    seen = set()

    def text(package: str, name: str) -> str:
        source = (Path(get_package_share_directory(package)) / 'msg' / f'{name}.msg').read_text()
        out = source
        for dep in sorted({t if '/' in t else f'{package}/{t}' for t in FIELD_TYPE.findall(source)
                           if t not in PRIMITIVES}):
            if dep not in seen:
                seen.add(dep)
                dep_package, dep_name = dep.split('/')[0], dep.split('/')[-1]
                out += f'\n{SEPARATOR}\nMSG: {dep}\n' + text(dep_package, dep_name)
        return out

    package, _, name = type_name.split('/')
    return text(package, name)


def qos_yaml(profile: QoSProfile) -> dict:
    """One offered QoS profile as rosbag2 writes it (metadata version 9)."""
    def duration(d):
        ns = d.nanoseconds
        return {'sec': ns // 10**9, 'nsec': ns % 10**9}
    return {'history': HistoryPolicy(profile.history).name.lower(), 'depth': profile.depth,
            'reliability': ReliabilityPolicy(profile.reliability).name.lower(),
            'durability': DurabilityPolicy(profile.durability).name.lower(),
            'deadline': duration(profile.deadline), 'lifespan': duration(profile.lifespan),
            'liveliness': LivelinessPolicy(profile.liveliness).name.lower(),
            'liveliness_lease_duration': duration(profile.liveliness_lease_duration),
            'avoid_ros_namespace_conventions': bool(profile.avoid_ros_namespace_conventions)}


class BagRecorder:
    """Records every topic with a publisher into the new folder ``folder`` until close()."""

    def __init__(self, folder):
        self.folder = Path(folder)
        if self.folder.exists():
            raise ValueError(f'--bag: {self.folder} exists (ros2 bag refuses that too): choose a new folder')
        self.folder.mkdir(parents=True)
        self.file = self.folder / f'{self.folder.name}_0.mcap'
        self.stream = open(self.file, 'wb')
        self.writer = Writer(self.stream)
        self.writer.start(profile='ros2', library='nmpc_ros')
        self.schemas, self.topics = {}, {}   # type -> schema id; topic -> {channel, type, qos, hash, count}
        self.skipped = set()                 # topics left out (hidden, or no definition)
        self.first = self.last = None        # log times [ns]
        self.context = rclpy.Context()
        rclpy.init(context=self.context, signal_handler_options=SignalHandlerOptions.NO)  # the launcher owns Ctrl-C
        self.node = cli_node('bag', context=self.context)
        self.node.create_timer(0.1, self.discover)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    def discover(self):
        """Subscribe to every topic that has a publisher and is not recorded yet."""
        for topic, types in self.node.get_topic_names_and_types():
            if topic in self.topics or topic in self.skipped:
                continue
            if any(part.startswith('_') for part in topic.split('/')):
                self.skipped.add(topic)
                continue
            infos = self.node.get_publishers_info_by_topic(topic)
            if not infos:
                continue
            type_name = types[0]
            try:
                cls = message_class(type_name)
                if type_name not in self.schemas:
                    self.schemas[type_name] = self.writer.register_schema(
                        type_name, 'ros2msg', message_definition(type_name).encode())
            except (ImportError, AttributeError, ValueError, KeyError, OSError) as e:  # KeyError: ament_index
                print(f'[launch] bag: not recording {topic}: no definition of {type_name} ({e})', file=sys.stderr)
                self.skipped.add(topic)
                continue
            offered = [qos_yaml(i.qos_profile) for i in infos]
            type_hash = str(infos[0].topic_type_hash)
            channel = self.writer.register_channel(topic, 'cdr', self.schemas[type_name], metadata={
                'offered_qos_profiles': yaml.safe_dump(offered, sort_keys=False), 'topic_type_hash': type_hash})
            self.topics[topic] = {'type': type_name, 'qos': offered, 'hash': type_hash, 'count': 0,
                                  'channel': channel}
            qos = matching_qos(self.node, topic)
            qos.depth = 100
            self.node.create_subscription(cls, topic, lambda data, t=topic: self.write(t, data), qos, raw=True)

    def write(self, topic: str, data: bytes):
        now = time.time_ns()
        entry = self.topics[topic]
        self.writer.add_message(entry['channel'], log_time=now, data=data, publish_time=now,
                                sequence=entry['count'])
        entry['count'] += 1
        self.first = self.first or now
        self.last = now

    def metadata(self) -> dict:
        """metadata.yaml's content, as rosbag2 (Jazzy) writes it."""
        start, duration = self.first or 0, (self.last - self.first) if self.first else 0
        count = sum(e['count'] for e in self.topics.values())
        topics = [{'topic_metadata': {'name': name, 'type': e['type'], 'serialization_format': 'cdr',
                                      'offered_qos_profiles': e['qos'], 'type_description_hash': e['hash']},
                   'message_count': e['count']} for name, e in sorted(self.topics.items())]
        return {'rosbag2_bagfile_information': {
            'version': 9, 'storage_identifier': 'mcap',
            'duration': {'nanoseconds': duration}, 'starting_time': {'nanoseconds_since_epoch': start},
            'message_count': count, 'topics_with_message_count': topics,
            'compression_format': '', 'compression_mode': '', 'relative_file_paths': [self.file.name],
            'files': [{'path': self.file.name, 'starting_time': {'nanoseconds_since_epoch': start},
                       'duration': {'nanoseconds': duration}, 'message_count': count}],
            'custom_data': {}, 'ros_distro': 'jazzy'}}

    def close(self) -> dict:
        """Stop recording, finish the MCAP file and write metadata.yaml; returns {topic: message count}."""
        self.executor.shutdown()
        self.thread.join(timeout=2.0)
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)
        text = yaml.safe_dump(self.metadata(), sort_keys=False)
        self.writer.add_metadata('rosbag2', {'serialized_metadata': text})  # as rosbag2's MCAP storage does
        self.writer.finish()
        self.stream.close()
        (self.folder / 'metadata.yaml').write_text(text)
        return {name: e['count'] for name, e in sorted(self.topics.items())}


@contextlib.contextmanager
def recording(folder):
    """A BagRecorder into ``folder`` for the with-block (nothing if ``folder`` is None); says what it wrote."""
    if folder is None:
        yield None
        return
    recorder = BagRecorder(folder)
    try:
        yield recorder
    finally:
        counts = recorder.close()
        print(f'[launch] bag {folder}: {sum(counts.values())} messages on {len(counts)} topics')
