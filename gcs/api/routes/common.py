"""Shared route helpers: the documented error responses, and the command runner as a dependency."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import Depends
from starlette.requests import HTTPConnection

from gcs.api.models import ErrorOut, ValidationErrorsOut
from gcs.runner import CommandRunner

UNAUTHORIZED: dict[int | str, dict[str, Any]] = {
    401: {"model": ErrorOut, "description": "missing or bad token"}
}
TOO_LARGE: dict[int | str, dict[str, Any]] = {413: {"model": ErrorOut, "description": "body too large"}}
UNPARSEABLE: dict[int | str, dict[str, Any]] = {
    400: {"model": ErrorOut, "description": "the body is not decodable JSON"}
}
INVALID: dict[int | str, dict[str, Any]] = {
    422: {"model": ValidationErrorsOut, "description": "invalid input; loc names the field"}
}
NOT_FOUND: dict[int | str, dict[str, Any]] = {404: {"model": ErrorOut, "description": "no such id"}}
CONFLICT: dict[int | str, dict[str, Any]] = {
    409: {"model": ErrorOut, "description": "not possible in the command's present state"}
}


def get_runner(connection: HTTPConnection) -> CommandRunner:
    runner: CommandRunner = connection.app.state.runner
    return runner


RunnerDep = Annotated[CommandRunner, Depends(get_runner)]
