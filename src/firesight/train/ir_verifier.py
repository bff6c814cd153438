"""Training and validation of the ``ir-learned`` verifier (train time only; scikit-learn).

**Data** (:func:`collect`): every candidate of
:class:`~firesight.methods.ir_learned.IRLearnedDetector` (the same code path as at run time) on

- ``thermal-boxes/<site>/`` — each camera's frames in natural order through a fresh detector
  (history, flow); a candidate is *fire* (label 1) when its box hits the class-1 box as
  ``firesight eval`` counts a hit (IoU ≥ 0.1 or its centre inside the box,
  :func:`firesight.eval.metrics.match_boxes`), *hot* (a hard negative) when it hits a class-0
  box (vehicles, roofs, people) and not the fire, else *other*;
- ``uav-rgb-thermal/<id>/`` triplets (optional) — ``temperature_c.tiff`` as a °C still; a
  candidate is fire when ≥ half of its pixels are in ``thermal_mask.png``. The group is the
  FLAME 3 site (the id up to its number, e.g. ``flame3-sycan``).

**Validation leaves whole groups (sites) out** (:func:`leave_one_group_out`): a site's frames
are never in the training part of its own fold. The decision threshold is chosen only on
validation predictions (:func:`choose_threshold`): the lowest threshold whose pooled false
boxes per frame stays ≤ ``max_false`` on the out-of-fold predictions of the thermal-box sites,
i.e. the highest hit rate under that false-box budget.

**Protocol** (:func:`train`): (1) *nested* leave-one-site-out for the reported scores — for each
held-out site, the model is fitted on the other sites and its threshold chosen by an inner
leave-one-site-out over those same other sites; the held-out site's candidates are then scored
at that threshold (per site and per camera): the held-out site influences neither the trees nor
the threshold. (2) The shipped model is fitted on all sites, its threshold chosen on the
leave-one-site-out out-of-fold predictions over all sites.
"""

from __future__ import annotations

import json
import logging
import re
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..config import Config
from ..errors import InputError
from ..eval.datasets.yolo import read_yolo as _read_yolo_boxes
from ..eval.metrics import match_boxes
from ..io.sequences import group_by_camera
from ..io.sources import list_frames
from ..ir.features import FEATURE_NAMES
from ..ir.thermal import gray_to_rgb, read_thermal
from ..ir.verifier import TreeEnsemble, VerifierModel
from ..types import Frame

__all__ = ["CandidateData", "collect", "leave_one_group_out", "choose_threshold",
           "frame_scores", "train", "TrainResult", "CANDIDATE", "HYPER"]

log = logging.getLogger(__name__)

CANDIDATE = {"prominence": 12.0, "extent": 0.5, "min_area": 1}
"""Candidate settings (grey levels of the spot score; ``ir-plus`` keeps ≥ 30)."""

HYPER = {"max_iter": 150, "learning_rate": 0.1, "max_leaf_nodes": 15, "min_samples_leaf": 40,
         "l2_regularization": 1.0}
"""Fixed tree hyper-parameters (not tuned on any site)."""

ROLES = ("other", "hot", "fire")

ACCEPTED_KINDS = ("gray8", "celsius")
"""Input kinds every trained model accepts: the features are computed on the 8-bit intensity
A, and °C frames are normalised to A linearly (``ir.celsius_range``). A model trained on 8-bit
sites only is measured on the °C FLAME 3 stills (``docs/notes/infrared.md``). Raw counts stay
refused unless converted to °C (``ir.counts_to_kelvin``)."""


@dataclass
class CandidateData:
    """One row per candidate: ``x`` features, ``y`` (1 = fire), ``role`` (0 other, 1 hot,
    2 fire), ``group`` (site), ``camera``, ``frame`` (global frame id); per frame: its group,
    camera and whether it has a fire box (``frame_fire``; thermal-box frames only, stills of
    triplets are ``-1``)."""

    x: np.ndarray
    y: np.ndarray
    role: np.ndarray
    group: np.ndarray
    camera: np.ndarray
    frame: np.ndarray
    frame_group: np.ndarray
    frame_camera: np.ndarray
    frame_fire: np.ndarray
    sizes: set[tuple[int, int]] = field(default_factory=set)
    kinds: set[str] = field(default_factory=set)

    def subset_frames(self, groups: Sequence[str]) -> np.ndarray:
        return np.isin(self.frame_group, list(groups))



