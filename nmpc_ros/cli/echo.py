"""``nmpc-ros echo TOPIC``: print messages of any type as YAML (like ``ros2 topic echo``)."""
import sys
import time

import yaml

from .graph import cli_session, matching_qos, message_class, spin_for, to_plain, topic_type


def format_message(msg) -> str:
    """A message as block-style YAML, fields in definition order."""
    return yaml.safe_dump(to_plain(msg), sort_keys=False, default_flow_style=False).rstrip()


def run(args) -> int:
    limit = 1 if args.once else args.count
    with cli_session('echo') as node:   # (Ctrl-C: a KeyboardInterrupt, main's)
        return _echo(node, args, limit)


def _echo(node, args, limit: int) -> int:
    timeout = args.timeout or float('inf')   # (0: never)
    end, wait = time.monotonic() + timeout, min(args.wait, timeout)
    type_name = topic_type(node, args.topic, wait)
    if type_name is None:
        print(f'no publisher on {args.topic} after {wait:g} s', file=sys.stderr)
        return 1
    received = []

    def on_message(msg):
        if limit and len(received) >= limit:
            return
        received.append(msg)
        print(format_message(msg) + '\n---', flush=True)

    node.create_subscription(message_class(type_name), args.topic, on_message, matching_qos(node, args.topic))
    spin_for(node, end - time.monotonic(), lambda: bool(limit) and len(received) >= limit)
    if limit and len(received) < limit:
        print(f'{len(received)} of {limit} messages on {args.topic} within --timeout {args.timeout:g} s',
              file=sys.stderr)
        return 1
    return 0
