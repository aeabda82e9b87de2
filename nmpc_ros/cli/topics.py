"""``nmpc-ros topics``: the topics on the graph with their types (like ``ros2 topic list -t``)."""
import rclpy

from .graph import cli_node, spin_for


def run(args) -> int:
    rclpy.init()
    node = cli_node('topics')
    try:
        spin_for(node, args.wait)
        for name, types in sorted(node.get_topic_names_and_types()):
            print(f'{name} [{", ".join(types)}]')
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0