def read_yolo(path: Path, width: int, height: int) -> list[tuple[int, tuple[int, int, int, int]]]:
    """``[(cls, (x, y, w, h) px)]`` of a YOLO label file (no file: ``[]``), boxes snapped to the
    pixel grid as the IR protocols score them (:meth:`~firesight.eval.datasets.yolo.YoloBox.
    pixel_grid`)."""
    return [(b.cls, b.pixel_grid(width, height)) for b in _read_yolo_boxes(path, missing_ok=True)]

def candidate_model(candidate: dict[str, float] | None = None) -> VerifierModel:
    """A verifier with no trees, for collecting candidates (accepts any input)."""
    empty = TreeEnsemble(*(np.zeros(1, t) for t in (np.int32, np.float64, bool, np.int32,
                                                     np.int32, bool, np.float64)),
                         np.zeros(1, np.int32), 0.0, 0)
    return VerifierModel(empty, FEATURE_NAMES, 0.5, dict(candidate or CANDIDATE),
                         ("gray8", "counts", "celsius", "colormap"), (1, 1), (1 << 20, 1 << 20),
                         {})


def _hit_fire(box: tuple[int, int, int, int], fire: Sequence[tuple[int, int, int, int]]) -> bool:
    return bool(fire) and match_boxes([box], list(fire)).hits > 0


def _box_frames(site: Path) -> Iterator[tuple[str, list[Path]]]:
    yield from group_by_camera(list_frames(site / "images")).items()


def triplet_group(name: str) -> str:
    """The FLAME 3 site of a triplet id: ``flame3-sycan-00006`` → ``flame3-sycan``."""
    return re.sub(r"-\d+$", "", name)


def collect(box_sites: Sequence[Path], triplets: Sequence[Path] = (),
            config: Config | None = None, candidate: dict[str, float] | None = None,
            max_frames: int | None = None) -> CandidateData:
    """Candidate feature rows of the given thermal-box site folders and triplet folders
    (module docstring)."""
    from ..methods.ir_learned import IRLearnedDetector

    config = config or Config()
    model = candidate_model(candidate)
    xs, roles, groups, cams, frames = [], [], [], [], []
    f_group, f_cam, f_fire = [], [], []
    sizes: set[tuple[int, int]] = set()
    kinds: set[str] = set()
    fid = 0
    for site in box_sites:
        if not (site / "images").is_dir():
            raise InputError(str(site), "not a thermal-boxes site (no images/ folder)")
        for camera, files in _box_frames(site):
            det = IRLearnedDetector(config, model)
            for k, path in enumerate(files[:max_frames]):
                raw = read_thermal(path)
                tab = det.candidate_table(Frame(gray_to_rgb(raw), k, k / 25.0, path.stem,
                                                site.name, ir=raw))
                h, w = raw.shape
                sizes.add((h, w))
                kinds.add(tab.thermal.kind)
                labels = read_yolo(site / "labels" / f"{path.stem}.txt", w, h)
                fire = [b for c, b in labels if c == 1]
                hot = [b for c, b in labels if c == 0]
                for box in tab.candidates.boxes:
                    if _hit_fire(box, fire):
                        role = 2
                    elif hot and match_boxes([box], hot).hits:
                        role = 1
                    else:
                        role = 0
                    roles.append(role)
                xs.append(tab.features)
                n = tab.candidates.n
                groups += [site.name] * n
                cams += [camera] * n
                frames += [fid] * n
                f_group.append(site.name)
                f_cam.append(camera)
                f_fire.append(1 if fire else 0)
                fid += 1
    for folder in triplets:
        import cv2

        temp = read_thermal(folder / "temperature_c.tiff")
        mask_p = folder / "thermal_mask.png"
        if not mask_p.is_file():
            continue
        truth = cv2.imread(str(mask_p), cv2.IMREAD_GRAYSCALE) > 127
        det = IRLearnedDetector(config, model)
        tab = det.candidate_table(Frame(gray_to_rgb(np.zeros(temp.shape, np.uint8)), 0, 0.0,
                                        folder.name, folder.name, ir=temp))
        sizes.add(temp.shape[:2])
        kinds.add(tab.thermal.kind)
        c = tab.candidates
        n = c.n
        inside = np.bincount(c.labels[truth], minlength=n + 1)[1:]
        frac = inside / np.maximum(c.stats[:, 4], 1)
        roles += [2 if f >= 0.5 else 0 for f in frac]
        xs.append(tab.features)
        g = triplet_group(folder.name)
        groups += [g] * n
        cams += ["flame3"] * n
        frames += [fid] * n
        f_group.append(g)
        f_cam.append("flame3")
        f_fire.append(-1)
        fid += 1
    role = np.asarray(roles, np.int8)
    x = np.concatenate(xs) if xs else np.zeros((0, len(FEATURE_NAMES)), np.float32)
    return CandidateData(x, (role == 2).astype(np.int8), role, np.asarray(groups),
                         np.asarray(cams), np.asarray(frames, np.int64), np.asarray(f_group),
                         np.asarray(f_cam), np.asarray(f_fire, np.int8), sizes, kinds)


