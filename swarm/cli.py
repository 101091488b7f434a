"""The `swarm` command line. Each subcommand is a thin shell over a module that does the work."""

from __future__ import annotations

from typing import Annotated

import typer

app = typer.Typer(
    name="swarm",
    help="Fixed-wing UAV swarm formation flight: plan, run and fly swarms.",
    no_args_is_help=True,
    add_completion=False,
)


@app.callback()
def _root() -> None:
    """Fixed-wing UAV swarm formation flight."""


@app.command("plan")
def plan(
    scenario: Annotated[str, typer.Argument(help="scenario file (YAML or JSON)")],
    as_json: Annotated[
        bool, typer.Option("--json", help="print the plan JSON (DESIGN.md) instead of a table")
    ] = False,
    command: Annotated[
        int, typer.Option("--command", "-k", help="which timeline command, 1 = the first (default)", min=1)
    ] = 1,
) -> None:
    """Plan one timeline command (no flight): from the initial state, or from the end of the one before."""
    from rich.console import Console

    from swarm.plan_cmd import run_plan

    raise typer.Exit(run_plan(scenario, as_json, command, Console(stderr=False)))


def main() -> None:
    app()
