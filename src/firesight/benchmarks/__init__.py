"""Benchmark suites for ``firesight bench`` / ``make bench``: one module per topic.

Each suite module exposes ``run(sizes: list[tuple[int, int]], frames: int) -> list[Row]``; add
it to :data:`SUITES` (one line). Rows are printed as one Markdown table per suite.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Row", "SUITES"]


@dataclass(frozen=True)
class Row:
    """One benchmark result: ``case`` at ``size`` took ``ms`` per frame (median)."""

    case: str
    size: str
    ms: float
    note: str = ""

    @property
    def fps(self) -> float:
        return 1e3 / self.ms if self.ms > 0 else float("inf")


SUITES: dict[str, str] = {
    "colour": "firesight.benchmarks.colour:run",
    "motion": "firesight.benchmarks.motion:run",
    "smoke": "firesight.benchmarks.smoke:run",
    "ir": "firesight.benchmarks.infrared:run",
    "ir-real": "firesight.benchmarks.infrared_real:run",
    "uav": "firesight.benchmarks.uav:run",
    "learned": "firesight.benchmarks.learned:run",
}
"""Suite name → ``"module:function"``."""
