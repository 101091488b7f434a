"""The Kubernetes manifests of `swarm k8s`: valid for Kubernetes, wired as the swarm needs.

Every object is checked against the Kubernetes OpenAPI JSON schemas by kubernetes-validate (it
bundles them; strict mode refuses unknown fields), at the oldest and newest version it ships,
and a deliberately broken one is shown refused, so the validator really runs. What the schemas
cannot say (names, selectors, references between objects) is checked here; the aircraft
launcher and the probes are run with `sh` and a stand-in `python` that prints its argv, so the
ordinal-to-id arithmetic is the shell's own, and every command line they produce is parsed by
the real program's parser. Offline: no cluster, no ports.
"""

from __future__ import annotations

import copy
import json
import re
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import kubernetes_validate
import pytest
import yaml
from typer.testing import CliRunner

from companion.__main__ import build_parser as companion_parser
from companion.net.bus_args import bus_config_of
from companion.net.keys import MissingKeyError, resolve_key
from companion.net.udp import UdpBusConfig
from companion.net.zenoh_bus import ZenohBusConfig
from gcs.__main__ import build_parser as gcs_parser
from gcs.__main__ import settings_from_args
from gcs.settings import parse_aircraft_list
from station.scenario import default_scenario, load_scenario
from swarm.cli import app
from swarm.healthcheck import build_parser as healthcheck_parser
from swarm.k8s import (
    AIRCRAFT,
    CONFIG,
    GCS,
    KEY_PATH,
    KEYS,
    LAUNCH_NAME,
    MAVLINK_KEY_PATH,
    PLACEHOLDER_MAVLINK_KEY,
    PLACEHOLDER_SWARM_KEY,
    ROUTER,
    SCENARIO_NAME,
    SCENARIO_PATH,
    K8sOptions,
    Manifest,
    aircraft_host,
    companion_command,
    manifests,
    manifests_text,
    vehicle_command,
)
from swarm.k8s_cmd import write_k8s
from vehicle.cli import build_parser as vehicle_parser
from vehicle.mavlink.signing import SigningKeyError, read_key_file
from vehicle.ports import GCS_HTTP_PORT, MAX_AIRCRAFT_ID, ZENOH_ROUTER_PORT, tcp_port

REPO = Path(__file__).resolve().parents[1]
PAPER = REPO / "scenarios" / "paper"
VERSIONS = ("1.25", kubernetes_validate.latest_version())  # the oldest and newest schemas it ships
KINDS = ["Secret", "ConfigMap", "Service", "Deployment", "Service", "StatefulSet", "Service", "Deployment"]
ZENOH = ["--bus", "zenoh", "--zenoh-mode", "client", "--zenoh-connect", "tcp/fixedwing-swarm-zenoh:7447"]
DNS_LABEL = re.compile(r"[a-z0-9]([-a-z0-9]*[a-z0-9])?")
LABEL_VALUE = re.compile(r"([A-Za-z0-9]([-A-Za-z0-9_.]*[A-Za-z0-9])?)?")


def parsed(scenario_count: int = 3, **options: Any) -> list[Manifest]:
    """The manifests as `kubectl` reads them: from the YAML text."""
    text = manifests_text(default_scenario(scenario_count), K8sOptions(**options), "swarm k8s")
    return [doc for doc in yaml.safe_load_all(text) if doc is not None]


def find(docs: list[Manifest], kind: str, name: str) -> Manifest:
    (doc,) = [d for d in docs if d["kind"] == kind and d["metadata"]["name"] == name]
    return doc


def pod_spec(docs: list[Manifest], kind: str, name: str) -> Manifest:
    spec: Manifest = find(docs, kind, name)["spec"]["template"]["spec"]
    return spec


def containers(docs: list[Manifest]) -> Iterator[Manifest]:
    for doc in docs:
        spec = doc["spec"].get("template", {}).get("spec", {}) if "spec" in doc else {}
        yield from spec.get("initContainers", [])
        yield from spec.get("containers", [])


def arg(command: list[str], flag: str) -> str:
    return command[command.index(flag) + 1]


