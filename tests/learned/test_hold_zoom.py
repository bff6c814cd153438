"""The zoom pass where the hold points (``[learned] fire_verifier_hold_zoom``,
:mod:`firesight.learned.zoom`): windows around the held region's small weak pieces rerun
enlarged, the maximum of the two maps kept there and nowhere else."""

from __future__ import annotations

import numpy as np
import pytest

from firesight.config import Config
from firesight.config.presets import with_settings
from firesight.errors import ConfigError
from firesight.learned.runtime import Probabilities
from firesight.learned.zoom import ZOOM_FACTOR, ZOOM_MIN_HALF, ZOOM_WINDOWS, zoom_held, zoom_windows
from firesight.methods.learned import LearnedDetector
from firesight.types import Frame


class _Network:
    """Stands in for the network: fire probability ``value`` everywhere, calls recorded."""

    def __init__(self, value: float = 0.9):
        self.value = value
        self.calls: list[tuple[tuple[int, ...], float]] = []

    def probabilities(self, image, classes=None, scale=1.0, **_):
        self.calls.append((image.shape, scale))
        return Probabilities({"fire": np.full(image.shape[:2], self.value, np.float32)}, {})


def _map(h: int = 200, w: int = 300) -> np.ndarray:
    p = np.zeros((h, w), np.float32)
    p[50:54, 60:64] = 0.2  # a small weak piece (16 px)
    p[150:154, 250:254] = 0.2  # another, outside the held region below
    p[100:130, 100:130] = 0.2  # a large one (900 px)
    return p


def test_windows_are_around_small_weak_pieces_inside_the_held_region_only() -> None:
    p = _map()
    held = np.zeros(p.shape, bool)
    held[:140, :140] = True
    wins = zoom_windows(p, held, 0.1, 400)
    assert wins == [
        (52 - ZOOM_MIN_HALF, 52 + ZOOM_MIN_HALF, 62 - ZOOM_MIN_HALF, 62 + ZOOM_MIN_HALF)
    ]  # not the large piece, not the one outside
    assert len(zoom_windows(p, held, 0.1, 1000)) == 2  # the large one too
    assert zoom_windows(p, held, 0.3, 400) == []  # below the seed
    assert zoom_windows(p, np.zeros_like(held), 0.1, 400) == []  # nothing held
    edge = np.zeros_like(p)
    edge[0:3, 0:3] = 0.5  # a window at the corner is clipped to the frame
    assert zoom_windows(edge, held, 0.1, 400) == [(0, 1 + ZOOM_MIN_HALF, 0, 1 + ZOOM_MIN_HALF)]


def test_at_most_the_largest_windows_are_kept() -> None:
    p = np.zeros((100, 400), np.float32)
    for k in range(ZOOM_WINDOWS + 3):  # pieces of growing size 1 … 11 px wide
        p[10:12, 30 * k : 30 * k + k + 1] = 0.5
    wins = zoom_windows(p, np.ones(p.shape, bool), 0.1, 400)
    assert len(wins) == ZOOM_WINDOWS
    centres = [(x0 + x1) // 2 for _, _, x0, x1 in wins]
    assert centres[0] > centres[-1]  # the largest (rightmost) piece first


def test_the_zoomed_map_is_the_maximum_inside_the_windows_and_p_is_not_touched() -> None:
    p = _map()
    before = p.copy()
    held = np.zeros(p.shape, bool)
    held[:140, :140] = True
    net = _Network(0.9)
    out = zoom_held(net, np.zeros((*p.shape, 3), np.uint8), p, held, 0.1, 400)  # type: ignore[arg-type]
    assert np.array_equal(p, before)
    y0, y1, x0, x1 = zoom_windows(p, held, 0.1, 400)[0]
    assert (out[y0:y1, x0:x1] == np.float32(0.9)).all()
    rest = np.ones(p.shape, bool)
    rest[y0:y1, x0:x1] = False
    assert np.array_equal(out[rest], p[rest])
    assert net.calls == [((y1 - y0, x1 - x0, 3), ZOOM_FACTOR)]
    # a lower zoomed probability never lowers the map
    out = zoom_held(_Network(0.0), np.zeros((*p.shape, 3), np.uint8), p, held, 0.1, 400)  # type: ignore[arg-type]
    assert np.array_equal(out, p)
    # no window: the same array back, the network not run
    idle = _Network()
    assert (
        zoom_held(
            idle,
            np.zeros((*p.shape, 3), np.uint8),
            p,
            np.zeros_like(held),
            0.1,  # type: ignore[arg-type]
            400,
        )
        is p
    )
    assert idle.calls == []


def test_the_detector_zooms_only_on_video_with_a_held_region() -> None:
    """A still (the detector reset before it) never has a held region: no zoom stage; on a
    clip with a flame the stage appears once the flame is verified, and only when on."""
    from firesight.synth import render_clip

    clip = render_clip(8)
    for zoom in (0.1, 0.0):
        det = LearnedDetector(
            with_settings(
                Config(),
                {
                    "learned": {
                        "fire_verifier": "shipped",
                        "fire_verifier_hold": 0.3,
                        "fire_verifier_hold_zoom": zoom,
                        "fire_verifier_hold_zoom_max_area": 10_000,
                    }
                },
            ),
            ("fire",),
        )
        r = [
            det.process(Frame(np.asarray(f), k, k / 25, "clip")) for k, f in enumerate(clip.frames)
        ]
        zoomed = ["network/zoom" in x.timings for x in r]
        assert not zoomed[0]  # nothing held before the first frame
        assert any(zoomed) == (zoom > 0)
        stills = []
        for k, f in enumerate(clip.frames):
            det.reset()
            stills.append("network/zoom" in det.process(Frame(np.asarray(f), k, 0.0, "s")).timings)
        assert not any(stills)


@pytest.mark.parametrize(
    "key,value",
    [
        ("fire_verifier_hold_zoom", 1.0),
        ("fire_verifier_hold_zoom", -0.1),
        ("fire_verifier_hold_zoom_max_area", 0),
    ],
)
def test_out_of_range_zoom_settings_are_refused_naming_the_key(key: str, value) -> None:
    with pytest.raises(ConfigError, match=key):
        with_settings(Config(), {"learned": {key: value}})
