"""Suite ``ir-real`` of ``firesight bench`` on the real thermal frames (skips without
../shared/data): one row per method and case, each with its CPU time, detections and per-stage
times (no speed is asserted — speed goes in the benchmark's table, not in a test)."""

from __future__ import annotations

import re

from firesight.benchmarks import infrared_real


def test_ir_real_rows_carry_cpu_and_stage_times(shared_data, monkeypatch):
    monkeypatch.setenv("FIRESIGHT_DATA", str(shared_data))
    rows = infrared_real.run([], 3)
    names = [r.case for r in rows]
    assert "ir-learned — FLAME-T c A35 upscaled" in names
    learned = next(r for r in rows if r.case == "ir-learned — FLAME-T c A35 upscaled")
    assert learned.size == "640x512" and learned.ms > 0
    note = learned.note
    assert re.search(r"cpu \d+\.\d+ ms", note)
    for stage in ("candidates", "flow", "features", "verify", "grow", "blobs"):
        assert re.search(rf"{stage} \d+\.\d+", note), (stage, note)
