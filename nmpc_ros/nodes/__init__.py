"""The ROS 2 layer: nodes that translate messages to and from numpy and call the core."""
