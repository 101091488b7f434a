"""The installed package finds its own data, never through the working directory."""

from __future__ import annotations

import os
import subprocess
import sys

import jsbsim_models


def test_jsbsim_root_is_inside_the_package() -> None:
    assert jsbsim_models.ROOT.is_absolute()
    assert (jsbsim_models.ROOT / "__init__.py").is_file()


def test_swarm_cli_help_runs_from_any_directory(tmp_path: os.PathLike[str]) -> None:
    out = subprocess.run(
        [sys.executable, "-m", "swarm", "--help"], cwd=tmp_path, capture_output=True, text=True
    )
    assert out.returncode == 0, out.stderr
    assert "swarm" in out.stdout


def test_the_test_extra_brings_the_sweep_extra() -> None:
    """`scripts/test` installs `.[test]`: the sweep tests need Ray and pyarrow from it."""
    import tomllib
    from pathlib import Path

    project = tomllib.loads((Path(__file__).resolve().parents[1] / "pyproject.toml").read_text())["project"]
    extras = project["optional-dependencies"]
    assert f"{project['name']}[sweep]" in extras["test"]
    assert {d.split(">")[0].split("[")[0] for d in extras["sweep"]} == {"ray", "pyarrow"}
