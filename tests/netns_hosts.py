"""Network namespaces as hosts: each with its own address on one Linux bridge, made and
removed by the caller (root only). Loss is the kernel's: an iptables `statistic` rule per
namespace drops that share of the packets it matches (`tc netem` is not in every kernel).

    with NamespaceHosts(["a", "b", "gcs"]) as hosts:   # 10.79.0.1, .2, .3 on one bridge
        hosts.popen("a", [sys.executable, "-m", "swarm", "up", ...])
        hosts.drop("a", 0.1, "-p", "udp", "--dport", "47474")

The bridge has 10.79.0.254 in the root namespace, so the test process reaches every host.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from collections.abc import Sequence
from typing import Any

SUBNET = "10.79.0"
BROADCAST = f"{SUBNET}.255"
ROOT_ADDRESS = f"{SUBNET}.254"


class NamespaceError(RuntimeError):
    """Namespaces cannot be made here (not root, no iproute2, no netns support)."""


def run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(list(args), check=True, capture_output=True, text=True, timeout=20)


def usable() -> str | None:
    """Why namespaces cannot be used here, or None when they can."""
    if os.geteuid() != 0:
        return "needs root"
    missing = [tool for tool in ("ip", "iptables") if shutil.which(tool) is None]
    return f"needs {' and '.join(missing)}" if missing else None


class NamespaceHosts:
    """Hosts named `names`, host k (from 1) at 10.79.0.k/24, all on one bridge."""

    def __init__(self, names: Sequence[str]) -> None:
        tag = f"{os.getpid() % 100000}"
        self.bridge = f"fwsbr{tag}"
        self.netns = {name: f"fws-{tag}-{name}" for name in names}
        self.address = {name: f"{SUBNET}.{k}" for k, name in enumerate(names, start=1)}
        self._veths = {name: f"fwsv{tag}{k}" for k, name in enumerate(names, start=1)}

    def __enter__(self) -> NamespaceHosts:
        try:
            run("ip", "link", "add", self.bridge, "type", "bridge")
            run("ip", "addr", "add", f"{ROOT_ADDRESS}/24", "dev", self.bridge)
            run("ip", "link", "set", self.bridge, "up")
            for name, ns in self.netns.items():
                run("ip", "netns", "add", ns)
                veth = self._veths[name]
                run("ip", "link", "add", veth, "type", "veth", "peer", "name", "eth0", "netns", ns)
                run("ip", "link", "set", veth, "master", self.bridge)
                run("ip", "link", "set", veth, "up")
                run("ip", "-n", ns, "addr", "add", f"{self.address[name]}/24", "brd", "+", "dev", "eth0")
                run("ip", "-n", ns, "link", "set", "eth0", "up")
                run("ip", "-n", ns, "link", "set", "lo", "up")
                # multicast (Zenoh's scouting) leaves by eth0: a host has no default route here
                run("ip", "-n", ns, "route", "add", "224.0.0.0/4", "dev", "eth0")
        except (subprocess.CalledProcessError, OSError) as exc:
            self.__exit__()
            detail = exc.stderr.strip() if isinstance(exc, subprocess.CalledProcessError) else exc
            raise NamespaceError(f"cannot make network namespaces here: {detail}") from None
        return self

    def __exit__(self, *exc: object) -> None:
        for ns in self.netns.values():  # deleting a namespace destroys its end of the veth too
            subprocess.run(["ip", "netns", "del", ns], capture_output=True, timeout=20)
        subprocess.run(["ip", "link", "del", self.bridge], capture_output=True, timeout=20)

    def command(self, name: str, argv: Sequence[str]) -> list[str]:
        return ["ip", "netns", "exec", self.netns[name], *argv]

    def popen(self, name: str, argv: Sequence[str], **kwargs: Any) -> subprocess.Popen[bytes]:
        """Start `argv` on host `name`."""
        return subprocess.Popen(self.command(name, argv), **kwargs)

    def drop(self, name: str, probability: float, *match: str) -> None:
        """Drop that share of the packets host `name` receives that `match` selects, in the kernel."""
        if probability <= 0:
            return
        rule = ["iptables", "-A", "INPUT", *match, "-m", "statistic", "--mode", "random"]
        run(*self.command(name, [*rule, "--probability", f"{probability:.4f}", "-j", "DROP"]))

    def dropped(self, name: str) -> int:
        """Packets the host's drop rules have dropped so far."""
        listing = run(*self.command(name, ["iptables", "-L", "INPUT", "-v", "-n", "-x"])).stdout
        return sum(int(line.split()[0]) for line in listing.splitlines() if "DROP" in line.split()[2:3])
