"""422 responses that are always valid JSON: validation errors with non-finite inputs made strings.

FastAPI's default handler echoes each error's `input`; an `Infinity` in a request would then
make the error response itself unserialisable (a 500). This handler keeps the same shape
(`{"detail": [{"loc", "msg", "type", "input"?, "ctx"?}]}`) with such values as text.
"""

from __future__ import annotations

import math
from typing import Any

from fastapi import Request
from fastapi.encoders import jsonable_encoder
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.status import HTTP_422_UNPROCESSABLE_CONTENT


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
