"""Documents from outside, read with bounds: YAML alias bombs, deep nesting and huge integers
are refused with one line (a 422 over REST, an error line from `swarm plan` or `swarm sweep`),
never a 500, a RecursionError or gigabytes of expansion."""

from __future__ import annotations

import json
from pathlib import Path

import httpx
import pytest
from gcs_support import ServedApp

from gcs.app import create_app
from gcs.settings import AircraftEndpoint, GcsSettings
from station.documents import MAX_DEPTH, MAX_INT, DocumentError, load_json, load_yaml
from station.scenario import ScenarioError, load_scenario

TOKEN = "documents-token"
AUTH = {"Authorization": f"Bearer {TOKEN}"}


def alias_bomb(levels: int = 9) -> str:
    """The billion laughs in YAML: each level a list of nine aliases of the one before."""
    lines = ["a0: &a0 [{center: [0, 0], radius_m: 1}]"]
    for k in range(1, levels + 1):
        refs = ", ".join([f"*a{k - 1}"] * 9)
        lines.append(f"a{k}: &a{k} [{refs}]")
    return "name: bomb\n" + "\n".join(lines) + "\n"


def deep_yaml(depth: int) -> str:
    return "name: deep\nx: " + "[" * depth + "]" * depth + "\n"


def deep_json(depth: int) -> str:
    return '{"name": "deep", "x": ' + "[" * depth + "]" * depth + "}"


HUGE = "9" * 5000


@pytest.mark.parametrize(
    ("text", "why"),
    [
        (alias_bomb(), "aliases"),
        (deep_yaml(MAX_DEPTH + 1), "nested deeper"),
        (deep_yaml(100_000), "nested deeper"),
        (f"name: big\nn: {HUGE}\n", "too large"),
        (f"name: big\nn: {MAX_INT + 1}\n", "too large"),
        ("name: [unclosed\n", "not valid YAML at line"),
    ],
    ids=["alias bomb", "depth over the bound", "depth 100000", "5000 digits", "2^53 + 1", "syntax"],
)
def test_yaml_beyond_the_bounds_is_refused_with_why(text: str, why: str) -> None:
    with pytest.raises(DocumentError, match=why):
        load_yaml(text)


@pytest.mark.parametrize(
    ("text", "why"),
    [
        (deep_json(MAX_DEPTH + 1), "nested deeper"),
        (deep_json(100_000), "nested deeper"),
        ('{"n": ' + HUGE + "}", "too large"),
        ('{"n": ' + str(-MAX_INT - 1) + "}", "too large"),
        ('{"n": ', "not valid JSON at line 1"),
    ],
    ids=["depth over the bound", "depth 100000", "5000 digits", "-2^53 - 1", "syntax"],
)
def test_json_beyond_the_bounds_is_refused_with_why(text: str, why: str) -> None:
    with pytest.raises(DocumentError, match=why):
        load_json(text)


def test_what_people_write_is_read_as_before() -> None:
    text = "name: ok\nanchored: &a {x: 1}\nlist: [1, 2.5, -3, true, null, 'text']\n"
    assert load_yaml(text) == {"name": "ok", "anchored": {"x": 1}, "list": [1, 2.5, -3, True, None, "text"]}
    nested = deep_json(MAX_DEPTH - 1)
    assert load_json(nested) == json.loads(nested)
    assert load_yaml(f"n: {MAX_INT}\n") == {"n": MAX_INT}


def test_a_scenario_file_with_an_alias_bomb_is_one_error_line(tmp_path: Path) -> None:
    path = tmp_path / "bomb.yaml"
    path.write_text(alias_bomb(), encoding="utf-8")
    with pytest.raises(ScenarioError, match=r"bomb\.yaml: YAML aliases are not accepted \(line 3\)"):
        load_scenario(path)


def test_rest_answers_422_to_every_body_bomb(tmp_path: Path) -> None:
    settings = GcsSettings(data_dir=tmp_path, aircraft=[AircraftEndpoint(id=1)])
    bodies = [
        (alias_bomb().encode(), "application/yaml"),
        (deep_yaml(100_000).encode(), "application/yaml"),
        (deep_json(100_000).encode(), "application/json"),
        (('{"name": "n", "x": ' + HUGE + "}").encode(), "application/json"),
        (f"name: n\nx: {HUGE}\n".encode(), "application/yaml"),
    ]
    with ServedApp(create_app(settings, token=TOKEN)) as served, httpx.Client(base_url=served.url) as client:
        for body, media in bodies:
            got = client.post("/api/scenarios", content=body, headers={**AUTH, "content-type": media})
            assert got.status_code == 422, got.text
            assert got.json()["detail"][0]["loc"] == ["body"]
        assert client.get("/api/scenarios").json() == []  # nothing stored
        assert client.get("/healthz").status_code == 200  # and it still serves
