"""The shell of `swarm compose`: check the options as `swarm up` does, write the file atomically."""

from __future__ import annotations

import dataclasses
import shlex
import sys
from pathlib import Path

from swarm.compose import ComposeOptions, compose_text, scenario_mount
from swarm.files import write_atomic
from swarm.up_plan import UpError, UpOptions, check_options, ports_in_use_plan, resolve_scenario
from vehicle.ports import BUS_PORT, GCS_HTTP_PORT


def generated_by(count: int | None, scenario: Path | None, out: str, options: ComposeOptions) -> str:
    """The command line that writes this file again (defaults left out)."""
    args = ["swarm", "compose"]
    if scenario is not None:
        args += ["--scenario", str(scenario)]
    if count is not None:
        args += ["-n", str(count)]
    if options.gcs_port != GCS_HTTP_PORT:
        args += ["--gcs-port", str(options.gcs_port)]
    if options.bus_port != BUS_PORT:
        args += ["--bus-port", str(options.bus_port)]
    if not options.gcs_udp:
        args.append("--no-gcs-udp")
    if options.mavlink_signing:
        args.append("--mavlink-signing")
    if options.bus != "udp":
        args += ["--bus", options.bus]
    if out != "docker-compose.yml":
        args += ["-o", out]
    return shlex.join(args)


def write_compose(count: int | None, scenario_path: Path | None, out: str, options: ComposeOptions) -> int:
    """Exit code: 0 written, 2 bad options (one line on stderr)."""
    up = UpOptions(
        count=count, scenario_path=scenario_path, gcs_port=options.gcs_port, bus_port=options.bus_port
    )
    try:
        check_options(up)
        scenario = resolve_scenario(up)
        ports_in_use_plan(scenario, up)  # clashes between the swarm's own ports
    except UpError as exc:
        print(f"swarm compose: error: {exc}", file=sys.stderr)
        return 2
    target = None if out == "-" else Path(out)
    mount = None if scenario_path is None else scenario_mount(scenario_path, target)
    text = compose_text(
        scenario,
        dataclasses.replace(options, scenario_mount=mount),
        generated_by(count, scenario_path, out, options),
    )
    if target is None:
        sys.stdout.write(text)
        return 0
    try:
        write_atomic(target, text)
    except OSError as exc:
        print(f"swarm compose: error: cannot write {target}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    n = scenario.aircraft.count
    services = 2 * n + 1 + (options.bus == "zenoh")
    print(f"swarm compose: wrote {target} ({n} aircraft, {services} services)")
    return 0
