"""`swarm k8s`: the Kubernetes manifests of a swarm (pure: data in, manifest dicts and YAML out).

What the objects are and why (docs/k8s.md):
- One StatefulSet `fixedwing-swarm-aircraft` of N pods and its headless Service: pod
  `fixedwing-swarm-aircraft-K` is aircraft K + 1, reachable at the stable name
  `fixedwing-swarm-aircraft-K.fixedwing-swarm-aircraft`. Its vehicle and companion are two
  containers of the pod, so the companion dials its vehicle on 127.0.0.1.
- One pod template serves every replica, but an aircraft's command line differs by more than
  its id (its start, its gusts' seed). So both containers run `aircraft.sh` from the ConfigMap:
  it reads the ordinal off $POD_NAME (the downward API's metadata.name) and execs that
  aircraft's line, one `case` entry per
  aircraft written by swarm.up_plan's builders (as `swarm up` and `swarm compose` use them),
  so the cluster swarm flies like the process swarm.
- Pod networks carry no broadcast, so the swarm bus runs over Zenoh: every companion and the
  ground station is a Zenoh client of one router (a Deployment and its Service).
- The ground station (a Deployment and its Service) is told every vehicle by its stable name
  and starts the ConfigMap's scenario by itself (`--autostart`). Init containers stand in for
  compose's `depends_on`: every pod on the bus waits for the router's port (a Zenoh client
  without a router exits), the ground station also for every vehicle's HEARTBEAT.
- The Secret holds placeholders every process refuses (a swarm key too short, a signing
  passphrase with a space): a swarm applied without its real keys stops at once instead of
  flying on a key anyone can read in this file. `kubectl create secret` replaces them.
- Probes: the vehicle's ask for a HEARTBEAT on its port, the companion's for a frame it signed
  on the Zenoh bus (`swarm.healthcheck companion I --bus zenoh ...`), the ground station's
  `GET /healthz`; the router's open its TCP port.

Everything is built as dicts and dumped by PyYAML's safe dumper, so no scenario text (its name
is an annotation) can become YAML of its own; the one comment is fixed text.
"""

from __future__ import annotations

import copy
import hashlib
import json
import re
import shlex
from dataclasses import dataclass
from typing import Any

import yaml

from station.scenario import Scenario
from swarm.up_plan import UpError, companion_args, gcs_args, vehicle_args, vehicle_ports
from vehicle.ports import BUS_PORT, GCS_HTTP_PORT, ZENOH_ROUTER_PORT

Manifest = dict[str, Any]

APP = "fixedwing-swarm"
AIRCRAFT = f"{APP}-aircraft"  # the StatefulSet and its headless Service
GCS = f"{APP}-gcs"
ROUTER = f"{APP}-zenoh"
CONFIG = f"{APP}-config"
KEYS = f"{APP}-keys"
DEFAULT_IMAGE = f"{APP}:latest"
ROUTER_ENDPOINT = f"tcp/{ROUTER}:{ZENOH_ROUTER_PORT}"

CONFIG_DIR = "/etc/swarm/config"
KEYS_DIR = "/etc/swarm/keys"
LAUNCH_NAME = "aircraft.sh"
SCENARIO_NAME = "scenario.json"
SWARM_KEY_NAME = "swarm-key"
MAVLINK_KEY_NAME = "mavlink-signing"
GCS_TOKEN_NAME = "gcs-token"  # optional key of the Secret; without it the ground station prints one
KEY_PATH = f"{KEYS_DIR}/{SWARM_KEY_NAME}"
MAVLINK_KEY_PATH = f"{KEYS_DIR}/{MAVLINK_KEY_NAME}"
SCENARIO_PATH = f"{CONFIG_DIR}/{SCENARIO_NAME}"
DATA_DIR = "/data"
# Placeholders every process refuses: 10 bytes (a swarm key needs 16), a space (a passphrase has none).
PLACEHOLDER_SWARM_KEY = "REPLACE-ME"
PLACEHOLDER_MAVLINK_KEY = "REPLACE ME"

