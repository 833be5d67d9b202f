"""``servo-sim run --split-hosts``: the plant and the controllers on two network hosts.

Two Linux network namespaces joined by a veth pair stand for two machines: host ``plant`` runs
the plant and the recorder, host ``control`` the reference generator and the controllers.
Discovery stays off the machine's own networks: each side uses localhost discovery plus its
peer's address in ``ROS_STATIC_PEERS``, which is also how two real hosts are joined without
multicast. Needs root (``ip netns``); otherwise a clear error says so.
"""

from __future__ import annotations

import subprocess
from dataclasses import dataclass

from motor_sim import nodes
from servo_sim.errors import ServoSimError

PLANT_HOST_NODES = (nodes.PLANT, nodes.RECORDER)


class SplitHostsError(ServoSimError, RuntimeError):
    """The namespaces could not be set up (not root, no ``ip``, namespaces not permitted)."""


def _ip(*args: str) -> None:
    try:
        result = subprocess.run(
            ["ip", *args], capture_output=True, text=True, timeout=10, check=False
        )
    except FileNotFoundError as err:
        raise SplitHostsError("--split-hosts needs the 'ip' command (iproute2)") from err
    if result.returncode != 0:
        raise SplitHostsError(
            f"--split-hosts: 'ip {' '.join(args)}' failed: "
            f"{result.stderr.strip() or result.stdout.strip()}"
        )


@dataclass
class SplitHosts:
    """Two namespaces ``ss<tag>p`` (plant) and ``ss<tag>c`` (control) on a /30 veth link."""

    tag: int

    def __post_init__(self) -> None:
        self.namespaces = {"plant": f"ss{self.tag}p", "control": f"ss{self.tag}c"}
        subnet = 10 + self.tag % 240
        self.addresses = {"plant": f"10.251.{subnet}.1", "control": f"10.251.{subnet}.2"}
        self._created: list[str] = []

    def __enter__(self) -> SplitHosts:
        try:
            for ns in self.namespaces.values():
                _ip("netns", "add", ns)
                self._created.append(ns)
            veth = {"plant": f"ssv{self.tag}p", "control": f"ssv{self.tag}c"}
            _ip("link", "add", veth["plant"], "type", "veth", "peer", "name", veth["control"])
            for host, ns in self.namespaces.items():
                _ip("link", "set", veth[host], "netns", ns)
                _ip("-n", ns, "addr", "add", f"{self.addresses[host]}/30", "dev", veth[host])
                _ip("-n", ns, "link", "set", veth[host], "up")
                _ip("-n", ns, "link", "set", "lo", "up")
        except SplitHostsError:
            self.__exit__()
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        for ns in self._created:
            subprocess.run(["ip", "netns", "del", ns], capture_output=True, check=False)
        self._created.clear()

    def host_of(self, node: str) -> str:
        """``plant`` or ``control``."""
        return "plant" if node in PLANT_HOST_NODES else "control"

    def prefix(self, node: str) -> list[str]:
        """Command prefix that runs a process on the node's host."""
        return ["ip", "netns", "exec", self.namespaces[self.host_of(node)]]

    def environment(self, node: str, base: dict[str, str]) -> dict[str, str]:
        """The node's environment: localhost discovery plus the other host as static peer."""
        other = "control" if self.host_of(node) == "plant" else "plant"
        return {
            **base,
            "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
            "ROS_STATIC_PEERS": self.addresses[other],
        }
