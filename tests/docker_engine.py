"""A private Docker engine for the compose test, and the offline image build it needs.

This machine reaches no Docker Hub and its containers reach no package registry, so the test
builds everything locally: a Debian bookworm tree with python3 made by
debootstrap and imported with `docker import` (the BASE_IMAGE), the project's wheels built on
the host with pip and served to `docker build` over loopback HTTP (`--network host`,
PIP_NO_INDEX, PIP_FIND_LINKS). The engine is a dockerd of our own: its data root, exec root,
pid file and socket live in a temporary folder, so everything it made (images, containers,
volumes, networks) goes when the folder does, and stopping it stops only it.
"""

from __future__ import annotations

import contextlib
import functools
import http.server
import os
import shutil
import socket
import subprocess
import tarfile
import threading
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

from conftest import stop_process

REPO = Path(__file__).resolve().parents[1]
DEBIAN_MIRROR = "http://deb.debian.org/debian"
NEEDED = ("dockerd", "docker", "docker-compose", "debootstrap")
NOT_SOURCES = (
    ".git",
    ".venv",
    "build",
    "*.egg-info",
    "__pycache__",
    ".*_cache",
    ".hypothesis",
    ".swarm",
    "artifacts",
    "out",
    "swarm-data",
    "gcs-data",
)


def missing_tools() -> list[str]:
    """What this machine lacks to run the compose test (`.ci/run` installs it as root)."""
    missing = [tool for tool in NEEDED if shutil.which(tool) is None]
    if os.geteuid() != 0:
        missing.append("root (dockerd and debootstrap need it)")
    return missing


@dataclass(frozen=True, slots=True)
class Engine:
    """A running private dockerd: `env` points docker and docker-compose at it."""

    root: Path
    env: dict[str, str]

    def answers(self) -> bool:
        probe = ["docker", "version", "--format", "{{.Server.Version}}"]
        return subprocess.run(probe, env=self.env, capture_output=True, timeout=10).returncode == 0

    def run(self, args: Sequence[str], timeout_s: float = 300.0, check: bool = True) -> str:
        """Run a docker / docker-compose command line against this engine; its output."""
        done = subprocess.run(
            list(args), env=self.env, capture_output=True, text=True, timeout=timeout_s, check=False
        )
        if check and done.returncode != 0:
            raise AssertionError(f"{' '.join(args)} exited {done.returncode}:\n{done.stdout}\n{done.stderr}")
        return done.stdout


ADDRESS_POOL = "10.213.0.0/16"  # the private engine's networks: clear of another engine's 172.17.0.0/16
# frames between its containers, unicast and the swarm bus's 255.255.255.255 broadcast
FORWARD_RULES = [
    ["FORWARD", "-s", ADDRESS_POOL, "-d", to, "-j", "ACCEPT"] for to in (ADDRESS_POOL, "255.255.255.255")
]


def bridged_traffic_filtered() -> bool:
    """Whether frames between two containers on one bridge meet a FORWARD policy of DROP: a
    Docker engine of the host's own (with its iptables rules) sets that policy and loads
    br_netfilter, and then the private engine's containers cannot reach each other."""
    knob = Path("/proc/sys/net/bridge/bridge-nf-call-iptables")
    if not knob.exists() or knob.read_text().strip() != "1" or shutil.which("iptables") is None:
        return False
    rules = subprocess.run(["iptables", "-S", "FORWARD"], capture_output=True, text=True, check=False)
    return "-P FORWARD DROP" in rules.stdout.splitlines()


@contextlib.contextmanager
def bridged_traffic_accepted() -> Iterator[None]:
    """Accept forwarding inside ADDRESS_POOL while the private engine runs, when the host drops it."""
    if not bridged_traffic_filtered():
        yield
        return
    for rule in FORWARD_RULES:
        subprocess.run(["iptables", "-I", *rule], check=True)
    try:
        yield
    finally:
        for rule in FORWARD_RULES:
            subprocess.run(["iptables", "-D", *rule], check=False)


