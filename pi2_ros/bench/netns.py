"""Hosts on one machine: Linux network namespaces on a bridge, for multi-host tests and benchmarks.

A :class:`Network` is a set of named hosts (``learner``, ``exec1``, ...), each a network namespace with one
interface ``eth0`` at 198.18.0.<n>/24 (a benchmarking range, RFC 2544), joined by a bridge in a namespace of
its own (the switch). Nothing is added to the machine's own namespace: no address, no route, no link, so no
packet of a host leaves the network; a host has no default route, only its subnet and a multicast route
(224.0.0.0/4 on ``eth0``, which Fast DDS's discovery needs).

What a test or a benchmark can do to a host's link, in the switch (as a cable pulled or a slow uplink):

- :meth:`Network.link` takes the host's bridge port down or up (a partition, and its end);
- :meth:`Network.rate_limit` limits both directions of the host's link (an HTB class, in the switch for what
  the host receives and in the host for what it sends);
- ``multicast=False`` makes the bridge drop every IPv4 multicast packet (discovery then needs the Fast DDS
  discovery server).

Processes are started inside a host with ``ip netns exec`` (:meth:`Network.start`), with Fast DDS limited to
UDPv4 (processes in different namespaces share /dev/shm, so shared memory would bypass the network) and
the discovery range SUBNET. Names carry the creating process's pid and a random tag, so runs side by side
never clash, and :func:`remove_stale` removes the namespaces of a creator that no longer runs.
Needs root (CAP_NET_ADMIN) and iproute2's ``ip`` and ``tc``; :func:`unavailable` says why not, if not.
"""

from __future__ import annotations

import json
import os
import secrets
import shutil
import subprocess
from collections.abc import Mapping, Sequence
from contextlib import AbstractContextManager
from dataclasses import dataclass
from pathlib import Path

from pi2_ros.processes import NodeProcess

__all__ = ["Host", "Network", "NetworkError", "namespaces", "remove_stale", "ros_environment", "unavailable"]

PREFIX = "pi2net"
SUBNET = "198.18.0"  # RFC 2544 benchmarking range: routed nowhere
MULTICAST = "224.0.0.0/4"
_FULL_RATE = "10gbit"  # an HTB class that never limits a veth here


class NetworkError(RuntimeError):
    """A namespace, link or qdisc could not be made or changed (the command and its error)."""


