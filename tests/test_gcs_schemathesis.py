"""schemathesis against the app's own OpenAPI: no 500s, no response that breaks the schema.

The schema is the app's `openapi()`; every operation is fuzzed over real HTTP on loopback
(uvicorn), with the token and without it, bounded to a few dozen examples per operation.
(schemathesis' lazy `from_fixture` loader does not run under pytest 9, so the schema is
built from the app itself and the served URL is passed to each call.)
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
import schemathesis
from conftest import examples
from gcs_support import ServedApp
from hypothesis import HealthCheck, settings

from gcs.app import create_app
from gcs.settings import GcsSettings

TOKEN = "schemathesis-token"
SPEC = create_app(GcsSettings(), token=TOKEN).openapi()
schema = schemathesis.openapi.from_dict(SPEC)
# Request-acceptance checks are off, for reasons outside this app's control:
# - positive_data_acceptance: scenario rules JSON Schema cannot state (drop ids within the
#   count, assemble needs a launch, custom shapes need offsets) and YAML bodies typed as text
#   make "schema-valid" uploads that are rightly refused with 422;
# - negative_data_rejection: station.scenario's models validate in pydantic's lax mode, so e.g.
#   `false` for a float is coerced to 0.0 and accepted where the JSON Schema says number.
# Every response check stays on: no 500s, documented status codes, response schemas,
# content types and headers.
NOT_APPLICABLE = [schemathesis.checks.positive_data_acceptance, schemathesis.checks.negative_data_rejection]


@pytest.fixture(scope="module")
def served(tmp_path_factory: pytest.TempPathFactory) -> Iterator[ServedApp]:
    data_dir: Path = tmp_path_factory.mktemp("gcs-fuzz")
    app = create_app(GcsSettings(data_dir=data_dir, max_body_bytes=64 * 1024), token=TOKEN)
    with ServedApp(app) as served:
        yield served


def test_every_route_is_in_the_schema() -> None:
    paths = set(SPEC["paths"])
    assert {
        "/api/scenarios",
        "/api/scenarios/{scenario_id}",
        "/api/scenarios/{scenario_id}/start",
        "/api/aircraft",
        "/api/aircraft/{aircraft_id}",
        "/api/aircraft/{aircraft_id}/tlog",
        "/api/tlogs.zip",
        "/api/commands/formation",
        "/api/commands/avoid",
        "/api/commands/drop",
        "/api/commands/faults",
        "/api/commands/{command_id}",
        "/api/commands/{command_id}/plan",
        "/healthz",
        "/metrics",
        "/",
    } <= paths


@schema.parametrize()
@settings(max_examples=examples(15), deadline=None, suppress_health_check=list(HealthCheck))
def test_no_server_errors_or_schema_violations(case: schemathesis.Case, served: ServedApp) -> None:
    case.call_and_validate(
        base_url=served.url, headers={"Authorization": f"Bearer {TOKEN}"}, excluded_checks=NOT_APPLICABLE
    )


@schema.parametrize()
@settings(max_examples=examples(3), deadline=None, suppress_health_check=list(HealthCheck))
def test_without_token_nothing_breaks(case: schemathesis.Case, served: ServedApp) -> None:
    case.call_and_validate(base_url=served.url, excluded_checks=NOT_APPLICABLE)
