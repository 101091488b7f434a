"""The `swarm` command line. Each subcommand is a thin shell over a module that does the work."""

from __future__ import annotations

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


def main() -> None:
    app()
