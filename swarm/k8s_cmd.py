"""The shell of `swarm k8s`: check the options as `swarm compose` does, write the file atomically."""

from __future__ import annotations

import shlex
import sys
from pathlib import Path

from swarm.files import write_atomic
from swarm.k8s import DEFAULT_IMAGE, K8sOptions, check_k8s_options, manifests_text
from swarm.up_plan import UpError, UpOptions, check_options, resolve_scenario
from vehicle.ports import MAX_AIRCRAFT_ID

DEFAULT_OUT = "swarm-k8s.yaml"


def generated_by(count: int | None, scenario: Path | None, out: str, options: K8sOptions) -> str:
    """The command line that writes this file again (defaults left out)."""
    args = ["swarm", "k8s"]
    if scenario is not None:
        args += ["--scenario", str(scenario)]
    if count is not None:
        args += ["-n", str(count)]
    if options.image != DEFAULT_IMAGE:
        args += ["--image", options.image]
    if options.namespace is not None:
        args += ["--namespace", options.namespace]
    if options.speedup != 1.0:
        args += ["--speedup", repr(options.speedup)]
    if options.mavlink_signing:
        args.append("--mavlink-signing")
    if out != DEFAULT_OUT:
        args += ["-o", out]
    return shlex.join(args)


def write_k8s(count: int | None, scenario_path: Path | None, out: str, options: K8sOptions) -> int:
    """Exit code: 0 written, 2 bad options or an unwritable file (one line on stderr)."""
    up = UpOptions(count=count, scenario_path=scenario_path, speedup=options.speedup)
    try:
        check_options(up, max_count=MAX_AIRCRAFT_ID)
        check_k8s_options(options)
        scenario = resolve_scenario(up)
    except UpError as exc:
        print(f"swarm k8s: error: {exc}", file=sys.stderr)
        return 2
    text = manifests_text(scenario, options, generated_by(count, scenario_path, out, options))
    if out == "-":
        sys.stdout.write(text)
        return 0
    target = Path(out)
    try:
        write_atomic(target, text)
    except OSError as exc:
        print(f"swarm k8s: error: cannot write {target}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    n = scenario.aircraft.count
    print(f"swarm k8s: wrote {target} ({n} aircraft; replace the placeholder Secret first: docs/k8s.md)")
    return 0
