"""The Fast DDS discovery server: discovery without multicast, for networks that drop it.

Every ROS 2 process that has ``ROS_DISCOVERY_SERVER=ADDRESS:PORT`` in its environment discovers the others
through the server at that address instead of by multicast (the ROS 2 way; Fast DDS reads the variable
itself). The ROS wheels ship the server as ``fast-discovery-server`` in the environment's ``bin/``;
:func:`server_command` is how to run it (its libraries are not where its RPATH looks from ``bin/``).
"""

from __future__ import annotations

import ipaddress
import os
import sys
from pathlib import Path

__all__ = ["parse_address", "server_command"]

DEFAULT_PORT = 11811


def parse_address(text: str) -> tuple[str, int]:
    """``"ADDRESS[:PORT]"`` -> (IPv4 address, UDP port), the form ROS_DISCOVERY_SERVER takes for one server.

    Raises:
        ValueError: not an IPv4 address, or a port outside 1..65535.
    """
    host, _, port_text = text.strip().partition(":")
    try:
        address = str(ipaddress.IPv4Address(host))
    except ValueError as exc:
        raise ValueError(f"discovery server {text!r}: {host!r} is not an IPv4 address") from exc
    try:
        port = int(port_text) if port_text else DEFAULT_PORT
    except ValueError as exc:
        raise ValueError(f"discovery server {text!r}: port {port_text!r} is not a number") from exc
    if not 1 <= port <= 65535:
        raise ValueError(f"discovery server {text!r}: port {port} is outside 1..65535")
    return address, port


def server_command(address: str, port: int, prefix: Path | None = None) -> tuple[list[str], dict[str, str]]:
    """(argv, environment additions) that run the discovery server with id 0 listening on
    ``address:port`` (UDP), from the ROS wheels in ``prefix`` (default: this interpreter's environment).

    Raises:
        FileNotFoundError: the wheels' ``fast-discovery-server`` is not there.
    """
    root = Path(prefix or sys.prefix)
    exe = root / "bin" / "fast-discovery-server"
    if not exe.is_file():
        raise FileNotFoundError(f"no Fast DDS discovery server at {exe} (it comes with the ROS wheels)")
    libs = [root / "lib", *sorted(root.glob("lib/python3*/site-packages/ros_fastrtps.libs"))]
    path = os.pathsep.join([str(p) for p in libs] + [p for p in [os.environ.get("LD_LIBRARY_PATH")] if p])
    return [str(exe), "-i", "0", "-l", address, "-p", str(port)], {"LD_LIBRARY_PATH": path}