def leave_one_group_out(groups: np.ndarray, only: Sequence[str] | None = None
                        ) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """``[(held-out group, train indices, validation indices)]``, one fold per distinct group
    (or per group of ``only``): every row of the held-out group is in validation, none in
    training."""
    groups = np.asarray(groups)
    names = sorted(set(groups.tolist())) if only is None else list(only)
    out = []
    for g in names:
        val = np.flatnonzero(groups == g)
        train = np.flatnonzero(groups != g)
        out.append((g, train, val))
    return out


def frame_scores(data: CandidateData, proba: np.ndarray, threshold: float,
                 frame_sel: np.ndarray) -> dict[str, float]:
    """Box scores over the selected frames (``frame_sel`` bool over frames, thermal-box
    frames only) when the candidates with ``proba ≥ threshold`` are the detections: fire hit
    rate (labelled fire boxes hit), false boxes per frame (kept candidates hitting no fire
    box), and false boxes per frame on class-0 objects. Growth and the tracker's blob
    extraction are not applied (``firesight eval`` measures the full method)."""
    sel = frame_sel & (data.frame_fire >= 0)
    frames = np.flatnonzero(sel)
    kept = proba >= threshold
    in_sel = sel[data.frame]
    hit_frames = np.unique(data.frame[kept & in_sel & (data.role == 2)])
    n_fire = int((data.frame_fire[frames] == 1).sum())
    false = int((kept & in_sel & (data.role != 2)).sum())
    hot = int((kept & in_sel & (data.role == 1)).sum())
    nf = max(len(frames), 1)
    return {"frames": len(frames), "fire_frames": n_fire,
            "hit_rate": len(hit_frames) / n_fire if n_fire else float("nan"),
            "false_per_frame": false / nf, "hot_false_per_frame": hot / nf}


def choose_threshold(data: CandidateData, proba: np.ndarray, frame_sel: np.ndarray,
                     max_false: float = 0.5) -> float:
    """The lowest threshold (highest hit rate) whose pooled false boxes per frame over the
    selected frames is ≤ ``max_false`` (module docstring)."""
    sel = frame_sel & (data.frame_fire >= 0)
    rows = sel[data.frame] & np.isfinite(proba)  # rows of frames with a validation prediction
    p = proba[rows]
    neg = data.role[rows] != 2
    nf = max(int(sel.sum()), 1)
    cand = np.unique(np.concatenate([p, [1.0]]))
    # false boxes at threshold t = #{neg rows with p ≥ t}: decreasing in t
    negp = np.sort(p[neg])
    false = negp.size - np.searchsorted(negp, cand, side="left")
    ok = cand[false / nf <= max_false]
    return float(ok.min()) if ok.size else 1.0


def _fit(x: np.ndarray, y: np.ndarray, seed: int) -> Any:
    try:
        from sklearn.ensemble import HistGradientBoostingClassifier
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise InputError("firesight train ir", "needs scikit-learn: pip install "
                         "'firesight[train-ir]'") from exc
    from threadpoolctl import threadpool_limits

    model = HistGradientBoostingClassifier(early_stopping=False, random_state=seed, **HYPER)
    with threadpool_limits(1):  # one thread: deterministic, and fast on a shared machine
        return model.fit(x, y)


