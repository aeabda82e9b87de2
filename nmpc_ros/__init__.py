"""nmpc_ros: direct methods of optimal control and NMPC (CasADi), with ROS 2 nodes around them.

Layering: models -> ocp -> transcription -> solvers -> control form the core and import no ROS;
``nmpc_ros.nodes`` and ``nmpc_ros.cli`` translate ROS messages and call the core.
"""
