"""YOLO folders of camera frame sequences: one video per camera, in frame order, no reset."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from firesight.cli import main
from firesight.eval.datasets import YoloSequenceClip, open_dataset
from firesight.io.sequences import camera_frame, camera_sequences, group_by_camera
from firesight.methods.registry import register_method
from firesight.pipeline.detector import Detector
from firesight.types import Detection, Frame, FrameResult
from tests.conftest import require_data
from tests.eval import fixtures as fx
from tests.eval.test_runner import strip_timing

CALLS: list[tuple[str, str, int]] = []
"""What :class:`Recorder` saw: ``("reset", "", 0)`` or ``("frame", name, frames since reset)``."""


class Recorder(Detector):
    """A motion-only test detector: the box of the pixels that changed since the previous frame
    (nothing on a first frame), recording every call in :data:`CALLS`."""

    name = "test-recorder"
    modality = "thermal"
    kind = "fire"

    def __init__(self) -> None:
        self.prev: np.ndarray | None = None
        self.seen = 0

    def reset(self) -> None:
        CALLS.append(("reset", "", 0))
        self.prev, self.seen = None, 0

    def process(self, frame: Frame) -> FrameResult:
        CALLS.append(("frame", frame.name, self.seen))
        grey = frame.image[..., 0].astype(np.int16)
        mask = np.zeros(grey.shape, bool)
        if self.prev is not None and self.prev.shape == grey.shape:
            mask = grey != self.prev
        self.prev, self.seen = grey, self.seen + 1
        dets: tuple[Detection, ...] = ()
        if mask.any():
            ys, xs = np.nonzero(mask)
            box = (int(xs.min()), int(ys.min()), int(np.ptp(xs) + 1), int(np.ptp(ys) + 1))
            dets = (Detection("fire", 1, box, int(mask.sum())),)
        return FrameResult(frame, mask, dets)


register_method("test-recorder", lambda config: Recorder())


def test_camera_frame_names() -> None:
    assert camera_frame("A35_12") == ("A35", 12)
    assert camera_frame("Lepton-3") == ("Lepton", 3)
    assert camera_frame("0007") == ("", 7)
    assert camera_frame("house") is None
    paths = [Path(n) for n in ("Tau_2.jpeg", "A35_10.jpeg", "A35_9.jpeg", "Tau_1.jpeg", "x.jpeg")]
    assert {k: [p.name for p in v] for k, v in group_by_camera(paths).items()} == {
        "": ["x.jpeg"], "A35": ["A35_9.jpeg", "A35_10.jpeg"], "Tau": ["Tau_1.jpeg", "Tau_2.jpeg"]}


def _pngs(folder: Path, names_sizes: list[tuple[str, tuple[int, int]]]) -> list[Path]:
    out = []
    for name, (h, w) in names_sizes:
        fx.write_png_mk(folder / name, np.zeros((h, w), np.uint8))
        out.append(folder / name)
    return out


def test_what_is_not_a_sequence(tmp_path: Path) -> None:
    ok = _pngs(tmp_path / "ok", [(f"cam_{k}.png", (8, 8)) for k in (1, 2, 4)])
    assert list(camera_sequences(ok)) == ["cam"]                     # one missing frame: fine
    assert camera_sequences(ok + _pngs(tmp_path, [("house.png", (8, 8))])) is None  # no number
    assert camera_sequences(ok + _pngs(tmp_path, [("cam_3.png", (9, 8))])) is None  # size change
    assert camera_sequences(_pngs(tmp_path / "s", [("cam_1.png", (8, 8)),
                                                   ("cam_9.png", (8, 8))])) is None  # sparse
    assert camera_sequences(ok + _pngs(tmp_path, [("solo_1.png", (8, 8))])) is None  # 1 frame
    assert camera_sequences(ok + _pngs(tmp_path, [("cam-1.png", (8, 8))])) is None   # frame twice


def test_two_cameras_give_two_sequences_in_name_order(tmp_path: Path) -> None:
    site = fx.thermal_cameras(tmp_path)
    ds = open_dataset(tmp_path / "thermal-cams")
    assert [c.name for c in ds.clips] == ["site/Big", "site/Small"]
    for c, (cam, ((h, w), n)) in zip(ds.clips, fx.CAMERAS.items(), strict=True):
        assert isinstance(c, YoloSequenceClip) and c.sequential and c.camera == cam
        assert c.layout == "yolo-boxes" and c.describe()["camera"] == cam
        s = list(c.samples("thermal"))
        assert [x.name for x in s] == [f"{cam}_{k}" for k in range(1, n + 1)]
        assert {x.image.shape[:2] for x in s} == {(h, w)}
        assert [x.t for x in s] == pytest.approx([k / c.fps for k in range(n)])
    assert not ds.issues
    # --stills: the same folder is one clip of independent images
    (still,) = open_dataset(site, sequences=False).clips
    assert not still.sequential and len(still) == 11


def test_single_camera_keeps_the_folder_name(tmp_path: Path) -> None:
    fx.thermal_boxes(tmp_path)                      # cam_0..cam_2, one size per site
    ds = open_dataset(tmp_path / "thermal-boxes")
    assert [c.name for c in ds.clips] == ["site-a", "site-b"]
    assert all(c.sequential for c in ds.clips)


def test_partial_raw16_is_not_mixed_into_a_sequence(tmp_path: Path) -> None:
    d = fx.thermal_boxes(tmp_path) / "site-a"
    (d / "raw16" / "cam_1.tiff").unlink()
    (c,) = open_dataset(d).clips
    assert all(x.ir.dtype == np.uint8 for x in c.samples("thermal"))
    assert any("raw thermal files for 2 of 3" in i.problem for i in c.issues)


def _entries(out: Path) -> dict[str, dict]:
    doc = json.loads((out / "metrics.json").read_text())
    return {e["clip"]: e for e in doc["entries"]}


def test_motion_method_sees_previous_frames_and_is_reset_between_cameras(tmp_path: Path) -> None:
    fx.thermal_cameras(tmp_path)
    CALLS.clear()
    out = tmp_path / "out"
    assert main(["eval", str(tmp_path / "thermal-cams"), "--methods", "test-recorder", "--out",
                 str(out), "--scheduler", "serial", "--no-progress"]) == 0
    frames = [(name, seen) for what, name, seen in CALLS if what == "frame"]
    assert frames == [(f"{cam}_{k}", k - 1) for cam, (_, n) in fx.CAMERAS.items()
                      for k in range(1, n + 1)]          # a fresh detector per camera
    assert not [c for c in CALLS if c[0] == "reset"]     # never reset inside a sequence
    by = _entries(out)
    for cam, (_, n) in fx.CAMERAS.items():
        box = by[f"site/{cam}"]["box"]
        assert box["hits"] == n - 1 and box["labels"] == n and box["false_boxes"] == 0
        assert by[f"site/{cam}"]["sequential"] and "alarm" in by[f"site/{cam}"]
    # as stills every image is the first of its sequence: reset before each, nothing found
    CALLS.clear()
    assert main(["eval", str(tmp_path / "thermal-cams"), "--methods", "test-recorder", "--out",
                 str(tmp_path / "stills"), "--scheduler", "serial", "--no-progress",
                 "--stills"]) == 0
    assert [c[0] for c in CALLS] == ["reset", "frame"] * 11
    (only,) = _entries(tmp_path / "stills").values()
    assert only["box"]["hits"] == 0 and not only["sequential"]


def test_ir_sequences_serial_equals_dask(tmp_path: Path) -> None:
    distributed = pytest.importorskip("distributed")
    fx.thermal_cameras(tmp_path)
    common = [str(tmp_path / "thermal-cams"), "--methods", "ir,ir-otsu", "--no-progress"]
    assert main(["eval", *common, "--out", str(tmp_path / "serial"),
                 "--scheduler", "serial"]) == 0
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=":0") as cluster:
        assert main(["eval", *common, "--out", str(tmp_path / "dask"),
                     "--scheduler", cluster.scheduler_address]) == 0
    a = json.loads((tmp_path / "serial" / "metrics.json").read_text())
    b = json.loads((tmp_path / "dask" / "metrics.json").read_text())
    assert len(a["entries"]) == 4 and strip_timing(a) == strip_timing(b)


@pytest.mark.realdata
def test_real_flame_t_sites_are_camera_sequences() -> None:
    ds = open_dataset(require_data("thermal-boxes"))
    counts = {c.name: len(c) for c in ds.clips}
    assert counts == {f"flame-t-point-{s}/{cam}": n for s, ns in
                      (("a", (120, 120, 120)), ("b", (137, 138, 139)), ("c", (160, 160, 160)),
                       ("d", (120, 120, 120)))
                      for cam, n in zip(("A35", "Lepton", "Tau"), ns, strict=True)}
    assert all(c.sequential for c in ds.clips)
    a35 = next(c for c in ds.clips if c.name == "flame-t-point-b/A35")
    assert a35.entries[0][0].name == "A35_121.jpeg" and a35.entries[-1][0].name == "A35_260.jpeg"