def _ip(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    return _run(["ip", *args], check)


def _tc(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    return _run(["tc", *args], check)


def _run(argv: list[str], check: bool) -> subprocess.CompletedProcess:
    done = subprocess.run(argv, capture_output=True, text=True, timeout=30)
    if check and done.returncode != 0:
        raise NetworkError(f"{' '.join(argv)}: {done.stderr.strip() or done.stdout.strip()}")
    return done


def unavailable() -> str | None:
    """Why hosts cannot be emulated here (None: they can): needs Linux, root, ``ip`` and ``tc``, and a
    namespace that can actually be made."""
    if not Path("/proc/self/ns/net").exists():
        return "network namespaces need Linux"
    if os.geteuid() != 0:
        return "making network namespaces needs root (CAP_NET_ADMIN)"
    for tool in ("ip", "tc"):
        if shutil.which(tool) is None:
            return f"iproute2's {tool!r} is not installed"
    probe = f"{PREFIX}-{os.getpid()}-probe{secrets.token_hex(3)}"
    try:
        _ip("netns", "add", probe)
    except (NetworkError, OSError, subprocess.TimeoutExpired) as exc:
        return f"cannot make a network namespace: {exc}"
    _ip("netns", "del", probe, check=False)
    return None


def namespaces() -> list[str]:
    """Names of every network namespace on the machine (``ip netns list``)."""
    out = _ip("netns", "list", check=False).stdout
    return [line.split()[0] for line in out.splitlines() if line.strip()]


def remove_stale() -> list[str]:
    """Remove this module's namespaces whose creating process no longer runs (a killed test run's);
    returns their names. Another live run's namespaces are left alone."""
    removed = []
    for name in namespaces():
        parts = name.split("-")
        if len(parts) < 3 or parts[0] != PREFIX or not parts[1].isdigit():
            continue
        if Path(f"/proc/{parts[1]}").exists():
            continue
        _ip("netns", "del", name, check=False)
        removed.append(name)
    return removed


def ros_environment(discovery_server: str | None = None) -> dict[str, str]:
    """The environment a ROS process on an emulated host runs with: UDPv4 only, discovery on the subnet,
    or through the Fast DDS discovery server at ``discovery_server`` ("ADDRESS:PORT")."""
    env = {"FASTDDS_BUILTIN_TRANSPORTS": "UDPv4", "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"}
    if discovery_server:
        env["ROS_DISCOVERY_SERVER"] = discovery_server
    return env


@dataclass(frozen=True)
class Host:
    """One emulated host: its namespace, address, and its port's name on the switch."""

    name: str
    netns: str
    address: str
    port: str


class Network(AbstractContextManager):
    """Hosts as network namespaces on a bridge; made by the constructor, removed by :meth:`close`.

    Args:
        hosts: host names, e.g. ``["learner", "exec1", "exec2"]``; the n-th gets 198.18.0.<n + 1>.
        multicast: False: the bridge drops IPv4 multicast (no discovery without a discovery server).

    Use as a context manager, or call :meth:`close` in a ``finally``: it stops every process started here
    and removes every namespace (which removes the links and qdiscs with them), whatever happened.
    """

    def __init__(self, hosts: Sequence[str], multicast: bool = True) -> None:
        if not hosts or len(set(hosts)) != len(hosts) or len(hosts) > 250:
            raise ValueError(f"hosts must be 1..250 distinct names, got {list(hosts)}")
        remove_stale()
        self.tag = f"{os.getpid()}-{secrets.token_hex(3)}"
        self.multicast = multicast
        self.switch = f"{PREFIX}-{self.tag}-switch"
        self.hosts = {
            name: Host(name, f"{PREFIX}-{self.tag}-h{i}", f"{SUBNET}.{i + 1}", f"p{i}")
            for i, name in enumerate(hosts)
        }
        self.processes: list[NodeProcess] = []
        self._made: list[str] = []
        self._rates: dict[str, str] = {}
        try:
            self._make()
        except BaseException:
            self.close()
            raise

    def _make(self) -> None:
        sw = self.switch
        _ip("netns", "add", sw)
        self._made.append(sw)
        _ip("-n", sw, "link", "add", "br0", "type", "bridge")
        _ip("-n", sw, "link", "set", "br0", "up")
        for host in self.hosts.values():
            _ip("netns", "add", host.netns)
            self._made.append(host.netns)
            # both ends are made in the switch's namespace and one is moved: the machine's own namespace
            # never holds either
            _ip("-n", sw, "link", "add", host.port, "type", "veth", "peer", "name", "eth0",
                "netns", host.netns)
            _ip("-n", sw, "link", "set", host.port, "master", "br0")
            _ip("-n", sw, "link", "set", host.port, "up")
            _ip("-n", host.netns, "link", "set", "lo", "up")
            _ip("-n", host.netns, "addr", "add", f"{host.address}/24", "dev", "eth0")
            _ip("-n", host.netns, "link", "set", "eth0", "up")
            _ip("-n", host.netns, "route", "add", MULTICAST, "dev", "eth0")
            if not self.multicast:
                self._shape(sw, host.port, _FULL_RATE)

    def _shape(self, netns: str, dev: str, rate: str) -> None:
        """One HTB root on ``dev``: everything in class 1:10 at ``rate``; on the switch without multicast,
        IPv4 multicast goes to class 1:4, whose queue holds nothing (every packet dropped)."""
        _tc("-n", netns, "qdisc", "del", "dev", dev, "root", check=False)
        _tc("-n", netns, "qdisc", "add", "dev", dev, "root", "handle", "1:", "htb", "default", "10")
        _tc("-n", netns, "class", "add", "dev", dev, "parent", "1:", "classid", "1:10", "htb", "rate", rate,
            "quantum", "1514")
        if netns == self.switch and not self.multicast:
            _tc("-n", netns, "class", "add", "dev", dev, "parent", "1:", "classid", "1:4", "htb",
                "rate", _FULL_RATE, "quantum", "1514")
            _tc("-n", netns, "qdisc", "add", "dev", dev, "parent", "1:4", "handle", "40:", "pfifo",
                "limit", "0")
            _tc("-n", netns, "filter", "add", "dev", dev, "parent", "1:", "protocol", "ip", "u32",
                "match", "ip", "dst", MULTICAST, "flowid", "1:4")

    # --- what a test does to a host's link -------------------------------------------------------------

    def link(self, host: str, up: bool) -> None:
        """Take ``host``'s port on the bridge down (a partition: nothing passes either way) or up again."""
        _ip("-n", self.switch, "link", "set", self.hosts[host].port, "up" if up else "down")

    def rate_limit(self, host: str, rate: str | None) -> None:
        """Limit ``host``'s link to ``rate`` (tc units, e.g. "10mbit", "1mbit") each way; None: no limit."""
        h = self.hosts[host]
        self._shape(self.switch, h.port, rate or _FULL_RATE)
        if rate is None:
            _tc("-n", h.netns, "qdisc", "del", "dev", "eth0", "root", check=False)
            self._rates.pop(host, None)
        else:
            self._shape(h.netns, "eth0", rate)
            self._rates[host] = rate
        if rate is None and self.multicast:
            _tc("-n", self.switch, "qdisc", "del", "dev", h.port, "root", check=False)

    def multicast_dropped(self) -> int:
        """Packets the bridge has dropped as multicast so far (0 with ``multicast=True``)."""
        if self.multicast:
            return 0
        total = 0
        for h in self.hosts.values():
            out = _tc("-s", "-n", self.switch, "qdisc", "show", "dev", h.port, check=False).stdout
            for block in out.split("qdisc ")[1:]:
                if block.startswith("pfifo 40:") and "dropped " in block:
                    total += int(block.split("dropped ", 1)[1].split(",", 1)[0])
        return total

    def traffic(self, host: str) -> dict[str, int]:
        """Bytes ``host`` has sent and received on its link so far (its ``eth0`` counters)."""
        out = _ip("-n", self.hosts[host].netns, "-s", "-j", "link", "show", "eth0").stdout

        stats = json.loads(out)[0]["stats64"]
        return {"tx_bytes": int(stats["tx"]["bytes"]), "rx_bytes": int(stats["rx"]["bytes"])}

    # --- processes ---------------------------------------------------------------------------------------

    def start(self, host: str, name: str, argv: Sequence[str], log_path: Path | None = None,
              env: Mapping[str, str] | None = None) -> NodeProcess:
        """Start ``argv`` inside ``host`` (``ip netns exec``: the process itself, in its own process group)
        with :func:`ros_environment` plus ``env``; stopped by :meth:`close` if not before."""
        full_env = {**ros_environment(), **(env or {})}
        proc = NodeProcess(name, ["ip", "netns", "exec", self.hosts[host].netns, *argv], log_path=log_path,
                           env=full_env)
        self.processes.append(proc)
        return proc

    def close(self) -> None:
        """Stop every process started here, then remove every namespace made here (links go with them)."""
        errors = []
        for proc in reversed(self.processes):
            try:
                proc.stop()
            except Exception as exc:
                errors.append(f"{proc.name}: {exc}")
        self.processes.clear()
        for netns in reversed(self._made):
            done = _ip("netns", "del", netns, check=False)
            if done.returncode != 0 and netns in namespaces():
                errors.append(f"{netns}: {done.stderr.strip()}")
        self._made.clear()
        if errors:
            raise NetworkError("could not remove all of the network: " + "; ".join(errors))

    def __exit__(self, *exc: object) -> None:
        self.close()
