"""The MuJoCo simulator: ``sim`` (no ROS) steps the model, ``node`` puts it on ROS 2 topics."""