UID = 10001  # the image's user `swarm` (Dockerfile)
SECRET_MODE = 0o440  # owner and group (fsGroup) read
ORDINAL = "${POD_NAME##*-}"  # a StatefulSet pod's name is `<set>-<ordinal>`
# The pod's name, from the downward API: Kubernetes itself sets it, whatever the runtime does
# with HOSTNAME.
POD_NAME_ENV: Manifest = {"name": "POD_NAME", "valueFrom": {"fieldRef": {"fieldPath": "metadata.name"}}}
AIRCRAFT_ID = f"$(({ORDINAL} + 1))"
HASH_ANNOTATION = f"{APP}/config-sha256"  # a changed ConfigMap rolls the pods that read it

NAME_RE = re.compile(r"[a-z0-9]([-a-z0-9]{0,61}[a-z0-9])?")  # DNS-1123 label
IMAGE_RE = re.compile(r"[A-Za-z0-9][A-Za-z0-9._/:@+-]{0,254}")


@dataclass(frozen=True, slots=True)
class Resources:
    """A container's requests and limits; the CPU request is for 1x and grows with --speedup
    (the simulation's work does), up to the limit."""

    cpu_m: int
    memory: str
    cpu_limit_m: int
    memory_limit: str

    def manifest(self, speedup: float) -> Manifest:
        cpu = min(self.cpu_limit_m, max(self.cpu_m, round(self.cpu_m * speedup)))
        return {
            "requests": {"cpu": f"{cpu}m", "memory": self.memory},
            "limits": {"cpu": f"{self.cpu_limit_m}m", "memory": self.memory_limit},
        }


# At 1x a vehicle takes 1-2 % of a core, a companion 2 % and the ground station 10-15 % at 50
# aircraft (docs/performance.md); after imports a vehicle holds about 50 MB, a companion 110 MB,
# the ground station 130 MB. The limits leave room for start-up, planning bursts and telemetry.
VEHICLE_RESOURCES = Resources(25, "96Mi", 1000, "384Mi")
COMPANION_RESOURCES = Resources(50, "160Mi", 1000, "768Mi")
GCS_RESOURCES = Resources(250, "384Mi", 2000, "2Gi")
ROUTER_RESOURCES = Resources(50, "64Mi", 1000, "256Mi")
WAIT_RESOURCES = Resources(10, "64Mi", 500, "256Mi")


POD_SECURITY: Manifest = {
    "runAsNonRoot": True,
    "runAsUser": UID,
    "runAsGroup": UID,
    "fsGroup": UID,
    "seccompProfile": {"type": "RuntimeDefault"},
}
CONTAINER_SECURITY: Manifest = {"allowPrivilegeEscalation": False, "capabilities": {"drop": ["ALL"]}}


@dataclass(frozen=True, slots=True)
class K8sOptions:
    image: str = DEFAULT_IMAGE
    namespace: str | None = None  # None: the namespace kubectl applies to
    speedup: float = 1.0
    mavlink_signing: bool = False  # vehicles require MAVLink signing; companions and the gcs sign


def check_k8s_options(options: K8sOptions) -> None:
    """What Kubernetes would refuse later, refused now in one line (UpError)."""
    if options.namespace is not None and not NAME_RE.fullmatch(options.namespace):
        raise UpError(
            f"--namespace {options.namespace!r}: a namespace is 1..63 lowercase letters, digits and '-'"
        )
    if not IMAGE_RE.fullmatch(options.image):
        raise UpError(f"--image {options.image!r}: not an image reference (e.g. registry/fixedwing-swarm:1)")


def aircraft_host(aircraft_id: int) -> str:
    """The stable DNS name of aircraft `aircraft_id`'s pod (ordinal id - 1) in the namespace."""
    return f"{AIRCRAFT}-{aircraft_id - 1}.{AIRCRAFT}"