def semantic_problems(docs: list[Manifest]) -> list[str]:
    """What the API server checks beyond the schemas, and the references between our objects."""
    problems = []
    names = {(d["kind"], d["metadata"]["name"]) for d in docs}
    config_keys = set(find(docs, "ConfigMap", CONFIG)["data"])
    for doc in docs:
        meta, where = doc["metadata"], f"{doc['kind']}/{doc['metadata']['name']}"
        if not DNS_LABEL.fullmatch(meta["name"]) or len(meta["name"]) > 52:  # 52: room for pod suffixes
            problems.append(f"{where}: bad name")
        for value in meta["labels"].values():
            if not LABEL_VALUE.fullmatch(value) or len(value) > 63:
                problems.append(f"{where}: bad label value {value!r}")
        if doc["kind"] == "Service" and not doc["spec"]["selector"]:
            problems.append(f"{where}: selects nothing")
        if "template" not in doc.get("spec", {}):
            continue
        template = doc["spec"]["template"]
        if doc["spec"]["selector"]["matchLabels"].items() - template["metadata"]["labels"].items():
            problems.append(f"{where}: selector does not match the pod labels")
        if doc["kind"] == "StatefulSet" and ("Service", doc["spec"]["serviceName"]) not in names:
            problems.append(f"{where}: no headless Service {doc['spec']['serviceName']}")
        volumes = {v["name"]: v for v in template["spec"].get("volumes", [])}
        for volume in volumes.values():
            ref = volume.get("configMap", {}).get("name") or volume.get("secret", {}).get("secretName")
            if ref is not None and ("ConfigMap", ref) not in names and ("Secret", ref) not in names:
                problems.append(f"{where}: volume {volume['name']} refers to no object")
        spec = template["spec"]
        every = spec.get("initContainers", []) + spec["containers"]
        if len({c["name"] for c in every}) != len(every):
            problems.append(f"{where}: two containers of one name")
        for container in every:
            for mount in container.get("volumeMounts", []):
                if mount["name"] not in volumes:
                    problems.append(f"{where}/{container['name']}: mounts no volume {mount['name']}")
            for word in " ".join(container["command"]).split():
                if word.startswith("/etc/swarm/config/") and word.rpartition("/")[2] not in config_keys:
                    problems.append(f"{where}/{container['name']}: {word} is not in the ConfigMap")
    return problems


@pytest.mark.parametrize("signing", [False, True], ids=["unsigned", "mavlink-signing"])
@pytest.mark.parametrize("count", [1, 12, MAX_AIRCRAFT_ID])
def test_every_object_validates_against_the_kubernetes_schemas(
    tmp_path: Path, count: int, signing: bool
) -> None:
    docs = parsed(count, mavlink_signing=signing, namespace="swarm")
    assert [d["kind"] for d in docs] == KINDS
    for doc in docs:
        for version in VERSIONS:
            kubernetes_validate.validate(doc, version, strict=True)  # raises on any schema error
    assert semantic_problems(docs) == []
    assert {d["metadata"]["namespace"] for d in docs} == {"swarm"}
    assert find(docs, "StatefulSet", AIRCRAFT)["spec"]["replicas"] == count
    config = find(docs, "ConfigMap", CONFIG)
    assert len(json.dumps(config)) < 1 << 20  # a ConfigMap holds 1 MiB at most
    (tmp_path / SCENARIO_NAME).write_text(config["data"][SCENARIO_NAME])  # what the gcs starts
    assert load_scenario(tmp_path / SCENARIO_NAME).aircraft.count == count


def broken(docs: list[Manifest], kind: str, change: str) -> Manifest:
    """The first object of `kind`, broken as `change` says."""
    doc = copy.deepcopy(next(d for d in docs if d["kind"] == kind))
    spec = doc["spec"]
    container = spec.get("template", {}).get("spec", {}).get("containers", [{}])[0]
    if change == "replicas as text":
        spec["replicas"] = "twelve"
    elif change == "a misspelt field":  # refused in strict mode only: unknown fields
        container["comand"] = container.pop("command")
    elif change == "a container without a name":
        del container["name"]
    elif change == "a port as a list":
        spec["ports"][0]["port"] = [GCS_HTTP_PORT]
    return doc


@pytest.mark.parametrize(
    ("kind", "change"),
    [
        ("StatefulSet", "replicas as text"),
        ("StatefulSet", "a misspelt field"),
        ("Deployment", "a container without a name"),
        ("Service", "a port as a list"),
    ],
)
def test_the_validator_refuses_a_broken_manifest(kind: str, change: str) -> None:
    docs = parsed(2)
    for version in VERSIONS:
        with pytest.raises(kubernetes_validate.ValidationError):
            kubernetes_validate.validate(broken(docs, kind, change), version, strict=True)


