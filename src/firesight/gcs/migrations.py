"""The store's schema migrations, applied in order by :meth:`Store.migrate` and recorded in
``schema_migrations``."""

from __future__ import annotations

from collections.abc import Callable

from . import incidents as _incidents

__all__ = ["MIGRATIONS"]


def _m1(dialect: str) -> list[str]:
    autoid = "INTEGER PRIMARY KEY AUTOINCREMENT" if dialect == "sqlite" else "BIGSERIAL PRIMARY KEY"
    return [
        """CREATE TABLE tokens (
            name VARCHAR(128) PRIMARY KEY, token_hash CHAR(64) NOT NULL UNIQUE,
            role VARCHAR(16) NOT NULL, created_at DOUBLE PRECISION NOT NULL)""",
        """CREATE TABLE images (
            sha256 CHAR(64) PRIMARY KEY, mime VARCHAR(32) NOT NULL, width INTEGER NOT NULL,
            height INTEGER NOT NULL, size INTEGER NOT NULL,
            created_at DOUBLE PRECISION NOT NULL)""",
        """CREATE TABLE alarms (
            alarm_id VARCHAR(128) PRIMARY KEY, uav_id VARCHAR(128) NOT NULL,
            t DOUBLE PRECISION NOT NULL, kind VARCHAR(8) NOT NULL, uav_state VARCHAR(16) NOT NULL,
            status VARCHAR(16) NOT NULL DEFAULT 'new', status_by VARCHAR(128),
            status_at DOUBLE PRECISION, track_id BIGINT, x DOUBLE PRECISION, y DOUBLE PRECISION,
            sigma DOUBLE PRECISION, geo INTEGER NOT NULL DEFAULT 0, message TEXT NOT NULL,
            detections TEXT NOT NULL, received_at DOUBLE PRECISION NOT NULL,
            updated_at DOUBLE PRECISION NOT NULL)""",
        "CREATE INDEX alarms_updated_at ON alarms (updated_at)",
        """CREATE TABLE alarm_images (
            alarm_id VARCHAR(128) NOT NULL REFERENCES alarms (alarm_id),
            sha256 CHAR(64) NOT NULL REFERENCES images (sha256), idx INTEGER NOT NULL,
            PRIMARY KEY (alarm_id, sha256))""",
        """CREATE TABLE alarm_positions (
            alarm_id VARCHAR(128) NOT NULL REFERENCES alarms (alarm_id),
            t DOUBLE PRECISION NOT NULL, x DOUBLE PRECISION NOT NULL, y DOUBLE PRECISION NOT NULL,
            sigma DOUBLE PRECISION, PRIMARY KEY (alarm_id, t))""",
        f"""CREATE TABLE state_changes (
            id {autoid}, alarm_id VARCHAR(128) NOT NULL REFERENCES alarms (alarm_id),
            status VARCHAR(16) NOT NULL, changed_by VARCHAR(128) NOT NULL,
            changed_at DOUBLE PRECISION NOT NULL, note TEXT NOT NULL)""",
        """CREATE TABLE uav_positions (
            uav_id VARCHAR(128) NOT NULL, t DOUBLE PRECISION NOT NULL, x DOUBLE PRECISION NOT NULL,
            y DOUBLE PRECISION NOT NULL, alt DOUBLE PRECISION, geo INTEGER NOT NULL DEFAULT 0,
            PRIMARY KEY (uav_id, t))""",
    ]


def _m2(dialect: str) -> list[str]:
    return ["ALTER TABLE alarms ADD COLUMN evidence_urls TEXT NOT NULL DEFAULT '[]'"]


def _m3(dialect: str) -> list[str]:
    return [
        "ALTER TABLE tokens ADD COLUMN uav_id VARCHAR(128)",
        # existing uav tokens are bound to the vehicle of their own name
        "UPDATE tokens SET uav_id = name WHERE role = 'uav'",
        """CREATE TABLE health_probe (
            station VARCHAR(128) PRIMARY KEY, at DOUBLE PRECISION NOT NULL)""",
    ]


MIGRATIONS: list[tuple[int, str, Callable[[str], list[str]]]] = [
    (1, "initial schema", _m1),
    (2, "evidence URLs (MAVLink CAMERA_IMAGE_CAPTURED)", _m2),
    (3, "uav tokens bound to one uav_id; health write probe", _m3),
    (4, "incidents: alarms of one fire grouped", _incidents.migration),
]
"""``(version, description, statements(dialect))``, applied in order by :meth:`Store.migrate`."""


