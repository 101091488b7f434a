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