def _oof(data: CandidateData, rows: np.ndarray, groups: Sequence[str], seed: int) -> np.ndarray:
    """Out-of-fold P(fire) for ``rows`` (indices), leaving each of ``groups`` out in turn."""
    out = np.full(len(data.y), np.nan)
    for _g, tr, va in leave_one_group_out(data.group[rows], only=groups):
        tr, va = rows[tr], rows[va]
        if len(va) == 0 or len(np.unique(data.y[tr])) < 2:
            continue  # nothing to predict, or no model to fit (NaN stays: not validated)
        m = _fit(data.x[tr], data.y[tr], seed)
        out[va] = TreeEnsemble.from_sklearn(m).predict_proba(data.x[va])
    return out


@dataclass
class TrainResult:
    model: VerifierModel
    validation: dict[str, Any]
    seconds: float


def _per_camera(data: CandidateData, proba: np.ndarray, thr: float, group: str
                ) -> dict[str, dict[str, float]]:
    out = {}
    for cam in sorted(set(data.frame_camera[data.frame_group == group].tolist())):
        sel = (data.frame_group == group) & (data.frame_camera == cam)
        out[cam] = frame_scores(data, proba, thr, sel)
    return out


def _candidate_level(y: np.ndarray, p: np.ndarray, thr: float) -> dict[str, float]:
    kept = p >= thr
    tp = int((kept & (y == 1)).sum())
    fp = int((kept & (y == 0)).sum())
    fn = int((~kept & (y == 1)).sum())
    return {"candidates": int(len(y)), "fire_candidates": int(y.sum()),
            "precision": tp / (tp + fp) if tp + fp else float("nan"),
            "recall": tp / (tp + fn) if tp + fn else float("nan")}


def train(data: CandidateData, seed: int = 0, max_false: float = 0.3,
          nested: bool = True) -> TrainResult:
    """The protocol of the module docstring. Returns the shipped model (fitted on every group)
    and the validation report (nested leave-one-site-out scores per site and camera)."""
    t0 = time.perf_counter()
    if len(data.y) == 0 or data.y.min() == data.y.max():
        raise InputError("training data", "needs both fire and non-fire candidates")
    all_groups = sorted(set(data.group.tolist()))
    box_groups = sorted(set(data.frame_group[data.frame_fire >= 0].tolist()))
    rows_all = np.arange(len(data.y))
    report: dict[str, Any] = {"protocol": "nested leave-one-site-out", "max_false": max_false,
                              "groups": all_groups, "per_site": {}}
    if nested:
        for g, tr, va in leave_one_group_out(data.group):
            inner = [h for h in all_groups if h != g]
            oof = _oof(data, tr, inner, seed)
            thr = choose_threshold(data, oof, data.subset_frames(
                [h for h in box_groups if h != g]), max_false)
            m = _fit(data.x[tr], data.y[tr], seed)
            p = np.full(len(data.y), np.nan)
            p[va] = TreeEnsemble.from_sklearn(m).predict_proba(data.x[va])
            entry: dict[str, Any] = {"threshold": thr,
                                     "candidates": _candidate_level(data.y[va], p[va], thr)}
            if g in box_groups:
                entry["boxes"] = frame_scores(data, p, thr, data.frame_group == g)
                entry["per_camera"] = _per_camera(data, p, thr, g)
            report["per_site"][g] = entry
            log.info("held out %s: %s", g, json.dumps(entry.get("boxes", entry["candidates"])))
    oof = _oof(data, rows_all, all_groups, seed)
    thr = choose_threshold(data, oof, data.subset_frames(box_groups), max_false)
    report["oof_threshold"] = thr
    report["oof_boxes"] = frame_scores(data, oof, thr, data.subset_frames(box_groups))
    final = _fit(data.x, data.y, seed)
    trees = TreeEnsemble.from_sklearn(final)
    hs = [s[0] for s in data.sizes]
    ws = [s[1] for s in data.sizes]
    meta = {"seed": seed, "hyper": HYPER, "rows": int(len(data.y)),
            "fire_rows": int(data.y.sum()),
            "hot_rows": int((data.role == 1).sum()), "trained_on": all_groups,
            "sklearn_version": _sk_version()}
    model = VerifierModel(trees, FEATURE_NAMES, thr, dict(CANDIDATE),
                          tuple(sorted(data.kinds | set(ACCEPTED_KINDS))), (min(hs), min(ws)),
                          (2 * max(hs), 2 * max(ws)), meta)
    return TrainResult(model, report, time.perf_counter() - t0)


def _sk_version() -> str:
    try:
        import sklearn

        return str(sklearn.__version__)
    except ImportError:  # pragma: no cover
        return "?"

