"""Bearer-token check for every mutating route (constant-time compare; 401 otherwise)."""

from __future__ import annotations

import hmac
from typing import Annotated

from fastapi import Depends, HTTPException, status
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer

from gcs.state import GcsDep

bearer_scheme = HTTPBearer(auto_error=False, description="The ground station token (SWARM_GCS_TOKEN)")


def token_matches(presented: str, expected: str) -> bool:
    """Compare in constant time so the token cannot be guessed byte by byte from timings."""
    return hmac.compare_digest(presented.encode(), expected.encode())


def require_token(
    gcs: GcsDep,
    credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(bearer_scheme)],
) -> None:
    if credentials is None or credentials.scheme.lower() != "bearer":
        raise HTTPException(
            status.HTTP_401_UNAUTHORIZED, "missing bearer token", headers={"WWW-Authenticate": "Bearer"}
        )
    if not token_matches(credentials.credentials, gcs.token):
        raise HTTPException(
            status.HTTP_401_UNAUTHORIZED, "invalid bearer token", headers={"WWW-Authenticate": "Bearer"}
        )


Authorized = Depends(require_token)
