"""Tiny datasets laid out like ``../shared/data``, built in a temporary folder."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np

from firesight.io.sinks import write_png
from firesight.synth import render_clip


def _jpg(path: Path, rgb: np.ndarray) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    img = cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR) if rgb.ndim == 3 else rgb
    cv2.imwrite(str(path), img)


def frame_mask_clip(folder: Path, n: int = 12, seed: int = 0, fire_start: int = 3) -> np.ndarray:
    """``frames/0001.jpg`` + ``masks/0001.png``; returns the masks."""
    clip = render_clip(n_frames=n, size=(64, 96), seed=seed, fire_start=fire_start)
    (folder / "frames").mkdir(parents=True)
    (folder / "masks").mkdir()
    for k in range(n):
        write_png(folder / "frames" / f"{k + 1:04d}.png", clip.frames[k])
        write_png(folder / "masks" / f"{k + 1:04d}.png", clip.masks[k].astype(np.uint8) * 255)
    return clip.masks


def visible_fire_video(root: Path, clips: int = 3, n: int = 12) -> Path:
    d = root / "visible-fire-video"
    for c in range(clips):
        frame_mask_clip(d / f"clip-{c + 1:02d}", n=n, seed=c, fire_start=2 + c)
    return d


def image_masks(root: Path, n: int = 3) -> Path:
    d = root / "smoke-masks" / "set"
    clip = render_clip(n_frames=n, size=(48, 48), fire_start=0)
    for k in range(n):
        _jpg(d / "images" / f"im{k}.jpg", clip.frames[k])
        write_png_mk(d / "masks" / f"im{k}.png", clip.masks[k].astype(np.uint8) * 255)
    return d


def write_png_mk(path: Path, img: np.ndarray) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    write_png(path, img)


def thermal_boxes(root: Path) -> Path:
    """Two sites in YOLO layout, one with raw16; labels class 1 = fire, 0 = hot object."""
    base = root / "thermal-boxes"
    for site, raw in (("site-a", True), ("site-b", False)):
        d = base / site
        for k in range(3):
            img = np.full((40, 50), 30, np.uint8)
            img[10:20, 20:30] = 250
            _jpg(d / "images" / f"cam_{k}.jpeg", img)
            lines = ["1 0.5 0.375 0.2 0.25"]           # fire box x 20–30, y 10–20
            if k == 1:
                lines.append("0 0.1 0.1 0.1 0.1")      # a hot non-fire object
            (d / "labels").mkdir(parents=True, exist_ok=True)
            (d / "labels" / f"cam_{k}.txt").write_text("\n".join(lines) + "\n")
            if raw:
                (d / "raw16").mkdir(exist_ok=True)
                cv2.imwrite(str(d / "raw16" / f"cam_{k}.tiff"),
                            (img.astype(np.uint16) * 40 + 1000))
    return base


def furg(root: Path, n: int = 10) -> Path:
    """A video + FURG XML; the XML also labels one frame past the end of the video."""
    d = root / "visible-fire-boxes" / "house"
    d.mkdir(parents=True)
    clip = render_clip(n_frames=n, size=(64, 96), fire_start=0)
    w = cv2.VideoWriter(str(d / "video.avi"), cv2.VideoWriter_fourcc(*"MJPG"), 10, (96, 64))
    for f in clip.frames:
        w.write(cv2.cvtColor(f, cv2.COLOR_RGB2BGR))
    w.release()
    entries = []
    for k in range(n + 1):
        ys, xs = np.nonzero(clip.masks[min(k, n - 1)])
        box = f"{xs.min()} {ys.min()} {xs.max() - xs.min() + 1} {ys.max() - ys.min() + 1}"
        ann = f"<annotations><_>\n        {box}</_></annotations>" if k % 4 else "<annotations/>"
        entries.append(f"  <_><frameNumber>{k}</frameNumber>\n    {ann}</_>")
    xml = ("<?xml version=\"1.0\"?>\n<opencv_storage>\n<fileName>house.mp4</fileName>\n"
           "<frameRate>10</frameRate>\n<frameWidth>96</frameWidth>\n<frameHeight>64</frameHeight>"
           "\n<frames>\n" + "\n".join(entries) + "</frames>\n</opencv_storage>\n")
    (d / "boxes.xml").write_text(xml)
    return d


def via(root: Path) -> Path:
    d = root / "smoke-polygons" / "fesb" / "train"
    d.mkdir(parents=True)
    recs = {}
    for k in range(3):
        img = np.full((40, 60, 3), 120, np.uint8)
        _jpg(d / f"image_{k:05d}.jpg", img)
        size = (d / f"image_{k:05d}.jpg").stat().st_size
        recs[f"image_{k:05d}.jpg{size}"] = {
            "filename": f"image_{k:05d}.jpg", "size": size, "file_attributes": {},
            "regions": [{"shape_attributes": {"name": "polygon",
                                              "all_points_x": [10, 30, 30, 10],
                                              "all_points_y": [5, 5, 25, 25]},
                         "region_attributes": {}}]}
    (d / "via_region_data.json").write_text(json.dumps(recs))
    return d


def class_folders(root: Path) -> Path:
    d = root / "image-labels" / "set"
    clip = render_clip(n_frames=4, size=(48, 64), fire_start=0)
    for k in range(2):
        _jpg(d / "fire" / f"f{k}.jpg", clip.frames[k])
        _jpg(d / "nofire" / f"n{k}.jpg", np.full((48, 64, 3), (40, 90, 40), np.uint8))
    return d


def triplets(root: Path) -> Path:
    d = root / "uav-rgb-thermal"
    for k, with_mask in ((1, True), (2, False)):
        t = d / f"uav-{k:05d}"
        clip = render_clip(n_frames=1, size=(32, 40), fire_start=0)
        _jpg(t / "rgb.jpg", clip.frames[0])
        temp = np.full((32, 40), 20.0, np.float32)
        temp[8:16, 10:20] = 400.0
        cv2.imwrite(str(t / "temperature_c.tiff"), temp)
        view = np.repeat((temp / 400 * 255).astype(np.uint8)[..., None], 3, 2)
        _jpg(t / "thermal.jpg", view)
        if with_mask:
            write_png(t / "thermal_mask.png", (temp > 300).astype(np.uint8) * 255)
    return d


def all_layouts(root: Path) -> Path:
    visible_fire_video(root, clips=2, n=8)
    image_masks(root)
    thermal_boxes(root)
    furg(root)
    via(root)
    class_folders(root)
    triplets(root)
    return root


CAMERAS = {"Big": ((48, 64), 6), "Small": ((30, 40), 5)}
"""Camera name → ((height, width), frames) of :func:`thermal_cameras`."""


def thermal_cameras(root: Path, seed: int = 0) -> Path:
    """One YOLO site whose ``images/`` mixes two fixed "cameras" of different sizes, named
    ``<camera>_<frame>.png`` like FLAME-T, frames written out of order; a hot spot of random
    texture (a flickering fire) under a class-1 box in every frame, a static hot square under a
    class-0 box."""
    rng = np.random.default_rng(seed)
    d = root / "thermal-cams" / "site"
    (d / "labels").mkdir(parents=True)
    for cam, ((h, w), n) in CAMERAS.items():
        for k in reversed(range(1, n + 1)):          # write order must not matter
            img = np.full((h, w), 40, np.uint8)
            fy, fx_, s = h // 2 - 4, w // 2 - 4, 8
            img[fy:fy + s, fx_:fx_ + s] = rng.integers(150, 256, (s, s))
            img[2:8, 2:8] = 230                          # static hot object
            write_png_mk(d / "images" / f"{cam}_{k}.png", img)
            fire = f"1 {(fx_ + s / 2) / w:.6f} {(fy + s / 2) / h:.6f} {s / w:.6f} {s / h:.6f}"
            hot = f"0 {5 / w:.6f} {5 / h:.6f} {6 / w:.6f} {6 / h:.6f}"
            (d / "labels" / f"{cam}_{k}.txt").write_text(f"{fire}\n{hot}\n")
    return d
