"""``nmpc-ros echo TOPIC``: print messages of any type as YAML (like ``ros2 topic echo``)."""
import sys

import yaml

from .graph import cli_session, matching_qos, message_class, spin_for, to_plain, topic_type


def format_message(msg) -> str:
    """A message as block-style YAML, fields in definition order."""
    return yaml.safe_dump(to_plain(msg), sort_keys=False, default_flow_style=False).rstrip()


def run(args) -> int:
    limit = 1 if args.once else args.count
    with cli_session('echo') as node:
        try:
            return _echo(node, args, limit)
        except KeyboardInterrupt:
            return 0


def _echo(node, args, limit: int) -> int:
    type_name = topic_type(node, args.topic, args.wait)
    if type_name is None:
        print(f'no publisher on {args.topic} after {args.wait} s', file=sys.stderr)
        return 1
    received = []

    def on_message(msg):
        if limit and len(received) >= limit:
            return
        received.append(msg)
        print(format_message(msg) + '\n---', flush=True)

    node.create_subscription(message_class(type_name), args.topic, on_message, matching_qos(node, args.topic))
    spin_for(node, args.timeout if args.timeout > 0 else float('inf'),
             lambda: bool(limit) and len(received) >= limit)
    return 0 if not limit or len(received) >= limit else 1