def test_semantic_checks_catch_a_dangling_reference() -> None:
    docs = parsed(2)
    stateful_set = find(docs, "StatefulSet", AIRCRAFT)
    stateful_set["spec"]["serviceName"] = "elsewhere"
    stateful_set["spec"]["template"]["spec"]["containers"][0]["volumeMounts"][0]["name"] = "nothing"
    assert len(semantic_problems(docs)) == 2


def run_sh(
    command: list[str], tmp_path: Path, container: Manifest | None = None, pod: str = ""
) -> subprocess.CompletedProcess[str]:
    """`command` with `container`'s environment as the kubelet sets it in pod `pod`, and a
    stand-in `python` that prints its argv: words ended by US, a line a run."""
    stub = tmp_path / "bin" / "python"
    if not stub.exists():
        stub.parent.mkdir()
        stub.write_text("#!/bin/sh\nprintf '%s\\037' \"$@\"\necho\n")
        stub.chmod(0o755)
    env = {"PATH": f"{stub.parent}:/usr/bin:/bin"}
    for var in (container or {}).get("env", []):
        if var.get("valueFrom", {}).get("fieldRef", {}).get("fieldPath") == "metadata.name":
            env[var["name"]] = pod
    return subprocess.run(command, capture_output=True, text=True, env=env, cwd=tmp_path, timeout=60)


def runs(done: subprocess.CompletedProcess[str]) -> list[list[str]]:
    """Every `python` argv the command ran, in order."""
    assert done.returncode == 0, done.stderr
    return [line.split("\037")[:-1] for line in done.stdout.splitlines()]


def argv(done: subprocess.CompletedProcess[str]) -> list[str]:
    (only,) = runs(done)
    return only


def test_every_pod_on_the_bus_waits_for_the_router_first(tmp_path: Path) -> None:
    docs = parsed(2)
    for kind, name in (("StatefulSet", AIRCRAFT), ("Deployment", GCS)):
        wait = pod_spec(docs, kind, name)["initContainers"][0]
        first = runs(run_sh(wait["command"], tmp_path))[0]
        assert first[0] == "-c" and first[2:] == [ROUTER, str(ZENOH_ROUTER_PORT)], name
        compile(first[1], "router probe", "exec")  # real Python
    assert "initContainers" not in pod_spec(docs, "Deployment", ROUTER)


@pytest.mark.parametrize("signing", [False, True], ids=["unsigned", "mavlink-signing"])
def test_each_pod_runs_its_own_aircraft_whose_companion_dials_127_0_0_1(
    tmp_path: Path, signing: bool
) -> None:
    scenario = load_scenario(PAPER / "paper-6.2-scene1.yaml")  # airborne: every aircraft starts elsewhere
    options = K8sOptions(mavlink_signing=signing)
    docs = manifests(scenario, options, "swarm k8s")
    script = tmp_path / LAUNCH_NAME
    script.write_text(find(docs, "ConfigMap", CONFIG)["data"][LAUNCH_NAME])
    spec = pod_spec(docs, "StatefulSet", AIRCRAFT)
    vehicle, companion = spec["containers"]
    assert [vehicle["name"], companion["name"]] == ["vehicle", "companion"]
    for ordinal in range(scenario.aircraft.count):
        aircraft_id, pod = ordinal + 1, f"{AIRCRAFT}-{ordinal}"
        run = [c.replace(f"/etc/swarm/config/{LAUNCH_NAME}", str(script)) for c in vehicle["command"]]
        got = argv(run_sh(run, tmp_path, vehicle, pod))
        assert got == vehicle_command(scenario, aircraft_id, options)[1:]
        assert arg(got, "--id") == str(aircraft_id) and arg(got, "--bind") == "0.0.0.0"
        assert (got[-4:-2] == ["--signing-key-file", MAVLINK_KEY_PATH]) is signing
        run = [c.replace(f"/etc/swarm/config/{LAUNCH_NAME}", str(script)) for c in companion["command"]]
        got = argv(run_sh(run, tmp_path, companion, pod))
        assert got == companion_command(scenario, aircraft_id, options)[1:]
        assert arg(got, "--id") == str(aircraft_id)
        assert arg(got, "--vehicle") == f"127.0.0.1:{tcp_port(aircraft_id)}"
        assert got[got.index("--bus") :][: len(ZENOH)] == ZENOH
        assert arg(got, "--key-file") == KEY_PATH
        assert ("--mavlink-signing-key-file" in got) is signing
        probe = argv(run_sh(vehicle["livenessProbe"]["exec"]["command"], tmp_path, vehicle, pod))
        assert probe == ["-m", "swarm.healthcheck", "vehicle", str(aircraft_id)]
        assert healthcheck_parser().parse_args(probe[2:]).id == aircraft_id
        heard = argv(run_sh(companion["livenessProbe"]["exec"]["command"], tmp_path, companion, pod))
        check = healthcheck_parser().parse_args(heard[2:])
        assert (check.kind, check.id, check.key_file) == ("companion", aircraft_id, Path(KEY_PATH))
        assert bus_config_of(check, UdpBusConfig()) == ZenohBusConfig(
            "client", (f"tcp/{ROUTER}:{ZENOH_ROUTER_PORT}",)
        )
    starts = {tuple(vehicle_command(scenario, i, options)[4:8]) for i in range(1, 9)}
    assert len(starts) == 8  # eight different --lat/--lon: the per-aircraft lines really differ


