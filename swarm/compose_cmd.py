"""The shell of `swarm compose`: check the options as `swarm up` does, write the file atomically."""

from __future__ import annotations

import os
import shlex
import sys
from pathlib import Path

from swarm.compose import ComposeOptions, compose_text, scenario_mount
from swarm.up_plan import UpError, UpOptions, check_options, ports_in_use_plan, resolve_scenario


def generated_by(
    count: int | None, scenario: Path | None, out: str, gcs_port: int, bus_port: int, gcs_udp: bool
) -> str:
    """The command line that writes this file again (defaults left out)."""
    args = ["swarm", "compose"]
    if scenario is not None:
        args += ["--scenario", str(scenario)]
    if count is not None:
        args += ["-n", str(count)]
    if gcs_port != 8000:
        args += ["--gcs-port", str(gcs_port)]
    if bus_port != 47474:
        args += ["--bus-port", str(bus_port)]
    if not gcs_udp:
        args.append("--no-gcs-udp")
    if out != "docker-compose.yml":
        args += ["-o", out]
    return shlex.join(args)


def write_compose(
    count: int | None,
    scenario_path: Path | None,
    out: str,
    gcs_port: int,
    bus_port: int,
    gcs_udp: bool = True,
) -> int:
    """Exit code: 0 written, 2 bad options (one line on stderr)."""
    options = UpOptions(count=count, scenario_path=scenario_path, gcs_port=gcs_port, bus_port=bus_port)
    try:
        check_options(options)
        scenario = resolve_scenario(options)
        ports_in_use_plan(scenario, options)  # clashes between the swarm's own ports
    except UpError as exc:
        print(f"swarm compose: error: {exc}", file=sys.stderr)
        return 2
    target = None if out == "-" else Path(out)
    mount = None if scenario_path is None else scenario_mount(scenario_path, target)
    text = compose_text(
        scenario,
        ComposeOptions(gcs_port=gcs_port, bus_port=bus_port, scenario_mount=mount, gcs_udp=gcs_udp),
        generated_by(count, scenario_path, out, gcs_port, bus_port, gcs_udp),
    )
    if target is None:
        sys.stdout.write(text)
        return 0
    try:
        tmp = target.with_name(target.name + ".tmp")
        tmp.write_text(text)
        os.replace(tmp, target)
    except OSError as exc:
        print(f"swarm compose: error: cannot write {target}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    n = scenario.aircraft.count
    print(f"swarm compose: wrote {target} ({n} aircraft, {2 * n + 1} services)")
    return 0
