"""Per-camera and per-site pooling of clip results (``metrics.json`` ``per_camera`` and
``per_site``; the report's "Per camera" and "Per site" tables).

A ``yolo-boxes`` folder of several cameras becomes one clip per camera, named
``<site>/<camera>`` (:func:`firesight.eval.datasets.yolo_clips`); each clip result carries its
``camera``. Here the frames of every clip of one camera *type* (e.g. ``Lepton``) are pooled
across sites, and those of one site across its cameras, with the same formulas as a dataset
summary (:func:`firesight.eval.scoring.summarise`): so the false boxes per frame of a camera type
is Σ false boxes / Σ frames over all its clips.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Sequence
from typing import Any

from .results import ClipResult, Json
from .scoring import summarise

__all__ = ["group_summaries", "site_of", "GROUP_COLUMNS", "group_rows"]


def site_of(result: ClipResult) -> str | None:
    """The site of a per-camera clip (``flame-t-point-a/A35`` → ``flame-t-point-a``)."""
    if not result.camera:
        return None
    return result.clip.rsplit("/", 1)[0] if "/" in result.clip else result.dataset


def group_summaries(results: Sequence[ClipResult], by: str) -> list[Json]:
    """Pooled summaries per (method, dataset, camera) (``by="camera"``) or per (method,
    dataset, site) (``by="site"``), for clips that have a camera; sorted."""
    if by not in ("camera", "site"):
        raise ValueError(f"by must be 'camera' or 'site', got {by!r}")
    groups: dict[tuple[str, str, str], list[ClipResult]] = defaultdict(list)
    for r in results:
        key = r.camera if by == "camera" else site_of(r)
        if key:
            groups[(r.method, r.dataset, str(key))].append(r)
    out = []
    for (m, d, k), rs in sorted(groups.items()):
        frames = [f for r in rs for f in r.frames]
        s = summarise(frames, sequential=False).to_json()
        s.update({"method": m, "dataset": d, by: k, "clips": len(rs)})
        out.append(s)
    return out


GROUP_COLUMNS = ("frames", "fire hit rate", "false boxes/frame", "distractor hit rate")


def group_rows(groups: Sequence[dict[str, Any]], by: str) -> list[list[str]]:
    """Table rows ``[method, dataset, camera/site, *GROUP_COLUMNS]`` of box-scored groups."""
    rows = []
    for g in groups:
        b = g.get("box")
        if not b:
            continue

        def f(v: Any, nd: int = 3) -> str:
            return "–" if v is None else f"{v:.{nd}f}"

        rows.append([g["method"], g["dataset"], g[by], str(b["frames"]), f(b["hit_rate"]),
                     f(b["false_boxes_per_frame"], 2), f(b.get("distractor_hit_rate"))])
    return rows