def client_flags(options: K8sOptions) -> list[str]:
    """What a companion and the ground station add: the Zenoh bus via the router, the clock, keys."""
    flags = ["--bus", "zenoh", "--zenoh-mode", "client", "--zenoh-connect", ROUTER_ENDPOINT]
    flags += ["--speedup", repr(options.speedup), "--epoch", "0", "--key-file", KEY_PATH]
    return flags + (["--mavlink-signing-key-file", MAVLINK_KEY_PATH] if options.mavlink_signing else [])


def vehicle_command(scenario: Scenario, aircraft_id: int, options: K8sOptions) -> list[str]:
    command = ["python", *vehicle_args(scenario, aircraft_id), "--bind", "0.0.0.0"]
    command += ["--speedup", repr(options.speedup)]
    if options.mavlink_signing:
        command += ["--signing-key-file", MAVLINK_KEY_PATH, "--signing", "required"]
    return command


def companion_command(scenario: Scenario, aircraft_id: int, options: K8sOptions) -> list[str]:
    tcp, _ = vehicle_ports(aircraft_id)
    command = ["python", *companion_args(scenario, aircraft_id, BUS_PORT), "--vehicle", f"127.0.0.1:{tcp}"]
    return command + client_flags(options)


def gcs_command(scenario: Scenario, options: K8sOptions) -> list[str]:
    n = scenario.aircraft.count
    aircraft = ",".join(f"{i}:{aircraft_host(i)}:{vehicle_ports(i)[0]}" for i in range(1, n + 1))
    command = ["python", *gcs_args(scenario, aircraft, DATA_DIR, GCS_HTTP_PORT, BUS_PORT)]
    return [*command, "--host", "0.0.0.0", *client_flags(options), "--autostart", SCENARIO_PATH]


def launch_script(scenario: Scenario, options: K8sOptions) -> str:
    """`aircraft.sh vehicle|companion`: exec this pod's aircraft's command line (id = ordinal + 1)."""
    n = scenario.aircraft.count
    lines = [
        "# The command of both containers of an aircraft pod: sh aircraft.sh vehicle|companion.",
        "# Aircraft id = the pod's StatefulSet ordinal + 1. Written by swarm k8s; do not edit.",
        "set -eu",
        'pod="${POD_NAME:-}"',
        'ordinal="${pod##*-}"',
        'case "$ordinal" in',
        "  '' | *[!0-9]*) echo \"aircraft.sh: pod name '$pod' ends in no ordinal\" >&2; exit 2 ;;",
        "esac",
        "id=$((ordinal + 1))",
        'case "${1:-}:$id" in',
    ]
    for i in range(1, n + 1):
        lines.append(f"  vehicle:{i}) exec {shlex.join(vehicle_command(scenario, i, options))} ;;")
        lines.append(f"  companion:{i}) exec {shlex.join(companion_command(scenario, i, options))} ;;")
    lines += [
        f'  *) echo "aircraft.sh: no ${{1:-(role)}} for aircraft $id: this swarm has 1..{n}'
        ' (swarm k8s -n N writes another)" >&2; exit 2 ;;',
        "esac",
    ]
    return "\n".join(lines) + "\n"


# A Zenoh client that finds no router exits, and a restarted container waits ever longer
# (CrashLoopBackOff): so every pod that joins the bus waits for the router's port first.
ROUTER_PROBE = "import socket, sys; socket.create_connection((sys.argv[1], int(sys.argv[2])), 5).close()"


def router_wait_script() -> str:
    probe = shlex.join(["python", "-c", ROUTER_PROBE, ROUTER, str(ZENOH_ROUTER_PORT)])
    say = shlex.quote(f"waiting for the Zenoh router {ROUTER}:{ZENOH_ROUTER_PORT}")
    return f"until {probe} 2>/dev/null; do echo {say}; sleep 2; done"


def wait_script(count: int) -> str:
    """The ground station's init container: the router, then every vehicle answers, before the
    scenario starts (compose's `depends_on`)."""
    return "\n".join(
        [
            router_wait_script(),
            "i=1",
            f'while [ "$i" -le {count} ]; do',
            f'  until python -m swarm.healthcheck vehicle "$i" --host "{AIRCRAFT}-$((i - 1)).{AIRCRAFT}"; do',
            "    sleep 5",
            "  done",
            "  i=$((i + 1))",
            "done",
        ]
    )


