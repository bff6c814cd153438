"""Typed results of the harness, from the per-frame score to the pooled summary.

:class:`FrameScore` (one item) → :class:`ClipScores` (the metrics of a list of frames,
:func:`firesight.eval.scoring.summarise`) → :class:`ClipResult` (one method on one clip, what a
runner task returns and ``DIR/clips/…json`` stores) → :class:`DatasetSummary` (one method on one
dataset, pooled by :mod:`.report`) → :class:`MetricsDoc` (``metrics.json``).

Every class has ``to_json()`` giving exactly the JSON the harness has always written, and the
persisted ones (:class:`FrameScore`, :class:`ClipResult`) a ``from_json`` that reads it back, so
the per-clip files of earlier runs still load (:data:`~.runner.HARNESS_VERSION` decides whether
they are reused).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from . import metrics as M
from .datasets import Issue

__all__ = [
    "FrameScore",
    "FrameLevel",
    "PixelSummary",
    "BoxSummary",
    "AlarmSummary",
    "ClipScores",
    "Speed",
    "GalleryItem",
    "Panel",
    "ClipResult",
    "PooledAlarm",
    "DatasetSummary",
    "RunInfo",
    "Failure",
    "MetricsDoc",
]

Json = dict[str, Any]


@dataclass(frozen=True)
class FrameScore:
    """The scores of one item: its truth, what the method said, and the raw counts.

    ``label`` None = unlabelled. ``pred``: the final mask has a pixel; ``pred_det``: ≥ 1
    detection of the target kind (``n_det`` of them, the largest ``max_area`` px, the highest
    score ``max_score``). ``px``: pixel counts (pixel labels in the method's plane); ``box``:
    ``(labels, hits, detections, false_boxes)`` and ``distractor``: ``(distractors,
    distractor_hits)`` of :func:`~.metrics.match_boxes` (box labels in the method's plane).
    """

    i: int
    name: str
    label: bool | None
    pred: bool
    pred_det: bool
    alarm: bool
    n_det: int
    max_area: int
    max_score: float | None
    px: M.Counts | None = None
    box: tuple[int, int, int, int] | None = None
    distractor: tuple[int, int] | None = None

    def to_json(self) -> Json:
        out: Json = {"i": self.i, "name": self.name, "label": self.label, "pred": self.pred,
                     "pred_det": self.pred_det, "alarm": self.alarm, "n_det": self.n_det,
                     "max_area": self.max_area, "max_score": self.max_score}
        if self.px is not None:
            out["px"] = [self.px.tp, self.px.fp, self.px.fn, self.px.tn]
        if self.box is not None:
            out["box"] = list(self.box)
        if self.distractor is not None:
            out["distractor"] = list(self.distractor)
        return out

    @classmethod
    def from_json(cls, d: Json) -> FrameScore:
        return cls(d["i"], d["name"], d["label"], d["pred"], d["pred_det"], d["alarm"],
                   d["n_det"], d["max_area"], d["max_score"],
                   M.Counts(*d["px"]) if "px" in d else None,
                   tuple(d["box"]) if "box" in d else None,  # type: ignore[arg-type]
                   tuple(d["distractor"]) if "distractor" in d else None)  # type: ignore[arg-type]


@dataclass(frozen=True)
class FrameLevel:
    """Frame-level confusion counts and rates (``tpr`` = recall)."""

    counts: M.Counts
    tpr: float | None
    fpr: float | None
    precision: float | None
    f1: float | None
    accuracy: float | None

    @classmethod
    def of(cls, c: M.Counts) -> FrameLevel:
        return cls(c, M.recall(c), M.fpr(c), M.precision(c), M.f1_score(c),
                   M.ratio(c.tp + c.tn, c.total))

    def to_json(self) -> Json:
        return {**self.counts.to_json(), "tpr": self.tpr, "fpr": self.fpr,
                "precision": self.precision, "f1": self.f1, "accuracy": self.accuracy}

    @classmethod
    def from_json(cls, d: Json) -> FrameLevel:
        return cls(M.Counts(d["tp"], d["fp"], d["fn"], d["tn"]), d["tpr"], d["fpr"],
                   d["precision"], d["f1"], d["accuracy"])


@dataclass(frozen=True)
class PixelSummary:
    """Pixel scores: ``pooled`` over all pixels (:func:`~.metrics.counts_metrics`), the pooled
    ``counts``, and ``per_frame_mean`` (each metric's mean over the frames where it is defined,
    with ``n_<metric>`` = how many)."""

    pooled: dict[str, float | None]
    counts: M.Counts
    per_frame_mean: dict[str, float | int | None]
    frames: int

    def to_json(self) -> Json:
        return {"pooled": dict(self.pooled), "counts": self.counts.to_json(),
                "per_frame_mean": dict(self.per_frame_mean), "frames": self.frames}

    @classmethod
    def from_json(cls, d: Json) -> PixelSummary:
        c = d["counts"]
        return cls(dict(d["pooled"]), M.Counts(c["tp"], c["fp"], c["fn"], c["tn"]),
                   dict(d["per_frame_mean"]), d["frames"])


@dataclass(frozen=True)
class BoxSummary:
    """Box scores summed over frames (:class:`~.metrics.BoxMatch`) and their rates."""

    labels: int
    hits: int
    detections: int
    false_boxes: int
    hit_rate: float | None
    false_boxes_per_frame: float | None
    distractors: int
    distractor_hits: int
    distractor_hit_rate: float | None
    frames: int

    def to_json(self) -> Json:
        return dict(self.__dict__)

    @classmethod
    def from_json(cls, d: Json) -> BoxSummary:
        return cls(**d)


@dataclass(frozen=True)
class AlarmSummary:
    """Alarm scores of one video (:func:`~.metrics.frames_to_first_alarm`,
    :func:`~.metrics.false_alarms_per_1000`)."""

    frames_to_first_alarm: int | None
    missed: bool
    has_fire: bool
    false_alarms_per_1000: float | None
    false_alarm_onsets: int
    fire_free_frames: int
    alarm_frames: int

    def to_json(self) -> Json:
        return dict(self.__dict__)

    @classmethod
    def from_json(cls, d: Json) -> AlarmSummary:
        return cls(**d)


@dataclass(frozen=True)
class ClipScores:
    """The metrics of a list of frames (one clip, or several pooled): counts, frame level
    (``frame``: mask, ``frame_detections``: detections), and pixel/box/alarm sections when they
    apply."""

    frames: int
    labelled: int
    fire_frames: int
    frame: FrameLevel
    frame_detections: FrameLevel
    pixel: PixelSummary | None = None
    box: BoxSummary | None = None
    alarm: AlarmSummary | None = None
    #: Image-level ROC points (:func:`~firesight.eval.metrics.tpr_at_fpr`) of image-label sets.
    image_roc: list[dict[str, float | None]] | None = None

    def to_json(self) -> Json:
        out: Json = {"frames": self.frames, "labelled": self.labelled,
                     "fire_frames": self.fire_frames, "frame": self.frame.to_json(),
                     "frame_detections": self.frame_detections.to_json()}
        for name in ("pixel", "box", "alarm"):
            sec = getattr(self, name)
            if sec is not None:
                out[name] = sec.to_json()
        if self.image_roc is not None:
            out["image_roc"] = self.image_roc
        return out

    @classmethod
    def from_json(cls, d: Json) -> ClipScores:
        return cls(d["frames"], d["labelled"], d["fire_frames"],
                   FrameLevel.from_json(d["frame"]), FrameLevel.from_json(d["frame_detections"]),
                   PixelSummary.from_json(d["pixel"]) if "pixel" in d else None,
                   BoxSummary.from_json(d["box"]) if "box" in d else None,
                   AlarmSummary.from_json(d["alarm"]) if "alarm" in d else None,
                   d.get("image_roc"))

    @property
    def scoring(self) -> str:
        """``box`` when box labels were scored, else ``pixel`` when pixel labels, else
        ``image``."""
        if self.box is not None:
            return "box"
        if self.pixel is not None:
            return "pixel"
        return "image"

    def headline(self) -> tuple[str, float | None]:
        """The one number shown per cell: pixel F1 (pooled), box hit rate, or frame F1."""
        if self.box is not None:
            return "box hit rate", self.box.hit_rate
        if self.pixel is not None:
            return "pixel F1", self.pixel.pooled["f1"]
        return "image F1", self.frame.f1


@dataclass(frozen=True)
class Speed:
    """Seconds spent in the detector's ``process`` calls and the frames per second."""

    seconds: float
    fps: float | None

    def to_json(self) -> Json:
        return {"seconds": self.seconds, "fps": self.fps}


@dataclass(frozen=True)
class GalleryItem:
    """One gallery thumbnail: frame index, its quality score, the JPEG (base64)."""

    i: int
    q: float
    jpg: str

    def to_json(self) -> Json:
        return {"i": self.i, "q": self.q, "jpg": self.jpg}


@dataclass(frozen=True)
class Panel:
    """The thesis panel of one frame: original | colour | motion | tracking (JPEG base64)."""

    i: int
    name: str
    tiles: tuple[str, ...]

    def to_json(self) -> Json:
        return {"i": self.i, "name": self.name, "tiles": list(self.tiles)}

    @classmethod
    def from_json(cls, d: Json) -> Panel:
        return cls(d["i"], d["name"], tuple(d["tiles"]))


@dataclass(frozen=True)
class ClipResult:
    """One method on one clip: identity, metrics, per-frame scores and report images.

    ``gallery`` (best/worst frames) and ``panel`` are None when images were not made;
    ``score_hist`` (positive/negative pixel counts per score bin) only for methods with a score
    map; ``key`` is the runner's task key (empty until the runner sets it).
    """

    method: str
    dataset: str
    clip: str
    layout: str
    target: str
    plane: str
    sequential: bool
    scores: ClipScores
    speed: Speed
    frames: tuple[FrameScore, ...]
    issues: tuple[Issue, ...] = ()
    score_hist: tuple[tuple[int, ...], tuple[int, ...]] | None = None
    gallery: tuple[tuple[GalleryItem, ...], tuple[GalleryItem, ...]] | None = None
    panel: Panel | None = None
    key: str = ""
    #: The camera of a per-camera clip (``yolo-boxes`` camera sequences), for per-camera and
    #: per-site pooling (:mod:`firesight.eval.groups`).
    camera: str | None = None

    def entry_json(self) -> Json:
        """The ``metrics.json`` entry: identity, metrics, speed, score histogram, ``scoring``."""
        out = {**self.scores.to_json(), "method": self.method, "dataset": self.dataset,
               "clip": self.clip, "layout": self.layout, "target": self.target,
               "plane": self.plane, "sequential": self.sequential,
               "speed": self.speed.to_json(), "scoring": self.scores.scoring}
        if self.score_hist is not None:
            out["score_hist"] = {"pos": list(self.score_hist[0]), "neg": list(self.score_hist[1])}
        if self.camera is not None:
            out["camera"] = self.camera
        return out

    def to_json(self) -> Json:
        """Everything, as stored in ``DIR/clips/<method>/<dataset>/<clip>.json``."""
        out = self.entry_json()
        del out["scoring"]
        out["issues"] = [i.to_json() for i in self.issues]
        out["frames_detail"] = [f.to_json() for f in self.frames]
        if self.gallery is not None:
            out["gallery"] = {"best": [g.to_json() for g in self.gallery[0]],
                              "worst": [g.to_json() for g in self.gallery[1]]}
            out["panel"] = None if self.panel is None else self.panel.to_json()
        if self.key:
            out["key"] = self.key
        return out

    @classmethod
    def from_json(cls, d: Json) -> ClipResult:
        """Read a stored result back (KeyError/TypeError/ValueError when it is not one)."""
        hist = d.get("score_hist")
        gal = d.get("gallery")
        return cls(
            d["method"], d["dataset"], d["clip"], d["layout"], d["target"], d["plane"],
            d["sequential"], ClipScores.from_json(d),
            Speed(d["speed"]["seconds"], d["speed"]["fps"]),
            tuple(FrameScore.from_json(f) for f in d["frames_detail"]),
            tuple(Issue(**i) for i in d.get("issues", [])),
            (tuple(hist["pos"]), tuple(hist["neg"])) if hist else None,
            (tuple(GalleryItem(**g) for g in gal["best"]),
             tuple(GalleryItem(**g) for g in gal["worst"])) if gal else None,
            Panel.from_json(d["panel"]) if d.get("panel") else None,
            d.get("key", ""),
            d.get("camera"),
        )

    @property
    def scoring(self) -> str:
        return self.scores.scoring

    def headline(self) -> tuple[str, float | None]:
        return self.scores.headline()


@dataclass(frozen=True)
class PooledAlarm:
    """Alarm scores of a method over a dataset's videos."""

    clips: int
    clips_with_fire: int
    missed_clips: int
    mean_frames_to_first_alarm: float | None
    median_frames_to_first_alarm: float | None
    max_frames_to_first_alarm: int | None
    false_alarm_onsets: int
    fire_free_frames: int
    false_alarms_per_1000: float | None

    def to_json(self) -> Json:
        return dict(self.__dict__)


@dataclass(frozen=True)
class DatasetSummary:
    """One method on one dataset: the frames of all its clips pooled (``scores``; no per-clip
    alarm section), the pooled alarms of its videos, the speed."""

    method: str
    dataset: str
    target: str
    plane: str
    scores: ClipScores
    alarm: PooledAlarm | None
    speed: Speed
    clips: int
    score_hist: tuple[list[int], list[int]] | None = None

    def to_json(self) -> Json:
        out = self.scores.to_json()
        if self.alarm is not None:
            out["alarm"] = self.alarm.to_json()
        out["speed"] = self.speed.to_json()
        out["clips"] = self.clips
        if self.score_hist is not None:
            out["score_hist"] = {"pos": self.score_hist[0], "neg": self.score_hist[1]}
        out.update({"method": self.method, "dataset": self.dataset, "scoring": self.scoring,
                    "target": self.target, "plane": self.plane})
        return out

    @property
    def scoring(self) -> str:
        return self.scores.scoring

    @property
    def sequential(self) -> bool:
        return self.alarm is not None

    def headline(self) -> tuple[str, float | None]:
        return self.scores.headline()


@dataclass(frozen=True)
class RunInfo:
    """How a run went: tasks planned, resumed from ``DIR/clips`` and computed; where; how long."""

    tasks: int = 0
    resumed: int = 0
    computed: int = 0
    scheduler: str = "local"
    workers: int = 0
    seconds: float = 0.0

    def to_json(self) -> Json:
        return dict(self.__dict__)


@dataclass(frozen=True)
class Failure:
    """A task that failed after its retries: which, and the error."""

    method: str
    dataset: str
    clip: str
    error: str

    def to_json(self) -> dict[str, str]:
        return {"method": self.method, "dataset": self.dataset, "clip": self.clip,
                "error": self.error}


@dataclass(frozen=True)
class MetricsDoc:
    """``metrics.json``: entries per method × dataset × clip, summaries per method × dataset,
    what was not applicable or failed, every dataset issue, and the run."""

    firesight: str
    harness: str
    dataset: str
    methods: tuple[str, ...]
    entries: tuple[ClipResult, ...]
    summary: tuple[DatasetSummary, ...]
    not_applicable: tuple[Issue, ...] = ()
    failures: tuple[Failure, ...] = ()
    issues: tuple[Issue, ...] = ()
    run: RunInfo | None = None
    #: Pooled summaries per camera type and per site (:mod:`firesight.eval.groups`).
    per_camera: tuple[Json, ...] = ()
    per_site: tuple[Json, ...] = ()

    def to_json(self) -> Json:
        groups: Json = {}
        if self.per_camera or self.per_site:
            groups = {"per_camera": list(self.per_camera), "per_site": list(self.per_site)}
        return {**groups,
            "firesight": self.firesight, "harness": self.harness, "dataset": self.dataset,
            "methods": list(self.methods),
            "entries": [e.entry_json() for e in self.entries],
            "summary": [s.to_json() for s in self.summary],
            "not_applicable": [i.to_json() for i in self.not_applicable],
            "failures": [f.to_json() for f in self.failures],
            "issues": [i.to_json() for i in self.issues],
            "run": self.run.to_json() if self.run is not None else {},
        }
