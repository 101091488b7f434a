"""Nothing a scenario says becomes YAML of the generated compose file: a name (or path) with a
newline stays inside its comment line, and the file parses to the same keys as always."""

from __future__ import annotations

from pathlib import Path

import yaml

from station.scenario import default_scenario
from swarm.compose import ComposeOptions, compose_text

HOSTILE = "demo\ninclude:\n  - /etc/evil.yml\nx-evil: 1\r\n#"


def test_a_name_with_newlines_cannot_write_yaml(tmp_path: Path) -> None:
    scenario = default_scenario(2).model_copy(update={"name": HOSTILE})
    text = compose_text(scenario, ComposeOptions(), f"swarm compose --scenario {tmp_path}/a\nb.yaml")
    parsed = yaml.safe_load(text)
    assert set(parsed) == {"x-swarm", "services", "secrets", "volumes", "networks"}
    assert "include" not in text.replace("\\ninclude", "")  # only inside the escaped comment
    header = text.splitlines()[0]
    assert header.startswith("# fixedwing-swarm") and "\\ninclude:" in header
    assert all(
        line == "" or line.startswith(("#", " ", "x-", "services", "secrets", "volumes", "networks"))
        for line in text.splitlines()
    )
