"""Ground station (issue 8): the SQL store, HTTP API and dashboard, the UAV-side outbox client,
MAVLink emit/ingest, phone notifications and standard exports.

Modules: :mod:`.store` (SQL + content-addressed images), :mod:`.server` (FastAPI app, SSE,
dashboard in ``web/``), :mod:`.client` (durable outbox), :mod:`.mavlink`, :mod:`.notify`,
:mod:`.exports`, :mod:`.images` (upload checks), :mod:`.geo` (local metres ↔ lat/lon),
:mod:`.loadgen` (simulated UAV fleet).
"""
