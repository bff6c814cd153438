"""What every part of the ground-station store shares: its errors (in the project's hierarchy,
:class:`~firesight.errors.FiresightError`), the id/URL validators, roles and limits."""

from __future__ import annotations

import re
from functools import lru_cache
from typing import Any

from sqlalchemy import TextClause, text

from ..errors import FiresightError, InputError

__all__ = ["StoreError", "StoreFull", "NotFound", "Conflict", "valid_id", "valid_sha256",
           "valid_evidence_url", "ROLES", "STATUSES", "MAX_IMAGE_BYTES", "one_line", "sql",
           "fast_sqlite"]

MAX_IMAGE_BYTES = 8 * 1024 * 1024
"""Default size limit of one evidence image."""

ROLES = ("viewer", "uav", "operator", "admin")
"""Token roles, each allowed what the ones before it are: read; + upload; + confirm/dismiss."""

STATUSES = ("new", "confirmed", "dismissed")
"""Operator status of an alarm."""

_ID = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._:-]{0,127}$")
_SHA = re.compile(r"^[0-9a-f]{64}$")


class StoreError(FiresightError):
    """A store operation failed."""


class StoreFull(StoreError):
    """The image folder's disk is full (nothing was stored)."""


class NotFound(StoreError):
    """No such alarm or image."""


class Conflict(StoreError):
    """The request contradicts what is stored (e.g. another UAV's alarm id)."""


def valid_id(kind: str, value: str) -> str:
    """``value`` if it is a safe identifier (letters, digits, ``._:-``, ≤ 128), else InputError."""
    if not isinstance(value, str) or not _ID.match(value):
        raise InputError(kind, "must be 1–128 characters of letters, digits and . _ : -")
    return value


def valid_evidence_url(value: str) -> str:
    """``value`` if it is an ``http``/``https`` URL with a host or a relative reference (no
    scheme, not ``//host``), else InputError: ``javascript:``, ``data:``, backslashes, control
    characters and white space are refused, so the dashboard can use it as a link."""
    from urllib.parse import urlsplit

    if not isinstance(value, str) or not value or len(value) > 300:
        raise InputError("evidence_urls", "must be a non-empty URL of at most 300 characters")
    if any(ch.isspace() or ord(ch) < 32 or ord(ch) == 127 or ch == "\\" for ch in value):
        raise InputError("evidence_urls", "white space, control characters and backslashes are "
                         "not allowed in a URL")
    try:
        u = urlsplit(value)
    except ValueError:
        raise InputError("evidence_urls", "not a URL") from None
    if u.scheme.lower() in ("http", "https") and u.netloc:
        return value
    if not u.scheme and not u.netloc and not value.startswith("//") \
            and ":" not in value.split("/", 1)[0]:
        return value
    raise InputError("evidence_urls", "only http://, https:// or relative links are allowed")


def valid_sha256(value: str) -> str:
    """``value`` if it is 64 lower-case hex digits, else InputError."""
    if not isinstance(value, str) or not _SHA.match(value):
        raise InputError("image id", "must be 64 lower-case hex digits (SHA-256)")
    return value


@lru_cache(maxsize=256)
def sql(statement: str) -> TextClause:
    """``text(statement)``, made once per statement: the upload path runs a dozen statements per
    alarm in the one writer, and parsing each ``text()`` anew costs ≈ 30 µs of it."""
    return text(statement)


def one_line(exc: BaseException) -> str:
    """The first line of an error message (SQLAlchemy appends SQL and a link on more lines)."""
    text_ = str(getattr(exc, "orig", None) or exc).strip().splitlines()
    return text_[0] if text_ else type(exc).__name__


class _RawResult:
    """What the store reads of a result (``rowcount``, ``first``, ``scalar``, ``all``,
    iteration), from a DBAPI cursor."""

    __slots__ = ("_cur",)

    def __init__(self, cur: Any):
        self._cur = cur

    @property
    def rowcount(self) -> int:
        return int(self._cur.rowcount)

    def first(self) -> Any:
        rows = self._cur.fetchall()  # all: a RETURNING statement is stepped to its end
        return rows[0] if rows else None

    def scalar(self) -> Any:
        row = self.first()
        return None if row is None else row[0]

    def all(self) -> list[Any]:
        return list(self._cur.fetchall())

    def __iter__(self) -> Any:
        return iter(self._cur.fetchall())


class _FastSqlite:
    """An SQLite connection of the store whose :func:`sql` statements run on the DBAPI
    connection itself — ``:name`` parameters are sqlite3's own — skipping SQLAlchemy's work per
    statement (≈ 10–18 µs each, a dozen statements per alarm in the one writer). Anything else
    (expanding ``IN`` lists, other clauses) goes through SQLAlchemy; both share the transaction."""

    __slots__ = ("_conn", "_raw", "dialect")

    def __init__(self, conn: Any):
        self._conn = conn
        self._raw = conn.connection.driver_connection
        self.dialect = conn.dialect

    def execute(self, stmt: Any, params: Any = None) -> Any:
        if isinstance(stmt, TextClause) and \
                not any(b.expanding for b in stmt._bindparams.values()):
            return _RawResult(self._raw.execute(stmt.text, params or {}))
        return self._conn.execute(stmt, params)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._conn, name)


def fast_sqlite(conn: Any) -> Any:
    """``conn`` for the store's hot write path: on SQLite a :class:`_FastSqlite` over it, on
    other databases ``conn`` itself."""
    return _FastSqlite(conn) if conn.dialect.name == "sqlite" else conn
