"""Load: 50 concurrent simulated UAVs post 10,000 alarms with images over loopback."""

from __future__ import annotations

from pathlib import Path

import pytest
from sqlalchemy import text

from firesight.gcs.loadgen import fleet_uav_id, percentile, run_load
from firesight.gcs.store import Store

from .conftest import ARTIFACTS, live_server


@pytest.mark.slow
def test_fifty_uavs_ten_thousand_alarms(tmp_path: Path) -> None:
    srv = live_server(tmp_path)
    s = Store(srv.db)  # one bound uav token per simulated vehicle, as a real fleet has
    tokens = {fleet_uav_id(k): s.create_token(f"t-{k}", "uav", uav_id=fleet_uav_id(k))
              for k in range(50)}
    s.close()
    try:
        rep = run_load(srv.url, tokens, uavs=50, alarms=10_000, outbox_dir=tmp_path / "boxes",
                       timeout=500)
    finally:
        srv.stop()
    line = rep.line()
    print(line)
    ARTIFACTS.mkdir(exist_ok=True)
    (ARTIFACTS / "load-report.txt").write_text(line + "\n")
    assert rep.queued == 10_000 and rep.ok, line
    s = Store(srv.db)
    with s.engine.connect() as c:
        ids = [r[0] for r in c.execute(text("SELECT alarm_id FROM alarms"))]
        n_img = c.execute(text("SELECT COUNT(DISTINCT sha256) FROM alarm_images")).scalar()
    s.close()
    assert len(ids) == len(set(ids)) == 10_000  # none duplicated
    assert set(ids) == set(rep.alarm_ids)  # none lost
    assert n_img == 10_000  # every alarm's own image is stored
    assert len(rep.upload_latency) == 10_000
    assert percentile(rep.upload_latency, 95) < 10.0  # sanity bound, not a benchmark
    assert rep.dashboard_latency and percentile(rep.dashboard_latency, 95) < 5.0
