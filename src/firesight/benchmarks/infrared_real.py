"""Speed of the IR methods on *real* thermal frames (suite ``ir-real``): the synthetic frames of
:mod:`firesight.benchmarks.infrared` have a few hot objects; a real cluttered site has dozens of
candidates per frame, which is what the per-candidate stages (features, verifier, growth,
tracking) pay for.

Cases (each skipped with a note when ``../shared/data`` — or ``$FIRESIGHT_DATA`` — is absent):

- ``FLAME-T c A35``: the first frames of camera A35 of the most cluttered dev site (≈ 130
  candidates per frame for ``ir-learned``), at its own 320×256 and upscaled to 640×512 (the
  target resolution; bilinear — same scene, 4× the pixels);
- ``airborne FLIR``: the first frames of ``thermal-video/airborne-flir-fire.mp4`` (640×480);
- ``FLAME 3 °C still``: a radiometric 640×512 UAV still, repeated (stills: no history).

Each row is the median per-frame time of ``detector.process`` over the frames in order (the
first frame, which has no history, is not timed), as ``firesight detect`` runs them, its median
CPU time, and the median wall time of each stage (``FrameResult.timings``).
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import cv2
import numpy as np

from ..ir.thermal import gray_to_rgb, read_thermal
from ..methods.registry import make_detector
from ..types import Frame
from . import Row

__all__ = ["run", "data_root", "METHODS"]

METHODS = ("ir-learned", "ir-plus", "ir")


def data_root() -> Path:
    return Path(os.environ.get("FIRESIGHT_DATA", "../shared/data"))


def _frames_site(root: Path, n: int, size: tuple[int, int] | None) -> list[Frame]:
    folder = root / "thermal-boxes" / "flame-t-point-c" / "images"
    from ..io.sequences import group_by_camera
    from ..io.sources import list_frames

    files = group_by_camera(list_frames(folder)).get("A35", [])[:n]
    out = []
    for k, p in enumerate(files):
        a = read_thermal(p)
        if size is not None:
            a = cv2.resize(a, (size[1], size[0]), interpolation=cv2.INTER_LINEAR)
        out.append(Frame(gray_to_rgb(a), k, k / 25.0, p.stem, "bench", ir=a))
    return out


def _frames_video(root: Path, n: int) -> list[Frame]:
    cap = cv2.VideoCapture(str(root / "thermal-video" / "airborne-flir-fire.mp4"))
    out = []
    while len(out) < n:
        ok, img = cap.read()
        if not ok:
            break
        a = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
        out.append(Frame(gray_to_rgb(a), len(out), len(out) / 25.0, f"{len(out)}", "bench",
                         ir=a))
    cap.release()
    return out


def _frames_still(root: Path, n: int) -> list[Frame]:
    p = root / "uav-rgb-thermal" / "flame3-wilamette-00001" / "temperature_c.tiff"
    if not p.is_file():
        return []
    t = read_thermal(p)
    view = gray_to_rgb(np.zeros(t.shape, np.uint8))
    return [Frame(view, k, 0.0, f"{k}", "bench", ir=t) for k in range(n)]


def _time(method: str, frames: list[Frame], still: bool
          ) -> tuple[float, float, float, dict[str, float]]:
    """Median wall and CPU ms per frame, mean detections per frame, median wall ms per stage
    (``FrameResult.timings``)."""
    det = make_detector(method)
    det.process(frames[0])
    wall, cpu, dets = [], [], []
    stages: dict[str, list[float]] = {}
    for f in frames[1:]:
        if still:
            det.reset()
        t0, c0 = time.perf_counter(), time.process_time()
        res = det.process(f)
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
        dets.append(len(res.detections))
        for k, v in res.timings.items():
            stages.setdefault(k, []).append(v)
    per_stage = {k: float(np.median(v)) * 1e3 for k, v in stages.items()}
    return (float(np.median(wall)) * 1e3, float(np.median(cpu)) * 1e3, float(np.mean(dets)),
            per_stage)


def run(sizes: list[tuple[int, int]], frames: int) -> list[Row]:
    """``sizes`` is ignored (the frames are real); ``frames`` per case (≥ 3)."""
    root = data_root()
    n = max(3, frames)
    if not root.is_dir():
        return [Row("real thermal frames", "-", 0.0, f"skipped: {root} absent")]
    cases = [("FLAME-T c A35", _frames_site(root, n + 1, None), False),
             ("FLAME-T c A35 upscaled", _frames_site(root, n + 1, (512, 640)), False),
             ("airborne FLIR", _frames_video(root, n + 1), False),
             ("FLAME 3 °C still", _frames_still(root, n + 1), True)]
    rows = []
    for name, fr, still in cases:
        if len(fr) < 2:
            rows.append(Row(name, "-", 0.0, "skipped: frames absent"))
            continue
        h, w = fr[0].ir.shape[:2]
        for m in METHODS:
            wall, cpu, dets, stages = _time(m, fr, still)
            per = ", ".join(f"{k} {v:.2f}" for k, v in stages.items() if v >= 0.05)
            rows.append(Row(f"{m} — {name}", f"{w}x{h}", wall,
                            f"cpu {cpu:.2f} ms, {dets:.1f} detections/frame; stages (ms): {per}"))
    return rows
