"""The API fuzzed from its own OpenAPI schema with schemathesis: no request gets a 5xx."""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

schemathesis = pytest.importorskip("schemathesis")

from firesight.gcs.server import ServerSettings, create_app  # noqa: E402
from firesight.gcs.store import AlarmUpload, Store  # noqa: E402

from .conftest import jpeg  # noqa: E402

_DIR = Path(__import__("tempfile").mkdtemp(prefix="fs-fuzz-"))
_STORE = Store(_DIR / "fuzz.db")
_TOKEN = _STORE.create_token("fuzz-op", "operator")
_SHA = _STORE.put_image(jpeg(0))[0]
_STORE.upsert_alarm(AlarmUpload("a-1", "uav-1", 1.0, position=(1.0, 2.0), images=[_SHA]))
_STORE.set_status("a-1", "confirmed", "fuzz-op")
APP = create_app(_STORE, ServerSettings(allowed_hosts=["testserver", "localhost"]))
schema = schemathesis.openapi.from_asgi("/openapi.json", APP)
# the live event stream never ends by design; it is tested in test_api.py
schema = schema.exclude(path="/api/v1/events")


@schema.parametrize()
@settings(max_examples=25, deadline=None, suppress_health_check=list(HealthCheck))
def test_no_server_errors(case) -> None:  # type: ignore[no-untyped-def]
    for headers in ({"Authorization": f"Bearer {_TOKEN}"}, {}):
        response = case.call(headers=headers)
        assert response.status_code < 500, (case.method, case.path, response.status_code,
                                            response.text[:300])



def test_no_server_errors_postgresql(pg_store: Store) -> None:
    """The same fuzzing on a PostgreSQL store (stricter types: NUL, BIGINT, …)."""
    from hypothesis import given

    token = pg_store.create_token("fuzz-op", "operator")
    sha = pg_store.put_image(jpeg(0))[0]
    pg_store.upsert_alarm(AlarmUpload("a-1", "uav-1", 1.0, position=(1.0, 2.0), images=[sha]))
    app = create_app(pg_store, ServerSettings(allowed_hosts=["testserver", "localhost"]))
    pg = schemathesis.openapi.from_asgi("/openapi.json", app).exclude(path="/api/v1/events")
    n = 0
    for result in pg.get_all_operations():
        op = result.ok()

        @given(case=op.as_strategy())
        @settings(max_examples=10, deadline=None, suppress_health_check=list(HealthCheck))
        def fuzz(case) -> None:  # type: ignore[no-untyped-def]
            response = case.call(headers={"Authorization": f"Bearer {token}"})
            assert response.status_code < 500, (case.method, case.path, response.status_code,
                                                response.text[:300])

        fuzz()
        n += 1
    assert n == 19  # every operation of the schema but the event stream