def host_address() -> str:
    """The host's address on its default route: what containers reach the host at without docker0."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.connect(("10.255.255.255", 9))  # no datagram leaves: connect only picks the route
        return str(sock.getsockname()[0])


@contextlib.contextmanager
def private_engine(root: Path) -> Iterator[Engine]:
    """Start dockerd with everything under `root`; stop it (and only it) afterwards."""
    socket_path = root / "docker.sock"
    log = (root / "dockerd.log").open("wb")
    args = [
        "dockerd",
        f"--data-root={root / 'data'}",
        f"--exec-root={root / 'exec'}",
        f"--pidfile={root / 'docker.pid'}",
        f"--host=unix://{socket_path}",
        "--bridge=none",  # no docker0: compose makes its own networks, the build uses the host's
        "--iptables=false",  # published ports go through docker-proxy; the host's rules stay as they were
        "--ip-forward=false",
        # host.docker.internal (the compose file's MAVLink push to the host's UDP 14550) is the
        # default bridge's gateway, and there is no docker0 here: name the host's own address
        f"--host-gateway-ip={host_address()}",
        f"--default-address-pool=base={ADDRESS_POOL},size=24",
    ]
    proc = subprocess.Popen(args, stdout=log, stderr=subprocess.STDOUT)
    engine = Engine(root, {**os.environ, "DOCKER_HOST": f"unix://{socket_path}"})
    try:
        with bridged_traffic_accepted():
            deadline = time.monotonic() + 60.0
            while not engine.answers():
                assert proc.poll() is None, f"dockerd exited: {(root / 'dockerd.log').read_text()[-2000:]}"
                assert time.monotonic() < deadline, "dockerd did not answer within 60 s"
                time.sleep(0.5)
            yield engine
    finally:
        stop_process(proc)
        log.close()
        for mount in mounts_under(root):  # dockerd leaves its default network namespace mounted
            subprocess.run(["umount", "--lazy", mount], check=False)
        for tree in ("data", "exec"):
            shutil.rmtree(root / tree, ignore_errors=True)


def mounts_under(root: Path) -> list[str]:
    """Mount points below `root`, deepest first."""
    points = [line.split()[1] for line in Path("/proc/mounts").read_text().splitlines()]
    return sorted((p for p in points if p.startswith(f"{root}/")), key=len, reverse=True)


def debootstrap_base(engine: Engine, tag: str, work: Path) -> None:
    """Import a minimal Debian bookworm with python3 and venv as image `tag`.

    SWARM_TEST_BASE_TAR names a tarball of such a tree to reuse instead (saves a minute
    when iterating on this test); it is made by this function when the variable names a
    path that does not exist yet.
    """
    cached = os.environ.get("SWARM_TEST_BASE_TAR")
    tarball = Path(cached) if cached else work / "bookworm.tar"
    if not tarball.exists():
        tree = work / "bookworm"
        subprocess.run(
            [
                "debootstrap",
                "--variant=minbase",
                "--include=python3,python3-venv",
                "bookworm",
                str(tree),
                DEBIAN_MIRROR,
            ],
            check=True,
            capture_output=True,
            timeout=900,
        )
        for cached_file in [*tree.glob("var/cache/apt/archives/*.deb"), *tree.glob("var/lib/apt/lists/*_*")]:
            cached_file.unlink()  # the downloaded packages and indexes: a third of the tree
        with tarfile.open(tarball, "w") as tar:
            tar.add(tree, arcname=".")
        shutil.rmtree(tree)
    with tarball.open("rb") as data:
        done = subprocess.run(
            ["docker", "import", "-", tag], stdin=data, env=engine.env, capture_output=True, timeout=300
        )
    assert done.returncode == 0, done.stderr.decode(errors="replace")


def build_wheels(python: str, target: Path) -> None:
    """Wheels of the project and every dependency (and setuptools, its build backend), built
    from a copy of the sources so the checkout gets no build/ or egg-info of ours."""
    source = target.parent / "source"
    shutil.copytree(REPO, source, ignore=shutil.ignore_patterns(*NOT_SOURCES))
    subprocess.run(
        [
            python,
            "-m",
            "pip",
            "wheel",
            "-q",
            "--disable-pip-version-check",
            "-w",
            str(target),
            str(source),
            "setuptools>=68",
        ],
        check=True,
        capture_output=True,
        timeout=900,
    )
    shutil.rmtree(source)


@contextlib.contextmanager
def served(folder: Path) -> Iterator[str]:
    """`folder` over HTTP on loopback (pip's --find-links reads its listing); yields the URL."""
    handler = functools.partial(QuietHandler, directory=str(folder))
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}/"
    finally:
        server.shutdown()
        server.server_close()


class QuietHandler(http.server.SimpleHTTPRequestHandler):
    def log_message(self, format: str, *args: object) -> None:
        pass