def test_the_launcher_refuses_a_pod_outside_the_swarm(tmp_path: Path) -> None:
    docs = parsed(3)
    script = tmp_path / LAUNCH_NAME
    script.write_text(find(docs, "ConfigMap", CONFIG)["data"][LAUNCH_NAME])
    vehicle, companion = pod_spec(docs, "StatefulSet", AIRCRAFT)["containers"]
    beyond = run_sh(["sh", str(script), "vehicle"], tmp_path, vehicle, f"{AIRCRAFT}-3")  # scaled past N
    assert beyond.returncode == 2 and "no vehicle for aircraft 4: this swarm has 1..3" in beyond.stderr
    odd = run_sh(["sh", str(script), "companion"], tmp_path, companion, "somehost")
    assert odd.returncode == 2 and "pod name 'somehost' ends in no ordinal" in odd.stderr
    unset = run_sh(["sh", str(script), "companion"], tmp_path)  # no POD_NAME at all
    assert unset.returncode == 2 and "pod name '' ends in no ordinal" in unset.stderr
    assert argv(run_sh(["sh", str(script), "companion"], tmp_path, companion, f"{AIRCRAFT}-2"))[3] == "3"


@pytest.mark.parametrize("count", [1, 12, MAX_AIRCRAFT_ID])
def test_the_ground_station_knows_every_vehicle_by_its_pods_stable_name(tmp_path: Path, count: int) -> None:
    docs = parsed(count)
    spec = pod_spec(docs, "Deployment", GCS)
    (gcs,) = spec["containers"]
    endpoints = parse_aircraft_list(arg(gcs["command"], "--aircraft"))
    assert [e.id for e in endpoints] == list(range(1, count + 1))
    headless = find(docs, "Service", AIRCRAFT)["spec"]
    assert headless["clusterIP"] == "None" and headless["publishNotReadyAddresses"] is True
    for e in endpoints:
        pod, service = e.host.split(".")
        assert (pod, service) == (f"{AIRCRAFT}-{e.id - 1}", AIRCRAFT) and e.port == tcp_port(e.id)
        assert e.host == aircraft_host(e.id)
    assert arg(gcs["command"], "--host") == "0.0.0.0" and arg(gcs["command"], "--autostart") == SCENARIO_PATH
    assert gcs["command"][gcs["command"].index("--bus") :][: len(ZENOH)] == ZENOH
    # the init container waits for exactly these vehicles, at these names
    (wait,) = spec["initContainers"]
    asked = runs(run_sh(wait["command"], tmp_path))[1:]  # after the router
    assert asked == [["-m", "swarm.healthcheck", "vehicle", str(e.id), "--host", e.host] for e in endpoints]
    hosts = [healthcheck_parser().parse_args(words[2:]).host for words in asked]
    assert hosts == [e.host for e in endpoints]


