"""Error responses: 422s that are always valid JSON, and 405s with a complete Allow header.

FastAPI's default handler echoes each error's `input`; an `Infinity` in a request would then
make the error response itself unserialisable (a 500). This handler keeps the same shape
(`{"detail": [{"loc", "msg", "type", "input"?, "ctx"?}]}`) with such values as text.
"""

from __future__ import annotations

import math
import re
from typing import Any

from fastapi import Request
from fastapi.encoders import jsonable_encoder
from fastapi.exception_handlers import http_exception_handler
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse, Response
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.status import HTTP_405_METHOD_NOT_ALLOWED, HTTP_422_UNPROCESSABLE_CONTENT


def json_safe(value: Any) -> Any:
    """`value` with every NaN or infinity replaced by its text ("inf", "nan")."""
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, list):
        return [json_safe(v) for v in value]
    return value


async def validation_error(request: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, RequestValidationError)
    detail = json_safe(jsonable_encoder(exc.errors()))
    return JSONResponse({"detail": detail}, status_code=HTTP_422_UNPROCESSABLE_CONTENT)


async def http_error(request: Request, exc: Exception) -> Response:
    """FastAPI's HTTP error response, with a 405's Allow header listing every route on the path.

    Starlette names only the first route's methods when GET and POST of one path are two routes.
    """
    assert isinstance(exc, StarletteHTTPException)
    response = await http_exception_handler(request, exc)
    if exc.status_code == HTTP_405_METHOD_NOT_ALLOWED:
        allowed = allowed_methods(request.app.state.route_methods, request.url.path)
        if allowed:
            response.headers["Allow"] = ", ".join(sorted(allowed))
    return response


def route_methods(routes: list[Any]) -> list[tuple[re.Pattern[str], frozenset[str]]]:
    """(path regex, methods) of every HTTP route, for `allowed_methods`."""
    return [(r.path_regex, frozenset(r.methods)) for r in routes if getattr(r, "methods", None)]


def allowed_methods(index: list[tuple[re.Pattern[str], frozenset[str]]], path: str) -> set[str]:
    """Every method of every route whose path template matches `path`."""
    allowed: set[str] = set()
    for regex, methods in index:
        if regex.match(path):
            allowed |= methods
    return allowed
