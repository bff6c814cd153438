"""The store's access tokens: random secrets stored as SHA-256, a role each, ``uav`` tokens bound
to one vehicle (:class:`TokenStore`, mixed into :class:`~.store.Store`)."""

from __future__ import annotations

import hashlib
import secrets
import time
from dataclasses import dataclass
from typing import Any

from sqlalchemy import text

from ..errors import InputError
from .store_base import ROLES, Conflict, valid_id

__all__ = ["TokenInfo", "TokenStore", "hash_token"]


@dataclass(frozen=True)
class TokenInfo:
    """Who a token belongs to and what it may do."""

    name: str
    role: str
    uav_id: str | None = None
    """The one vehicle a ``uav`` token may post as (``None`` for the other roles)."""

    def allows(self, role: str) -> bool:
        """True when this token's role includes ``role``."""
        return ROLES.index(self.role) >= ROLES.index(role)


def hash_token(token: str) -> str:
    return hashlib.sha256(token.encode("utf-8")).hexdigest()


class TokenStore:
    """Token methods of the store (needs ``engine`` and ``_write``)."""

    engine: Any
    _write: Any

    def create_token(self, name: str, role: str = "uav", uav_id: str | None = None) -> str:
        """Create a token for ``name`` and return it (shown once; only its hash is stored).

        A ``uav`` token is bound to one vehicle, ``uav_id`` (default: the token's name): it may
        upload only alarms and positions of that vehicle.
        """
        valid_id("token name", name)
        if role not in ROLES:
            raise InputError("role", f"must be one of {', '.join(ROLES)}, got {role!r}")
        if role == "uav":
            uav_id = valid_id("uav_id", uav_id or name)
        elif uav_id is not None:
            raise InputError("uav_id", "only uav tokens are bound to a vehicle")
        token = f"fs_{secrets.token_urlsafe(32)}"
        with self._write() as c:
            exists = c.execute(text("SELECT 1 FROM tokens WHERE name = :n"), {"n": name}).first()
            if exists:
                raise Conflict(f"token {name!r} exists (revoke it first)")
            c.execute(text("INSERT INTO tokens (name, token_hash, role, created_at, uav_id) "
                           "VALUES (:n, :h, :r, :t, :u)"),
                      {"n": name, "h": hash_token(token), "r": role, "t": time.time(),
                       "u": uav_id})
        return token

    def check_token(self, token: str | None) -> TokenInfo | None:
        """Who ``token`` belongs to, or ``None`` for a missing/unknown token."""
        if not token or len(token) > 200:
            return None
        with self.engine.connect() as c:
            row = c.execute(text("SELECT name, role, uav_id FROM tokens WHERE token_hash = :h"),
                            {"h": hash_token(token)}).first()
        return TokenInfo(row[0], row[1], row[2]) if row else None

    def list_tokens(self) -> list[dict[str, Any]]:
        """Token names, roles and creation times (never the secrets)."""
        with self.engine.connect() as c:
            rows = c.execute(text("SELECT name, role, created_at, uav_id FROM tokens "
                                  "ORDER BY name"))
            return [{"name": r[0], "role": r[1], "created_at": r[2], "uav_id": r[3]}
                    for r in rows]

    def revoke_token(self, name: str) -> bool:
        """Delete the token ``name``; True when it existed."""
        with self._write() as c:
            return c.execute(text("DELETE FROM tokens WHERE name = :n"), {"n": name}).rowcount > 0
