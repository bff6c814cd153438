"""Shared fixtures: the real-data folder (``../shared/data``) and small synthetic clips."""

from __future__ import annotations

import importlib.util
import os
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest
from hypothesis import settings

# Property tests explore new random examples on every developer run; CI (`.ci/run` sets
# FIRESIGHT_CI=1) runs the same derandomised examples each time, so a landing is not decided
# by the draw. A failure found locally becomes a known-answer test.
settings.register_profile("ci", derandomize=True, print_blob=True)
if os.environ.get("FIRESIGHT_CI"):
    settings.load_profile("ci")

REPO = Path(__file__).resolve().parents[1]
SHARED_DATA = Path(os.environ.get("FIRESIGHT_DATA", REPO.parent / "shared" / "data"))


def require_data(*parts: str) -> Path:
    """The path under the shared data folder, or skip the test saying why."""
    p = SHARED_DATA.joinpath(*parts)
    if not p.exists():
        pytest.skip(f"real data not available: {p} is absent (CI provides ../shared/data)")
    return p


def load_script(name: str) -> ModuleType:
    """``scripts/<name>.py`` imported as a module (the scripts are not a package)."""
    spec = importlib.util.spec_from_file_location(name, REPO / "scripts" / f"{name}.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture
def shared_data() -> Path:
    return require_data()


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(1234)


def solid(rgb: tuple[int, int, int], h: int = 4, w: int = 4) -> np.ndarray:
    """A uint8 H×W×3 image of one colour."""
    return np.broadcast_to(np.array(rgb, np.uint8), (h, w, 3)).copy()
