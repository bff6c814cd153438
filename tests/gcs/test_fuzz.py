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
APP = create_app(_STORE, ServerSettings())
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
