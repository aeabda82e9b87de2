"""``nmpc-ros``: the project's command line for machines without the ``ros2`` CLI."""