def _labels(component: str) -> dict[str, str]:
    return {"app.kubernetes.io/name": APP, "app.kubernetes.io/component": component}


def _metadata(name: str, component: str, options: K8sOptions, annotations: dict[str, str]) -> Manifest:
    meta: Manifest = {"name": name}
    if options.namespace is not None:
        meta["namespace"] = options.namespace
    meta["labels"] = {**_labels(component), "app.kubernetes.io/managed-by": "swarm-k8s"}
    meta["annotations"] = annotations
    return meta


def _exec_probe(command: list[str], period_s: int, failures: int) -> Manifest:
    return {
        "exec": {"command": command},
        "periodSeconds": period_s,
        "timeoutSeconds": 10,
        "failureThreshold": failures,
    }


def _probes(command: list[str], startup_s: int) -> Manifest:
    """Startup (up to `startup_s`), then liveness and readiness, all from one health check."""
    return {
        "startupProbe": _exec_probe(command, 10, max(1, startup_s // 10)),
        "livenessProbe": _exec_probe(command, 30, 3),
        "readinessProbe": _exec_probe(command, 15, 2),
    }


def _mount(volume: str, path: str) -> Manifest:
    return {"name": volume, "mountPath": path, "readOnly": True}


def _container(
    name: str, options: K8sOptions, command: list[str], resources: Resources, mounts: list[Manifest]
) -> Manifest:
    container = {
        "name": name,
        "image": options.image,
        "imagePullPolicy": "IfNotPresent",
        "command": command,
        "resources": resources.manifest(options.speedup),
        "securityContext": CONTAINER_SECURITY,
    }
    return container | ({"volumeMounts": mounts} if mounts else {})


def _pod_spec(containers: list[Manifest], volumes: list[Manifest]) -> Manifest:
    """Shared process namespace: the pause container is PID 1 and reaps, as compose's `init: true`."""
    return {
        "shareProcessNamespace": True,
        "automountServiceAccountToken": False,  # nothing here talks to the Kubernetes API
        "enableServiceLinks": False,
        "terminationGracePeriodSeconds": 15,
        "securityContext": POD_SECURITY,
        "containers": containers,
    } | ({"volumes": volumes} if volumes else {})


def _config_volume() -> Manifest:
    return {"name": "config", "configMap": {"name": CONFIG}}


def _keys_volume(options: K8sOptions) -> Manifest:
    names = [SWARM_KEY_NAME, MAVLINK_KEY_NAME] if options.mavlink_signing else [SWARM_KEY_NAME]
    items = [{"key": key, "path": key} for key in names]
    return {"name": "keys", "secret": {"secretName": KEYS, "defaultMode": SECRET_MODE, "items": items}}


def _template(component: str, config_hash: str | None, spec: Manifest) -> Manifest:
    metadata: Manifest = {"labels": _labels(component)}
    if config_hash is not None:
        metadata["annotations"] = {HASH_ANNOTATION: config_hash}
    return {"metadata": metadata, "spec": spec}


def _service(
    name: str, component: str, options: K8sOptions, notes: dict[str, str], spec: Manifest
) -> Manifest:
    return {
        "apiVersion": "v1",
        "kind": "Service",
        "metadata": _metadata(name, component, options, notes),
        "spec": {**spec, "selector": _labels(component)},
    }


def _secret(options: K8sOptions, notes: dict[str, str]) -> Manifest:
    data = {SWARM_KEY_NAME: PLACEHOLDER_SWARM_KEY}
    if options.mavlink_signing:
        data[MAVLINK_KEY_NAME] = PLACEHOLDER_MAVLINK_KEY
    return {
        "apiVersion": "v1",
        "kind": "Secret",
        "metadata": _metadata(KEYS, "keys", options, {**notes, f"{APP}/placeholder": "replace: docs/k8s.md"}),
        "type": "Opaque",
        "stringData": data,
    }


def _config_map(config: dict[str, str], options: K8sOptions, notes: dict[str, str]) -> Manifest:
    return {
        "apiVersion": "v1",
        "kind": "ConfigMap",
        "metadata": _metadata(CONFIG, "config", options, notes),
        "data": config,
    }


def _workload(kind: str, component: str, meta: Manifest, spec: Manifest, template: Manifest) -> Manifest:
    """A Deployment or StatefulSet (`spec`: its own fields) of the pods labelled `component`."""
    return {
        "apiVersion": "apps/v1",
        "kind": kind,
        "metadata": meta,
        "spec": {**spec, "selector": {"matchLabels": _labels(component)}, "template": template},
    }


def _tcp(name: str, port: int) -> tuple[Manifest, Manifest]:
    """(the container's port, the Service's port) of one TCP port."""
    return (
        {"name": name, "containerPort": port, "protocol": "TCP"},
        {"name": name, "port": port, "targetPort": port, "protocol": "TCP"},
    )


def _router(options: K8sOptions, notes: dict[str, str]) -> list[Manifest]:
    command = ["python", "-m", "companion.net", "router", "--listen", f"tcp/0.0.0.0:{ZENOH_ROUTER_PORT}"]
    container = _container("router", options, command, ROUTER_RESOURCES, [])
    port_probe = {"tcpSocket": {"port": ZENOH_ROUTER_PORT}, "periodSeconds": 10, "timeoutSeconds": 5}
    served, port = _tcp("zenoh", ZENOH_ROUTER_PORT)
    container |= {
        "ports": [served],
        "readinessProbe": port_probe,
        "livenessProbe": {**port_probe, "initialDelaySeconds": 10, "failureThreshold": 3},
    }
    meta = _metadata(ROUTER, "zenoh-router", options, notes)
    template = _template("zenoh-router", None, _pod_spec([container], []))
    return [
        _service(ROUTER, "zenoh-router", options, notes, {"ports": [port]}),
        _workload("Deployment", "zenoh-router", meta, {"replicas": 1}, template),
    ]


def _aircraft(
    scenario: Scenario, options: K8sOptions, config_hash: str, notes: dict[str, str]
) -> list[Manifest]:
    launch = f"{CONFIG_DIR}/{LAUNCH_NAME}"
    config = _mount("config", CONFIG_DIR)
    vehicle_mounts = [config, _mount("keys", KEYS_DIR)] if options.mavlink_signing else [config]
    vehicle = _container("vehicle", options, ["sh", launch, "vehicle"], VEHICLE_RESOURCES, vehicle_mounts)
    vehicle |= {
        "env": [POD_NAME_ENV],
        **_probes(["sh", "-c", f"exec python -m swarm.healthcheck vehicle {AIRCRAFT_ID}"], 180),
    }
    companion_mounts = [config, _mount("keys", KEYS_DIR)]
    heard = [
        "python",
        "-m",
        "swarm.healthcheck",
        "--timeout",
        "8",
        "companion",
        AIRCRAFT_ID,
        "--key-file",
        KEY_PATH,
    ]
    heard += ["--bus", "zenoh", "--zenoh-mode", "client", "--zenoh-connect", ROUTER_ENDPOINT]
    companion = _container(
        "companion", options, ["sh", launch, "companion"], COMPANION_RESOURCES, companion_mounts
    ) | {"env": [POD_NAME_ENV], **_probes(["sh", "-c", "exec " + " ".join(heard)], 120)}
    wait = _container("wait-for-router", options, ["sh", "-c", router_wait_script()], WAIT_RESOURCES, [])
    pod = _pod_spec([vehicle, companion], [_config_volume(), _keys_volume(options)])
    headless = {"clusterIP": "None", "publishNotReadyAddresses": True}  # names resolve before Ready
    spec = {
        "serviceName": AIRCRAFT,
        "replicas": scenario.aircraft.count,
        "podManagementPolicy": "Parallel",  # all aircraft start at once, as in compose
    }
    meta = _metadata(AIRCRAFT, "aircraft", options, notes)
    template = _template("aircraft", config_hash, {**pod, "initContainers": [wait]})
    return [
        _service(AIRCRAFT, "aircraft", options, notes, headless),
        _workload("StatefulSet", "aircraft", meta, spec, template),
    ]


def _gcs(scenario: Scenario, options: K8sOptions, config_hash: str, notes: dict[str, str]) -> list[Manifest]:
    mounts = [_mount("config", CONFIG_DIR), _mount("keys", KEYS_DIR), {"name": "data", "mountPath": DATA_DIR}]
    gcs = _container("gcs", options, gcs_command(scenario, options), GCS_RESOURCES, mounts)
    token = {"secretKeyRef": {"name": KEYS, "key": GCS_TOKEN_NAME, "optional": True}}
    served, port = _tcp("http", GCS_HTTP_PORT)
    gcs |= {
        "ports": [served],
        "env": [{"name": "SWARM_GCS_TOKEN", "valueFrom": token}],
        **_probes(["python", "-m", "swarm.healthcheck", "gcs", "--port", str(GCS_HTTP_PORT)], 60),
    }
    wait = _container(
        "wait-for-aircraft", options, ["sh", "-c", wait_script(scenario.aircraft.count)], WAIT_RESOURCES, []
    )
    volumes = [_config_volume(), _keys_volume(options), {"name": "data", "emptyDir": {}}]
    spec = {"replicas": 1, "strategy": {"type": "Recreate"}}  # one ground station at a time
    template = _template("gcs", config_hash, {**_pod_spec([gcs], volumes), "initContainers": [wait]})
    return [
        _service(GCS, "gcs", options, notes, {"ports": [port]}),
        _workload("Deployment", "gcs", _metadata(GCS, "gcs", options, notes), spec, template),
    ]


def manifests(scenario: Scenario, options: K8sOptions, generated_by: str) -> list[Manifest]:
    """Every object of the swarm, in the order `kubectl apply` should create them; each its own
    dicts (deep-copied: the builders share constants), so a caller may change one freely."""
    config = {
        LAUNCH_NAME: launch_script(scenario, options),
        SCENARIO_NAME: json.dumps(scenario.model_dump(mode="json"), indent=2) + "\n",
    }
    config_hash = hashlib.sha256(json.dumps(config, sort_keys=True).encode()).hexdigest()
    notes = {f"{APP}/generated-by": generated_by, f"{APP}/scenario": scenario.name}
    docs = [
        _secret(options, notes),
        _config_map(config, options, notes),
        *_router(options, notes),
        *_aircraft(scenario, options, config_hash, notes),
        *_gcs(scenario, options, config_hash, notes),
    ]
    return copy.deepcopy(docs)


class _Dumper(yaml.SafeDumper):
    """The safe dumper, with multi-line strings (the scripts, the scenario) as literal blocks and
    no anchors: an object used twice (a probe, a mount) is written out twice."""

    def ignore_aliases(self, data: Any) -> bool:
        return True


def _represent_str(dumper: yaml.SafeDumper, value: str) -> yaml.ScalarNode:
    return dumper.represent_scalar("tag:yaml.org,2002:str", value, style="|" if "\n" in value else None)


_Dumper.add_representer(str, _represent_str)


def manifests_text(scenario: Scenario, options: K8sOptions, generated_by: str) -> str:
    """The manifests as one multi-document YAML file for `kubectl apply -f`."""
    docs = manifests(scenario, options, generated_by)
    header = [
        f"# fixedwing-swarm on Kubernetes: {scenario.aircraft.count} aircraft, the Zenoh router, the ground",
        "# station. Generated by swarm k8s (its command line: the fixedwing-swarm/generated-by",
        "# annotation); do not edit. The Secret holds placeholders: replace it first (docs/k8s.md).",
    ]
    body = yaml.dump_all(
        docs, Dumper=_Dumper, explicit_start=True, sort_keys=False, default_flow_style=False, width=1 << 20
    )
    return "\n".join(header) + "\n" + body
