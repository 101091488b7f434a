"""Scenario uploads: YAML or JSON bytes in, a validated scenario (name, dump, origin, overlay) out.

Parsing is pure: `parse_scenario_bytes` turns the body into a mapping and `validate_scenario`
runs it through the one scenario schema. Errors come back as pydantic-style error lists
(`loc` naming the field), which the route returns as a 422.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from pydantic import ValidationError

from station.documents import DocumentError, load_json, load_yaml
from station.scenario import Origin, Scenario, ScenarioError, parse_scenario

JSON_TYPES = ("application/json",)
YAML_TYPES = ("application/yaml", "application/x-yaml", "text/yaml", "text/x-yaml", "text/plain")


class ScenarioInputError(ValueError):
    """The body is not a scenario; `errors` is a list of {loc, msg, type} like pydantic's."""

    def __init__(self, errors: list[dict[str, Any]]) -> None:
        super().__init__("; ".join(f"{'.'.join(map(str, e['loc']))}: {e['msg']}" for e in errors))
        self.errors = errors


@dataclass(slots=True, frozen=True)
class ValidatedScenario:
    name: str
    data: dict[str, Any]  # the schema's JSON dump, what the store keeps
    origin: Origin
    overlay: dict[str, Any]  # area and obstacles of its avoid commands, for the map
    scenario: Scenario  # the model itself, for the timeline


def _error(loc: tuple[str | int, ...], msg: str, kind: str) -> ScenarioInputError:
    return ScenarioInputError([{"loc": ["body", *loc], "msg": msg, "type": kind}])


def parse_scenario_bytes(body: bytes, content_type: str) -> dict[str, Any]:
    """Decode a JSON or YAML body (by content type; YAML when unknown, JSON being YAML too)."""
    media = content_type.split(";")[0].strip().lower()
    try:
        text = body.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise _error((), f"body is not UTF-8: {exc.reason}", "value_error.encoding") from exc
    try:
        data = load_json(text) if media in JSON_TYPES else load_yaml(text)
    except DocumentError as exc:
        raise _error((), f"body: {exc}", "parse") from None
    if not isinstance(data, dict):
        raise _error((), "a scenario must be a mapping (object) at the top level", "type_error.mapping")
    return data


def validate_scenario(data: dict[str, Any]) -> ValidatedScenario:
    """Validate with the scenario schema; the overlay lists every avoid entry's area and
    obstacles, and the scenario's geofence (None without one)."""
    try:
        Scenario.model_validate(data)  # for the per-field error list
        scenario = parse_scenario(data, "body")  # the schema's own extra checks (finite numbers)
    except ValidationError as exc:
        raise ScenarioInputError(
            [{"loc": ["body", *e["loc"]], "msg": e["msg"], "type": e["type"]} for e in exc.errors()]
        ) from exc
    except ScenarioError as exc:
        raise _error((), str(exc), "value_error.scenario") from exc
    dumped = scenario.model_dump(mode="json")
    obstacles: list[Any] = []
    area = None
    for entry in dumped.get("timeline", []):
        if entry.get("command") == "avoid":
            area = entry.get("area")
            obstacles.extend(entry.get("obstacles", []))
    return ValidatedScenario(
        name=scenario.name,
        data=dumped,
        origin=scenario.origin,
        overlay={"area": area, "obstacles": obstacles, "geofence": dumped.get("geofence")},
        scenario=scenario,
    )
