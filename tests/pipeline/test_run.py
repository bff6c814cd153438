"""The detection loop: Ctrl-C stops cleanly with outputs flushed; streams skip bad frames."""

from __future__ import annotations

import json

import numpy as np
import pytest

from firesight.io.sinks import JsonlSink, MaskSink
from firesight.io.sources import Source, StreamSource
from firesight.methods.colour import ColourDetector
from firesight.pipeline.run import run_detection
from firesight.synth import render_clip
from firesight.types import Frame


class ListSource(Source):
    def __init__(self, frames):
        super().__init__()
        self.frames = frames
        self.name = "list"

    def __len__(self):
        return len(self.frames)

    def __iter__(self):
        yield from self.frames


class InterruptingDetector(ColourDetector):
    def __init__(self, stop_at: int):
        super().__init__()
        self.stop_at = stop_at

    def process(self, frame):
        if frame.index == self.stop_at:
            raise KeyboardInterrupt
        return super().process(frame)


def frames(n: int = 8) -> list[Frame]:
    clip = render_clip(n_frames=n, size=(48, 64), fire_start=0)
    return [Frame(img, k, k / 25, f"{k:04d}", "list") for k, img in enumerate(clip.frames)]


def test_ctrl_c_stops_after_current_frame_with_outputs_flushed(tmp_path):
    sinks = [JsonlSink(tmp_path / "d.jsonl"), MaskSink(tmp_path / "m")]
    summary = run_detection(ListSource(frames()), InterruptingDetector(5), sinks, progress=False)
    assert summary.interrupted and summary.frames == 5
    lines = (tmp_path / "d.jsonl").read_text().splitlines()
    assert [json.loads(x)["frame"] for x in lines] == [0, 1, 2, 3, 4]
    assert len(list((tmp_path / "m").glob("*.png"))) == 5
    assert "interrupted" in summary.line()


def test_summary_counts_alarms_and_tracks(tmp_path):
    summary = run_detection(ListSource(frames(12)), ColourDetector(), progress=False)
    assert summary.frames == 12 and summary.first_alarm_frame is not None
    assert summary.tracks and summary.fps > 0


class FakeCapture:
    """Stands in for cv2.VideoCapture: a scripted sequence of (ok, image) reads."""

    def __init__(self, reads):
        self.reads = list(reads)

    def isOpened(self):
        return True

    def get(self, prop):
        return 25.0

    def read(self):
        return self.reads.pop(0) if self.reads else (False, None)

    def release(self):
        pass


def test_stream_skips_and_counts_bad_frames(monkeypatch):
    good = np.zeros((8, 8, 3), np.uint8)
    reads = [(True, good), (False, None), (True, np.zeros((0,), np.uint8)), (True, good),
             (True, good)]
    monkeypatch.setattr("cv2.VideoCapture", lambda target: FakeCapture(reads))
    src = StreamSource("rtsp://127.0.0.1/none", reconnect_after=100, max_frames=3)
    got = list(src)
    assert len(got) == 3 and src.bad_frames == 2
    assert [f.index for f in got] == [0, 1, 2]


def test_stream_reconnects_then_gives_up(monkeypatch):
    opened = []

    def factory(target):
        opened.append(target)
        return FakeCapture([(False, None)] * 3)

    monkeypatch.setattr("cv2.VideoCapture", factory)
    monkeypatch.setattr("time.sleep", lambda s: None)
    src = StreamSource("rtsp://127.0.0.1/none", reconnect_after=3, max_reconnects=2)
    assert list(src) == []
    assert len(opened) == 3 and src.bad_frames == 9


@pytest.mark.parametrize("n", [1])
def test_single_frame_source(tmp_path, n):
    summary = run_detection(ListSource(frames(n)), ColourDetector(), progress=False)
    assert summary.frames == 1 and summary.first_alarm_frame is None


def test_stills_reset_the_detector_before_every_image():
    """With ``stills`` each image is judged alone: the same burning frames that alarm as a
    video (the alarm needs persistence over frames) never alarm as stills, and every image
    is its own sequence."""
    video = run_detection(ListSource(frames(12)), ColourDetector(), progress=False)
    assert video.first_alarm_frame is not None and video.sequences == 1
    stills = run_detection(ListSource(frames(12)), ColourDetector(), progress=False,
                           stills=True)
    assert stills.frames == 12 and stills.first_alarm_frame is None
    assert stills.sequences == 12 and "stills" in stills.line()
