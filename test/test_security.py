"""Security posture: every socket of a running node is bound to loopback (config/dds/loopback.xml), also
for a user whose shell has only ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST (as `ros2 run` would start it)."""
import ipaddress
import os
from pathlib import Path

from std_msgs.msg import Float64MultiArray

from rosproc import Process, cli

COMMANDS = '/effort_controller/commands'


def sockets(pid: int) -> list:
    """[(protocol, local address, port)] of the UDP/TCP sockets process ``pid`` holds (from /proc)."""
    inodes = set()
    for fd in Path(f'/proc/{pid}/fd').iterdir():
        try:
            target = os.readlink(fd)
        except FileNotFoundError:
            continue
        if target.startswith('socket:['):
            inodes.add(target[8:-1])
    found = []
    for proto in ('udp', 'udp6', 'tcp', 'tcp6'):
        for line in Path(f'/proc/{pid}/net/{proto}').read_text().splitlines()[1:]:
            fields = line.split()
            if fields[9] not in inodes:
                continue
            address, port = fields[1].split(':')
            raw = bytes.fromhex(address)
            # /proc prints each 32-bit word of the address in host (little-endian) order
            raw = b''.join(raw[i:i + 4][::-1] for i in range(0, len(raw), 4))
            found.append((proto, ipaddress.ip_address(raw), int(port, 16)))
    return found


def test_every_node_socket_is_bound_to_loopback(ros, tmp_path):
    env = {k: v for k, v in os.environ.items() if k != 'FASTRTPS_DEFAULT_PROFILES_FILE'}
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'   # what `make run` used to rely on
    launch = Process(cli('launch', '--robot', 'cartpole', '--out', tmp_path), env=env)
    try:
        ros.messages(Float64MultiArray, COMMANDS, 5, timeout=90.0)  # the nodes found each other and us
        pids = [launch.pid] + launch.track_children()
        assert len(pids) == 4, launch.output   # launcher, sim_node, planner_node, nmpc_node
        for pid in pids:  # a node still starting up (the planner is not needed in setpoint mode) has none yet
            assert ros.spin_until(lambda: any(proto.startswith('udp') for proto, _, _ in sockets(pid)), 60.0), \
                (pid, sockets(pid), launch.output)
            bound = sockets(pid)
            outside = [s for s in bound if not s[1].is_loopback]
            assert not outside, f'pid {pid} bound to non-loopback addresses: {outside}'
    finally:
        launch.stop()
