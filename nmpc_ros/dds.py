"""The DDS transports nmpc_ros runs with: loopback only by default (UDP on 127.0.0.1; shared memory is loaded, but
the nodes announce UDP locators only, see the profile).

The profile is config/dds/loopback.xml. Fast DDS 2.14 (the rmw of the ROS wheels) reads it from
``FASTRTPS_DEFAULT_PROFILES_FILE`` when a process creates its participant (rclpy.init), so ``apply`` runs
before that: in every node's main, in ``nmpc-ros``, and the Makefile sets the same. The user's choice wins:
a ``FASTRTPS_DEFAULT_PROFILES_FILE`` of their own (empty: Fast DDS's builtin transports), or a discovery
range that asks for the network (``ROS_AUTOMATIC_DISCOVERY_RANGE`` SUBNET or SYSTEM_DEFAULT) or none (OFF).
"""
import sys

from .config import config_dir

PROFILE_ENV = 'FASTRTPS_DEFAULT_PROFILES_FILE'   # Fast DDS 2.x's name (3.x reads FASTDDS_DEFAULT_PROFILES_FILE)
RANGE_ENV = 'ROS_AUTOMATIC_DISCOVERY_RANGE'
LOOPBACK_RANGES = ('', 'LOCALHOST')              # unset, or localhost: the profile applies


def apply(env) -> None:
    """Point ``env`` (os.environ, or a child's copy) at the loopback profile unless the user chose otherwise.

    With the profile the discovery range becomes SYSTEM_DEFAULT: for LOCALHOST the rmw adds a UDP
    transport of its own, bound to every interface, beside the profile's.
    """
    if PROFILE_ENV in env or env.get(RANGE_ENV, '') not in LOOPBACK_RANGES:
        return
    try:
        profile = config_dir() / 'dds' / 'loopback.xml'
    except FileNotFoundError as e:
        profile = e
    if not getattr(profile, 'is_file', lambda: False)():
        print(f'[WARN] no loopback DDS profile ({profile}): Fast DDS binds every interface', file=sys.stderr)
        return
    env[PROFILE_ENV] = str(profile)
    env[RANGE_ENV] = 'SYSTEM_DEFAULT'
