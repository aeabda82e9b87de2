"""``nmpc-ros topics``: the topics on the graph with their types (like ``ros2 topic list -t``)."""
from .graph import cli_session, spin_for


def run(args) -> int:
    with cli_session('topics') as node:
        spin_for(node, args.wait)
        for name, types in sorted(node.get_topic_names_and_types()):
            print(f'{name} [{", ".join(types)}]')
    return 0