def test_router_and_ground_station_services_select_their_pods() -> None:
    docs = parsed(2)
    router = pod_spec(docs, "Deployment", ROUTER)["containers"][0]
    assert router["command"] == ["python", "-m", "companion.net", "router", "--listen", "tcp/0.0.0.0:7447"]
    assert find(docs, "Service", ROUTER)["spec"]["ports"][0]["port"] == ZENOH_ROUTER_PORT
    gcs_service = find(docs, "Service", GCS)["spec"]
    assert gcs_service["ports"][0]["targetPort"] == GCS_HTTP_PORT
    assert gcs_service["selector"] == find(docs, "Deployment", GCS)["spec"]["template"]["metadata"]["labels"]
    gcs = pod_spec(docs, "Deployment", GCS)["containers"][0]
    assert gcs["readinessProbe"]["exec"]["command"][3:] == ["gcs", "--port", str(GCS_HTTP_PORT)]
    token = gcs["env"][0]["valueFrom"]["secretKeyRef"]
    assert token["name"] == KEYS and token["optional"] is True


def test_every_container_has_requests_limits_and_runs_unprivileged() -> None:
    docs = parsed(2)
    for container in containers(docs):
        assert set(container["resources"]) == {"requests", "limits"}, container["name"]
        assert container["securityContext"]["allowPrivilegeEscalation"] is False
    for doc in docs[2:]:
        if "template" in doc["spec"]:
            spec = doc["spec"]["template"]["spec"]
            assert spec["securityContext"]["runAsNonRoot"] is True and spec["shareProcessNamespace"] is True
    assert "namespace" not in docs[0]["metadata"]  # none given: kubectl's


@pytest.mark.parametrize("signing", [False, True], ids=["unsigned", "mavlink-signing"])
def test_the_secret_holds_placeholders_every_process_refuses(tmp_path: Path, signing: bool) -> None:
    docs = parsed(2, mavlink_signing=signing)
    secret = find(docs, "Secret", KEYS)["stringData"]
    assert secret["swarm-key"] == PLACEHOLDER_SWARM_KEY
    (tmp_path / "swarm-key").write_text(secret["swarm-key"])
    with pytest.raises(MissingKeyError, match="use at least 16"):
        resolve_key(tmp_path / "swarm-key")
    assert ("mavlink-signing" in secret) is signing
    if signing:
        assert secret["mavlink-signing"] == PLACEHOLDER_MAVLINK_KEY
        (tmp_path / "mavlink-signing").write_text(secret["mavlink-signing"])
        with pytest.raises(SigningKeyError, match="without spaces"):
            read_key_file(tmp_path / "mavlink-signing")
    keys = pod_spec(docs, "StatefulSet", AIRCRAFT)["volumes"][1]["secret"]
    assert [item["key"] for item in keys["items"]] == list(secret)


@pytest.mark.parametrize("signing", [False, True], ids=["unsigned", "mavlink-signing"])
def test_every_command_line_parses_with_its_programs_parser(signing: bool) -> None:
    scenario = default_scenario(3)
    options = K8sOptions(mavlink_signing=signing)
    docs = manifests(scenario, options, "swarm k8s")
    vehicle = vehicle_parser().parse_args(vehicle_command(scenario, 2, options)[3:])
    assert (vehicle.id, vehicle.bind, vehicle.signing_key_file is not None) == (2, "0.0.0.0", signing)
    companion = companion_parser().parse_args(companion_command(scenario, 2, options)[3:])
    gcs = gcs_parser().parse_args(pod_spec(docs, "Deployment", GCS)["containers"][0]["command"][3:])
    for args in (companion, gcs):
        assert (args.bus, args.zenoh_mode, args.zenoh_connect) == ("zenoh", "client", (ZENOH[-1],))
        assert (args.mavlink_signing_key_file is not None) is signing
    settings = settings_from_args(gcs)
    bus = settings.bus_config()
    assert bus is not None and (bus.mode, bus.connect) == ("client", (ZENOH[-1],))
    assert [a.id for a in settings.aircraft] == [1, 2, 3] and settings.autostart == SCENARIO_PATH


HOSTILE = "demo\n---\napiVersion: v1\nkind: Secret\nmetadata: {name: evil}\r\n# \"'|\n  x: &a"


