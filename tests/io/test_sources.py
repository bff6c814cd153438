"""Sources and bad input: missing files, empty folders, non-images, corrupt frames, streams."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from firesight.errors import FrameError, InputError, SourceError
from firesight.io import FolderSource, VideoSource, open_source, read_image
from firesight.io.sinks import write_png
from firesight.synth import render_clip
from firesight.types import Frame


def write_frames(folder: Path, n: int = 5, size: tuple[int, int] = (32, 48)) -> np.ndarray:
    clip = render_clip(n_frames=n, size=size, fire_start=0)
    folder.mkdir(parents=True, exist_ok=True)
    for k, img in enumerate(clip.frames):
        write_png(folder / f"{k + 1}.png", img)
    return clip.frames


def test_folder_source_reads_rgb_in_natural_order(tmp_path):
    frames = write_frames(tmp_path / "f", n=12)
    src = open_source(tmp_path / "f", fps=10)
    got = list(src)
    assert len(src) == 12 and [f.name for f in got] == [str(k) for k in range(1, 13)]
    np.testing.assert_array_equal(got[0].image, frames[0])  # RGB, not BGR
    assert got[3].t == pytest.approx(0.3) and got[3].index == 3


def test_folder_with_frames_subfolder_is_read(tmp_path):
    write_frames(tmp_path / "clip" / "frames", n=3)
    src = open_source(tmp_path / "clip")
    assert len(src) == 3 and src.name == "clip"


def test_missing_source_names_it(tmp_path):
    with pytest.raises(SourceError, match="nowhere.mp4"):
        open_source(tmp_path / "nowhere.mp4")


def test_empty_folder(tmp_path):
    (tmp_path / "empty").mkdir()
    with pytest.raises(SourceError, match="no image files"):
        open_source(tmp_path / "empty")


def test_non_image_file_among_frames_strict_and_lenient(tmp_path):
    write_frames(tmp_path / "f", n=4)
    (tmp_path / "f" / "3.png").write_text("not an image")
    (tmp_path / "f" / "notes.txt").write_text("ignored: not an image extension")
    with pytest.raises(FrameError, match="3.png"):
        list(open_source(tmp_path / "f"))
    src = open_source(tmp_path / "f", skip_bad=True)
    assert [f.name for f in src] == ["1", "2", "4"] and src.bad_frames == 1


def test_frame_of_other_size_starts_a_new_sequence(tmp_path):
    from firesight.methods.colour import ColourDetector
    from firesight.pipeline.run import run_detection

    write_frames(tmp_path / "f", n=4)
    write_png(tmp_path / "f" / "3.png", np.zeros((10, 10, 3), np.uint8))
    frames = list(FolderSource(tmp_path / "f"))
    assert [f.shape for f in frames] == [(32, 48), (32, 48), (10, 10), (32, 48)]

    class Counting(ColourDetector):
        resets = 0

        def reset(self):
            Counting.resets += 1
            super().reset()

    summary = run_detection(FolderSource(tmp_path / "f"), Counting(), progress=False)
    assert summary.frames == 4 and summary.sequences == 3 and Counting.resets == 2
    assert "3 sequences" in summary.line()


def test_unsupported_file_type(tmp_path):
    p = tmp_path / "x.csv"
    p.write_text("a,b")
    with pytest.raises(SourceError, match="unsupported"):
        open_source(p)


def test_read_image_rejects_garbage(tmp_path):
    p = tmp_path / "bad.jpg"
    p.write_bytes(b"\x00\x01garbage")
    with pytest.raises(SourceError, match="bad.jpg"):
        read_image(p)


def _write_video(path: Path, frames: np.ndarray, fps: float = 20) -> None:
    h, w = frames.shape[1:3]
    vw = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), fps, (w, h))
    for f in frames:
        vw.write(cv2.cvtColor(f, cv2.COLOR_RGB2BGR))
    vw.release()


def test_video_source_reads_all_frames(tmp_path):
    clip = render_clip(n_frames=15, size=(64, 96), fire_start=0)
    _write_video(tmp_path / "v.avi", clip.frames)
    src = VideoSource(tmp_path / "v.avi")
    got = list(src)
    assert len(got) == 15 and got[-1].name == "000014"
    assert got[1].t == pytest.approx(1 / 20)
    assert np.abs(got[5].image.astype(int) - clip.frames[5]).mean() < 12  # MJPG, RGB order


def test_corrupt_video_file(tmp_path):
    p = tmp_path / "broken.mp4"
    p.write_bytes(b"\x00" * 1000)
    with pytest.raises(SourceError, match="broken.mp4"):
        open_source(p)


def test_frame_validation_is_typed():
    with pytest.raises(InputError, match="uint8"):
        Frame(np.zeros((4, 4, 3), np.float32), 0, 0.0, "x")
    with pytest.raises(InputError, match="RGB"):
        Frame(np.zeros((4, 4), np.uint8), 0, 0.0, "x")


def test_corrupt_frame_mid_video_strict_and_lenient(tmp_path):
    clip = render_clip(n_frames=10, size=(64, 96), fire_start=0)
    path = tmp_path / "v.avi"
    _write_video(path, clip.frames, fps=10)
    data = bytearray(path.read_bytes())
    # MJPG stores one JPEG per frame: wipe the 5th frame's JPEG start (SOI marker FF D8).
    soi = [i for i in range(len(data) - 1) if data[i] == 0xFF and data[i + 1] == 0xD8]
    assert len(soi) == 10
    data[soi[4]:soi[4] + 400] = bytes(400)
    bad = tmp_path / "bad.avi"
    bad.write_bytes(bytes(data))
    with pytest.raises(FrameError, match="bad.avi: frame 4"):
        list(VideoSource(bad))
    src = VideoSource(bad, skip_bad=True)
    got = list(src)
    assert len(got) == 9 and src.bad_frames == 1
    assert [f.name for f in got][3:5] == ["000003", "000005"]
