"""The package graph has no cycle: no two top-level packages import each other.

Read from the source with `ast`, imports inside functions included, so a late import cannot
hide an arrow. The layers, lowest first: vehicle, companion, station, then the two shells gcs
and swarm, which import what is below them and never each other.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("vehicle", "companion", "station", "gcs", "swarm")
LAYER = {name: k for k, name in enumerate(PACKAGES)}
SHELLS = {"gcs", "swarm"}


def imported_packages(path: Path) -> set[str]:
    """The top-level packages of ours that one source file imports."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names = [node.module]
        else:
            continue
        found |= {name.split(".")[0] for name in names} & LAYER.keys()
    return found


def arrows(sources: dict[str, list[Path]]) -> dict[tuple[str, str], Path]:
    """(importer, imported) -> one file that makes the arrow."""
    out: dict[tuple[str, str], Path] = {}
    for package, files in sources.items():
        for path in files:
            for other in imported_packages(path) - {package}:
                out.setdefault((package, other), path)
    return out


def cycles(found: dict[tuple[str, str], Path]) -> list[str]:
    return [
        f"{a} <-> {b} ({found[(a, b)].name}, {found[(b, a)].name})"
        for a, b in found
        if (b, a) in found and a < b
    ]


def test_no_import_arrow_runs_both_ways_and_each_points_down() -> None:
    found = arrows({p: sorted((ROOT / p).rglob("*.py")) for p in PACKAGES})
    assert cycles(found) == []
    upward = [
        f"{a} -> {b} ({path.relative_to(ROOT)})" for (a, b), path in found.items() if LAYER[b] > LAYER[a]
    ]
    assert upward == []
    assert not any(b in SHELLS for a, b in found if a in SHELLS), "the two shells import each other"


def test_the_check_finds_a_cycle(tmp_path: Path) -> None:
    """Negative control: a late import of the ground station from swarm is an arrow both ways."""
    swarm_file = tmp_path / "late.py"
    swarm_file.write_text("def f():\n    from gcs.app import create_app\n    return create_app\n")
    gcs_file = tmp_path / "back.py"
    gcs_file.write_text("import swarm.lockstep\n")
    assert cycles(arrows({"swarm": [swarm_file], "gcs": [gcs_file]})) == ["gcs <-> swarm (back.py, late.py)"]


@pytest.mark.parametrize("package", PACKAGES)
def test_every_package_is_read(package: str) -> None:
    assert list((ROOT / package).rglob("*.py")), package