def test_a_hostile_scenario_name_or_path_cannot_write_yaml(tmp_path: Path) -> None:
    scenario = default_scenario(2).model_copy(update={"name": HOSTILE})
    text = manifests_text(scenario, K8sOptions(), f"swarm k8s --scenario '{tmp_path}/a\n---\nkind: Pod'")
    docs = [d for d in yaml.safe_load_all(text) if d is not None]
    assert [d["kind"] for d in docs] == KINDS
    assert {d["metadata"]["annotations"]["fixedwing-swarm/scenario"] for d in docs} == {HOSTILE}
    assert all(
        line.startswith(("# fixedwing-swarm", "# station", "# annotation")) for line in text.splitlines()[:3]
    )
    for doc in docs:
        kubernetes_validate.validate(doc, VERSIONS[-1], strict=True)
    assert json.loads(find(docs, "ConfigMap", CONFIG)["data"][SCENARIO_NAME])["name"] == HOSTILE


def swarm_k8s(*args: str, cwd: Path = REPO) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "swarm", "k8s", *args], capture_output=True, text=True, cwd=cwd, timeout=60
    )


def test_the_cli_writes_the_file(tmp_path: Path) -> None:
    done = swarm_k8s("--scenario", str(PAPER / "paper-6.2-scene1.yaml"), "--namespace", "fly", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert "wrote swarm-k8s.yaml (8 aircraft" in done.stdout
    docs = [d for d in yaml.safe_load_all((tmp_path / "swarm-k8s.yaml").read_text()) if d]
    assert find(docs, "StatefulSet", AIRCRAFT)["spec"]["replicas"] == 8
    assert {d["metadata"]["namespace"] for d in docs} == {"fly"}
    generated = docs[0]["metadata"]["annotations"]["fixedwing-swarm/generated-by"]
    assert generated == f"swarm k8s --scenario {PAPER / 'paper-6.2-scene1.yaml'} --namespace fly"
    assert [p.name for p in tmp_path.iterdir()] == ["swarm-k8s.yaml"]


def test_write_k8s_prints_to_stdout_with_dash(capsys: pytest.CaptureFixture[str]) -> None:
    assert write_k8s(2, None, "-", K8sOptions(image="registry.local:5000/fixedwing-swarm:1")) == 0
    docs = [d for d in yaml.safe_load_all(capsys.readouterr().out) if d]
    assert {c["image"] for c in containers(docs)} == {"registry.local:5000/fixedwing-swarm:1"}


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["-n", "0"], f"-n 0: the swarm has 1..{MAX_AIRCRAFT_ID} aircraft"),
        (["-n", str(MAX_AIRCRAFT_ID + 1)], f"-n 251: the swarm has 1..{MAX_AIRCRAFT_ID} aircraft"),
        (["--scenario", "missing.yaml"], "missing.yaml: cannot read"),
        (["-n", "3", "--scenario", str(PAPER / "paper-6.1-scene1.yaml")], "-n 3 does not match the 12"),
        (["--namespace", "Bad_NS"], "--namespace 'Bad_NS': a namespace is 1..63 lowercase"),
        (["--image", "has space"], "--image 'has space': not an image reference"),
        (["--speedup", "0"], "--speedup 0: must be in (0, 1000]"),
        (["-o", "/nonexistent/dir/k8s.yaml"], "cannot write /nonexistent/dir/k8s.yaml"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(tmp_path: Path, args: list[str], message: str) -> None:
    out = [] if "-o" in args else ["-o", str(tmp_path / "k8s.yaml")]
    done = CliRunner().invoke(app, ["k8s", *args, *out])  # the `swarm` command line, in process
    assert done.exit_code == 2, done.output
    assert done.stderr.startswith("swarm k8s: error: ") and message in done.stderr, done.stderr
    assert len(done.stderr.strip().splitlines()) == 1 and isinstance(done.exception, SystemExit)
    assert list(tmp_path.iterdir()) == []


def test_the_cli_refuses_bad_input_without_a_traceback(tmp_path: Path) -> None:
    done = swarm_k8s("-n", "0", "-o", str(tmp_path / "k8s.yaml"))
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert done.stderr.strip() == f"swarm k8s: error: -n 0: the swarm has 1..{MAX_AIRCRAFT_ID} aircraft"
    done = swarm_k8s("--scenario", str(tmp_path / "nope.yaml"), "-o", str(tmp_path / "k8s.yaml"))
    assert done.returncode == 2 and "nope.yaml: cannot read" in done.stderr and "Traceback" not in done.stderr
    assert not (tmp_path / "k8s.yaml").exists()
