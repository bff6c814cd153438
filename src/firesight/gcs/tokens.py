"""The store's access tokens: random secrets stored as SHA-256, a role each, ``uav`` tokens bound
to one vehicle (:class:`TokenStore`, mixed into :class:`~.store.Store`).

Known tokens are cached in memory for at most :data:`TOKEN_CACHE_S` seconds
(:class:`TokenCache`), so an upload does not cost a database query (and, in the server, a
thread hop) to authenticate. Revocation: a token revoked through the same :class:`Store` (the
serving process) stops working at once; one revoked by another process on the same database
(``firesight gcs token revoke`` while the station runs, another station on PostgreSQL) within
``TOKEN_CACHE_S`` seconds. Unknown tokens are never cached, so a new token works at once and
every wrong token still reaches the failed-token rate limit.
"""

from __future__ import annotations

import hashlib
import hmac
import secrets
import threading
import time
from collections import OrderedDict
from dataclasses import dataclass
from typing import Any

from sqlalchemy import text

from ..errors import InputError
from .store_base import ROLES, Conflict, valid_id

__all__ = ["TokenInfo", "TokenStore", "TokenCache", "hash_token", "TOKEN_CACHE_S"]

TOKEN_CACHE_S = 5.0
"""Longest time a token revoked by another process keeps working in a running station."""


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


class TokenCache:
    """Known tokens by their SHA-256, each for at most ``ttl_s`` seconds (``0``: no caching);
    at most ``max_entries`` (least recently used dropped first). Thread-safe.

    Lookups are by the token's SHA-256 (as in the database), so their timing tells nothing
    about the secret; the stored hash is compared again with :func:`hmac.compare_digest`.
    :meth:`forget` (revocation) also voids every lookup that was in flight when it ran, so a
    query that read a token just before its revocation cannot cache it afterwards."""

    def __init__(self, ttl_s: float = TOKEN_CACHE_S, max_entries: int = 4096,
                 clock: Any = time.monotonic):
        self.ttl_s, self.max_entries, self.clock = float(ttl_s), int(max_entries), clock
        self._entries: OrderedDict[str, tuple[float, str, TokenInfo]] = OrderedDict()
        self._lock = threading.Lock()
        self._generation = 0

    def get(self, digest: str) -> TokenInfo | None:
        """The cached owner of the token with this SHA-256 (``None``: not cached or expired)."""
        if self.ttl_s <= 0:
            return None
        with self._lock:
            hit = self._entries.get(digest)
            if hit is None:
                return None
            if self.clock() - hit[0] >= self.ttl_s:
                del self._entries[digest]
                return None
            self._entries.move_to_end(digest)
        return hit[2] if hmac.compare_digest(hit[1], digest) else None

    def stamp(self) -> tuple[float, int]:
        """Call before reading a token from the database; pass the result to :meth:`put`."""
        with self._lock:
            return self.clock(), self._generation

    def put(self, digest: str, info: TokenInfo, stamp: tuple[float, int]) -> None:
        """Remember ``info`` for the token hash ``digest`` as read from the database after
        :meth:`stamp` gave ``stamp``: it expires ``ttl_s`` after that time, and is not stored
        at all when a :meth:`forget` ran in between."""
        if self.ttl_s <= 0:
            return
        at, gen = stamp
        with self._lock:
            if gen != self._generation:
                return
            self._entries[digest] = (at, digest, info)
            self._entries.move_to_end(digest)
            while len(self._entries) > self.max_entries:
                self._entries.popitem(last=False)

    def forget(self, name: str | None = None) -> None:
        """Drop the entries of token ``name`` (all entries when ``None``)."""
        with self._lock:
            self._generation += 1
            if name is None:
                self._entries.clear()
                return
            for k in [k for k, (_, _, i) in self._entries.items() if i.name == name]:
                del self._entries[k]

    def __len__(self) -> int:
        return len(self._entries)


class TokenStore:
    """Token methods of the store (needs ``engine`` and ``_write``)."""

    engine: Any
    _write: Any
    token_cache: TokenCache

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
        """Who ``token`` belongs to, or ``None`` for a missing/unknown token (from the cache
        when it was checked in the last ``token_cache.ttl_s`` seconds, see the module doc)."""
        if not token or len(token) > 200:
            return None
        digest = hash_token(token)
        hit = self.token_cache.get(digest)
        if hit is not None:
            return hit
        return self._lookup_token(digest)

    def cached_token(self, token: str | None) -> tuple[bool, TokenInfo | None]:
        """``(True, owner)`` when ``token`` can be answered without the database (cached, or
        malformed: ``None``), else ``(False, None)``: call :meth:`check_token`."""
        if not token or len(token) > 200:
            return True, None
        hit = self.token_cache.get(hash_token(token))
        return (True, hit) if hit is not None else (False, None)

    def _lookup_token(self, digest: str) -> TokenInfo | None:
        stamp = self.token_cache.stamp()
        with self.engine.connect() as c:
            row = c.execute(text("SELECT name, role, uav_id FROM tokens WHERE token_hash = :h"),
                            {"h": digest}).first()
        if row is None:
            return None
        info = TokenInfo(row[0], row[1], row[2])
        self.token_cache.put(digest, info, stamp)
        return info

    def list_tokens(self) -> list[dict[str, Any]]:
        """Token names, roles and creation times (never the secrets)."""
        with self.engine.connect() as c:
            rows = c.execute(text("SELECT name, role, created_at, uav_id FROM tokens "
                                  "ORDER BY name"))
            return [{"name": r[0], "role": r[1], "created_at": r[2], "uav_id": r[3]}
                    for r in rows]

    def revoke_token(self, name: str) -> bool:
        """Delete the token ``name``; True when it existed."""
        try:
            with self._write() as c:
                return c.execute(text("DELETE FROM tokens WHERE name = :n"),
                                 {"n": name}).rowcount > 0
        finally:  # this process stops accepting it at once (others within TOKEN_CACHE_S)
            self.token_cache.forget(name)
