"""The evaluation report: ``metrics.json``, ``report.md`` and a self-contained ``report.html``.

``metrics.json`` has one entry per method × dataset × clip (``entries``), the same metrics pooled
per method × dataset (``summary``), the pairs that were not applicable, failed tasks, and every
dataset issue file by file. Everything in it is a deterministic function of the per-clip results,
except the ``speed`` sections and ``run`` (timings, worker count).

Figures (matplotlib, Agg backend — the only module of the harness that imports it): frame-level
precision–recall curves per dataset (sweeping the detection score where a method gives one, else
the minimum detection area), pixel-level PR curves from score maps (``stages["score"]``), per-clip
bars of each dataset's headline metric, the gallery of best/worst frames, and the thesis's panel
figure (original | colour | motion | tracking, Figs. 3.13–3.15) for methods exposing stages.
"""

from __future__ import annotations

import base64
import html
import io
import math
from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .. import __version__
from . import metrics as M
from .datasets import Issue
from .groups import GROUP_COLUMNS, group_rows, group_summaries
from .results import (
    ClipResult,
    DatasetSummary,
    FrameScore,
    GalleryItem,
    MetricsDoc,
    Panel,
    PooledAlarm,
    RunInfo,
    Speed,
)
from .runner import HARNESS_VERSION, Failure, slug, write_json_atomic
from .scoring import SCORE_BINS, summarise

__all__ = ["build_metrics", "write_report", "headline"]

Row = ClipResult | DatasetSummary


def headline(e: Row) -> tuple[str, float | None]:
    """The one number shown per cell: pixel F1 (pooled), box hit rate, or frame-level F1."""
    return e.headline()


def _pool(results: list[ClipResult]) -> DatasetSummary:
    """One method × dataset: the clips' frames pooled, their alarms and speed summed."""
    scores = summarise([f for r in results for f in r.frames], sequential=False)
    alarms = [r.scores.alarm for r in results if r.scores.alarm is not None]
    pooled = None
    if alarms:
        lat = [a.frames_to_first_alarm for a in alarms if a.frames_to_first_alarm is not None]
        onsets = sum(a.false_alarm_onsets for a in alarms)
        free = sum(a.fire_free_frames for a in alarms)
        pooled = PooledAlarm(
            len(alarms), sum(a.has_fire for a in alarms), sum(a.missed for a in alarms),
            float(np.mean(lat)) if lat else None, float(np.median(lat)) if lat else None,
            max(lat) if lat else None, onsets, free, M.ratio(1000 * onsets, free))
    secs = sum(r.speed.seconds for r in results)
    hist = [r.score_hist for r in results if r.score_hist is not None]
    score_hist = (np.sum([h[0] for h in hist], axis=0).tolist(),
                  np.sum([h[1] for h in hist], axis=0).tolist()) if hist else None
    first = results[0]
    return DatasetSummary(first.method, first.dataset, first.target, first.plane, scores, pooled,
                          Speed(secs, M.frames_per_second(scores.frames, secs)), len(results),
                          score_hist)


def build_metrics(results: Sequence[ClipResult], failures: Sequence[Failure] = (),
                  not_applicable: Sequence[Issue] = (), issues: Sequence[Issue] = (),
                  run: RunInfo | None = None, dataset: str = "",
                  methods: Sequence[str] = ()) -> MetricsDoc:
    """The ``metrics.json`` document from per-clip results (order-independent)."""
    res = sorted(results, key=lambda r: (r.method, r.dataset, r.clip))
    groups: dict[tuple[str, str], list[ClipResult]] = defaultdict(list)
    for r in res:
        groups[(r.method, r.dataset)].append(r)
    summary = [_pool(rs) for _, rs in sorted(groups.items())]
    seen = set()
    all_issues = []
    for i in [*issues, *(x for r in res for x in r.issues)]:
        if (i.path, i.problem) not in seen:
            seen.add((i.path, i.problem))
            all_issues.append(i)
    all_issues.sort(key=lambda x: (x.path, x.problem))
    return MetricsDoc(
        __version__, HARNESS_VERSION, dataset,
        tuple(sorted(methods) if methods else sorted({r.method for r in res})),
        tuple(res), tuple(summary),
        tuple(sorted(not_applicable, key=lambda x: (x.path, x.problem))),
        tuple(failures), tuple(all_issues), run,
        tuple(group_summaries(res, "camera")), tuple(group_summaries(res, "site")))


# ------------------------------------------------------------------------------------- figures


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _png(fig) -> bytes:  # noqa: ANN001
    buf = io.BytesIO()
    fig.tight_layout()
    fig.savefig(buf, format="png", dpi=100)
    _plt().close(fig)
    return buf.getvalue()


def _frame_pr(frames: list[FrameScore]) -> tuple[str, list[float], list[float], list[float]]:
    labelled = [f for f in frames if f.label is not None]
    scores: list[float | None]
    if any(f.max_score is not None for f in labelled):
        var = "detection score"
        scores = [f.max_score for f in labelled]
    else:
        var = "min detection area (px)"
        scores = [float(f.max_area) if f.max_area > 0 else None for f in labelled]
    thr, p, r = M.pr_curve(scores, [bool(f.label) for f in labelled])
    return var, thr, p, r


def _pr_figures(results: Sequence[ClipResult], summary: Sequence[DatasetSummary]
                ) -> dict[str, bytes]:
    plt = _plt()
    by_ds: dict[str, list[ClipResult]] = defaultdict(list)
    for r in results:
        by_ds[r.dataset].append(r)
    figs: dict[str, bytes] = {}
    for d, rs in sorted(by_ds.items()):
        by_m: dict[str, list[FrameScore]] = defaultdict(list)
        for r in rs:
            by_m[r.method].extend(r.frames)
        fig, ax = plt.subplots(figsize=(7.6, 4.2))
        variables = set()
        for m, frames in sorted(by_m.items()):
            var, thr, p, r = _frame_pr(frames)
            if len(thr) < 2:
                continue
            ax.plot(r, p, marker=".", ms=2, lw=1.2, label=m)
            variables.add(var)
        if not variables:
            plt.close(fig)
            continue
        ax.set_xlabel("recall (frames with fire detected)")
        ax.set_ylabel("precision (frame level)")
        ax.set_xlim(0, 1.02)
        ax.set_ylim(0, 1.02)
        ax.grid(alpha=0.3)
        ax.set_title(f"{d}: frame-level PR, sweeping {' / '.join(sorted(variables))}",
                     fontsize=10)
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
        figs[f"pr-frame-{slug(d)}"] = _png(fig)
    for s in summary:
        h = s.score_hist
        if not h:
            continue
        pos = np.cumsum(np.asarray(h[0])[::-1])
        neg = np.cumsum(np.asarray(h[1])[::-1])
        with np.errstate(invalid="ignore", divide="ignore"):
            prec = pos / (pos + neg)
            rec = pos / max(pos[-1], 1)
        fig, ax = plt.subplots(figsize=(5.2, 4.0))
        ax.plot(rec, prec, lw=1.5)
        ax.set_xlabel("pixel recall")
        ax.set_ylabel("pixel precision")
        ax.set_title(f"{s.method} on {s.dataset}: pixel PR (score map, "
                     f"{SCORE_BINS} thresholds)")
        ax.grid(alpha=0.3)
        figs[f"pr-pixel-{slug(s.method)}-{slug(s.dataset)}"] = _png(fig)
    return figs


def _bar_figures(entries: Sequence[ClipResult]) -> dict[str, bytes]:
    plt = _plt()
    by_ds: dict[str, list[ClipResult]] = defaultdict(list)
    for e in entries:
        by_ds[e.dataset].append(e)
    figs = {}
    for d, es in sorted(by_ds.items()):
        clips = sorted({e.clip for e in es})
        methods = sorted({e.method for e in es})
        if len(clips) < 1:
            continue
        names = {headline(e)[0] for e in es}
        metric = " / ".join(sorted(names))
        w = 0.8 / max(1, len(methods))
        fig, ax = plt.subplots(figsize=(min(12.0, max(5.0, 0.25 * len(clips) * len(methods)
                                                      + 3)), 3.8))
        x = np.arange(len(clips))
        for k, m in enumerate(methods):
            vals = []
            for c in clips:
                e = next((e for e in es if e.method == m and e.clip == c), None)
                v = headline(e)[1] if e else None
                vals.append(np.nan if v is None else v)
            ax.bar(x + (k - (len(methods) - 1) / 2) * w, vals, w, label=m)
        ax.set_xticks(x)
        ax.set_xticklabels(clips, rotation=30, ha="right", fontsize=7)
        ax.set_ylabel(metric)
        ax.set_ylim(0, 1)
        ax.set_title(f"{d}: {metric} per clip")
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
        ax.grid(axis="y", alpha=0.3)
        figs[f"bars-{slug(d)}"] = _png(fig)
    return figs


def _panel_figure(rows: list[tuple[str, Panel]], title: str) -> bytes:
    """Grid of panel tiles (rows = frames) with column heads, composed with OpenCV (PNG)."""
    import cv2

    heads = ["original", "colour result", "motion result", "tracking result"]
    th, pad, head_h, label_w = 160, 6, 26, 150
    grid_rows = []
    for clip, panel in rows:
        tiles = []
        for b64 in panel.tiles:
            buf = np.frombuffer(base64.b64decode(b64), np.uint8)
            img = cv2.cvtColor(cv2.imdecode(buf, cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
            w = max(1, round(img.shape[1] * th / img.shape[0]))
            tiles.append(cv2.resize(img, (w, th), interpolation=cv2.INTER_AREA))
        label = np.full((th, label_w, 3), 255, np.uint8)
        for k, text in enumerate((clip[:22], panel.name[:22])):
            cv2.putText(label, text, (4, th // 2 - 6 + 18 * k), cv2.FONT_HERSHEY_SIMPLEX, 0.42,
                        (30, 30, 30), 1, cv2.LINE_AA)
        sep = np.full((th, pad, 3), 255, np.uint8)
        parts = [label]
        for t in tiles:
            parts += [t, sep]
        grid_rows.append((np.concatenate(parts, axis=1), [t.shape[1] for t in tiles]))
    width = max(r.shape[1] for r, _ in grid_rows)
    head = np.full((head_h * 2, width, 3), 255, np.uint8)
    cv2.putText(head, title, (4, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
    x = label_w
    for name, w in zip(heads, grid_rows[0][1], strict=False):
        cv2.putText(head, name, (x + 4, head_h + 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5,
                    (0, 0, 0), 1, cv2.LINE_AA)
        x += w + pad
    out = [head]
    for r, _ in grid_rows:
        row = np.full((th + pad, width, 3), 255, np.uint8)
        row[:th, : r.shape[1]] = r
        out.append(row)
    ok, png = cv2.imencode(".png", cv2.cvtColor(np.concatenate(out, axis=0), cv2.COLOR_RGB2BGR))
    assert ok
    return png.tobytes()


def _panel_figures(results: Sequence[ClipResult]) -> dict[str, bytes]:
    groups: dict[tuple[str, str], list[tuple[str, Panel]]] = defaultdict(list)
    for r in results:
        if r.panel is not None:
            groups[(r.method, r.dataset)].append((r.clip, r.panel))
    out = {}
    for (m, d), rows in sorted(groups.items()):
        rows = sorted(rows, key=lambda cp: cp[0])
        rows = rows[:: max(1, math.ceil(len(rows) / 3))][:3]
        out[f"panel-{slug(m)}-{slug(d)}"] = _panel_figure(
            rows, f"{m} on {d}: original | colour | motion | tracking (cf. thesis Figs. 3.13-3.15)")
    return out


# --------------------------------------------------------------------------------------- tables


def _f(v: Any, nd: int = 3) -> str:
    if v is None:
        return "–"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "–"
        return f"{v:.{nd}f}"
    return str(v)


def _columns(scoring: str, sequential: bool) -> list[tuple[str, Any]]:
    cols: list[tuple[str, Any]] = []
    if scoring == "pixel":
        cols += [("P", ("pixel", "pooled", "precision")), ("R", ("pixel", "pooled", "recall")),
                 ("F1", ("pixel", "pooled", "f1")), ("IoU", ("pixel", "pooled", "iou")),
                 ("MCC", ("pixel", "pooled", "mcc")),
                 ("F1/frame", ("pixel", "per_frame_mean", "f1")),
                 ("IoU/frame", ("pixel", "per_frame_mean", "iou"))]
    if scoring == "box":
        cols += [("hit rate", ("box", "hit_rate")),
                 ("false boxes/frame", ("box", "false_boxes_per_frame")),
                 ("distractor hits", ("box", "distractor_hit_rate"))]
    cols += [("frame TPR", ("frame", "tpr")), ("frame FPR", ("frame", "fpr")),
             ("det TPR", ("frame_detections", "tpr")), ("det FPR", ("frame_detections", "fpr"))]
    if scoring == "image":
        cols += [("TP", ("frame", "tp")), ("FP", ("frame", "fp")), ("FN", ("frame", "fn")),
                 ("TN", ("frame", "tn")), ("accuracy", ("frame", "accuracy"))]
    if sequential:
        cols += [("frames to alarm", ("alarm", "mean_frames_to_first_alarm")),
                 ("missed clips", ("alarm", "missed_clips")),
                 ("false alarms/1000", ("alarm", "false_alarms_per_1000"))]
    cols += [("frames", ("frames",)), ("frames/s", ("speed", "fps"))]
    return cols


_DIGITS = {"frames to alarm": 1, "false alarms/1000": 1, "frames/s": 1,
           "false boxes/frame": 2}


def _get(d: Any, path: tuple[str, ...]) -> Any:
    """The value at ``path`` in a JSON document (None when a key is missing)."""
    for k in path:
        if not isinstance(d, dict) or k not in d:
            return None
        d = d[k]
    return d


def _summary_tables(doc: MetricsDoc) -> list[tuple[str, list[str], list[list[str]]]]:
    """(title, header, rows) per dataset."""
    by_ds: dict[str, list[DatasetSummary]] = defaultdict(list)
    for s in doc.summary:
        by_ds[s.dataset].append(s)
    tables = []
    for d, ss in sorted(by_ds.items()):
        for scoring in ("pixel", "box", "image"):
            group = [s for s in ss if s.scoring == scoring]
            if not group:
                continue
            seq = any(s.sequential for s in group)
            cols = _columns(scoring, seq)
            head = ["method", *(c for c, _ in cols)]
            rows = []
            for s in group:
                js = s.to_json()
                rows.append([s.method, *(_f(_get(js, p), _DIGITS.get(c, 3)) for c, p in cols)])
            g0 = group[0]
            n = g0.clips
            extra = f" (plane: {g0.plane}, target: {g0.target}, " \
                    f"{n} clip{'s' if n != 1 else ''}, {g0.scores.labelled} labelled frames)"
            tables.append((f"{d} — {scoring}-level{extra}", head, rows))
    return tables


def _matrix(doc: MetricsDoc) -> tuple[list[str], list[list[str]]]:
    na = [i.path.partition(" × ") for i in doc.not_applicable]
    datasets = sorted({s.dataset for s in doc.summary}
                      | {clip.split("/", 1)[0] for _, _, clip in na})
    methods = sorted({s.method for s in doc.summary} | {m for m, _, _ in na})
    head = ["method", *datasets]
    rows = []
    for m in methods:
        row = [m]
        for d in datasets:
            s = next((s for s in doc.summary if s.method == m and s.dataset == d), None)
            if s is None:
                row.append("n/a")
            else:
                name, v = headline(s)
                row.append(f"{_f(v)} ({name})")
        rows.append(row)
    return head, rows


def _run_line(run: RunInfo | None) -> str:
    if run is None:
        return "all 0 clip results resumed from clips/"
    if not run.computed:
        return f"all {run.resumed} clip results resumed from clips/"
    return (f"{run.computed} tasks computed on {run.workers} worker(s) "
            f"({run.scheduler}), {run.resumed} resumed")


def _clip_rows(doc: MetricsDoc) -> tuple[list[str], list[list[str]]]:
    head = ["method", "dataset", "clip", "metric", "value", "frame TPR", "frame FPR",
            "frames to alarm", "FA/1000", "labelled", "frames/s"]
    rows = []
    for e in doc.entries:
        name, v = headline(e)
        sc = e.scores
        al = sc.alarm
        rows.append([e.method, e.dataset, e.clip, name, _f(v), _f(sc.frame.tpr),
                     _f(sc.frame.fpr), _f(None if al is None else al.frames_to_first_alarm),
                     _f(None if al is None else al.false_alarms_per_1000, 1),
                     f"{sc.labelled}/{sc.frames}", _f(e.speed.fps, 1)])
    return head, rows


def _grouped_na(items: Sequence[Issue]) -> list[str]:
    """Not-applicable pairs as one line per (clip, reason) listing the methods."""
    groups: dict[tuple[str, str], list[str]] = defaultdict(list)
    for i in items:
        method, _, clip = i.path.partition(" × ")
        groups[(clip, i.problem)].append(method)
    return [f"- {clip} — {reason}: {', '.join(ms)}"
            for (clip, reason), ms in sorted(groups.items())]


def _md_table(head: list[str], rows: list[list[str]]) -> str:
    esc = [[c.replace("|", "\\|") for c in r] for r in [head, *rows]]
    lines = ["| " + " | ".join(esc[0]) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(r) + " |" for r in esc[1:]]
    return "\n".join(lines)


def _html_table(head: list[str], rows: list[list[str]]) -> str:
    h = "".join(f"<th>{html.escape(c)}</th>" for c in head)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in r) + "</tr>"
                   for r in rows)
    return f"<table><thead><tr>{h}</tr></thead><tbody>{body}</tbody></table>"


GalleryEntry = tuple[GalleryItem, str, str]
"""A gallery thumbnail with its clip and frame name."""


def _gallery(results: Sequence[ClipResult]
             ) -> dict[tuple[str, str], dict[str, list[GalleryEntry]]]:
    """Best and worst frames per method × dataset over all its clips."""
    out: dict[tuple[str, str], dict[str, list[GalleryEntry]]] = {}
    for r in results:
        if r.gallery is None:
            continue
        slot = out.setdefault((r.method, r.dataset), {"best": [], "worst": []})
        for kind, items in zip(("best", "worst"), r.gallery, strict=True):
            for item in items:
                name = next((f.name for f in r.frames if f.i == item.i), str(item.i))
                slot[kind].append((item, r.clip, name))
    for slot in out.values():
        slot["best"] = sorted(slot["best"], key=lambda x: (-x[0].q, x[1], x[0].i))[:3]
        slot["worst"] = sorted(slot["worst"], key=lambda x: (x[0].q, x[1], x[0].i))[:3]
    return out


DEFINITIONS = [
    "P, R, F1, IoU, MCC: pixel precision TP/(TP+FP), recall TP/(TP+FN), F1 2TP/(2TP+FP+FN), "
    "IoU TP/(TP+FP+FN), Matthews (TP·TN−FP·FN)/√((TP+FP)(TP+FN)(TN+FP)(TN+FN)), pooled over "
    "all pixels of all frames; '/frame' columns are means of per-frame values over the frames "
    "where they are defined.",
    "frame TPR / FPR: a frame is fire when its label has any fire and detected when the method's "
    "final mask has any pixel; TPR = TP/(TP+FN), FPR = FP/(FP+TN) over frames ('det TPR/FPR': "
    "detected = ≥ 1 detection of the target kind).",
    "hit rate: labelled boxes hit by a detection (IoU ≥ 0.1 or detection centre inside) / "
    "labelled boxes; false boxes/frame: detections hitting no labelled box / frames; "
    "distractor hits: labelled non-target objects hit / such objects.",
    "frames to alarm: frames from the first labelled fire frame to the first alarm at or after "
    "it (mean over clips; 'missed clips' never alarmed); false alarms/1000: 1000 × alarm onsets "
    "on frames labelled fire-free / fire-free frames.",
    "frames/s: frames / seconds spent in the detector's process() (no reading, no scoring).",
]
"""The metric definitions printed in the reports."""

_CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Roboto,sans-serif;margin:2em auto;max-width:
1250px;color:#222;line-height:1.4;padding:0 1em}
h1{font-size:1.6em}h2{border-bottom:1px solid #ccc;padding-bottom:.2em;margin-top:2em}
table{border-collapse:collapse;margin:.6em 0 1.2em;font-size:.86em}
th,td{border:1px solid #ccc;padding:.25em .5em;text-align:right}
th{background:#f2f2f2}td:first-child,th:first-child{text-align:left}
figure{display:inline-block;margin:.4em;vertical-align:top;text-align:center;font-size:.8em}
figure img{max-width:100%;border:1px solid #ddd}.fig img{max-width:100%}
.small{font-size:.85em;color:#555}details{margin:.5em 0}code{background:#f4f4f4;padding:0 .2em}
"""


def _b64jpg(png: bytes) -> str:
    import cv2

    img = cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR)
    ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, 85])
    assert ok
    return "data:image/jpeg;base64," + base64.b64encode(buf.tobytes()).decode("ascii")


def _html_panels(results: Sequence[ClipResult], figs: dict[str, bytes]) -> list[str]:
    """Panel figure names for the HTML: per method, its first video dataset (else any)."""
    chosen: dict[str, tuple[bool, str]] = {}
    for r in results:
        name = f"panel-{slug(r.method)}-{slug(r.dataset)}"
        if name not in figs:
            continue
        cand = (not r.sequential, name)
        if r.method not in chosen or cand < chosen[r.method]:
            chosen[r.method] = cand
    return [n for _, (_, n) in sorted(chosen.items())]


def _b64png(data: bytes) -> str:
    return "data:image/png;base64," + base64.b64encode(data).decode("ascii")


def write_report(out: Path, results: Sequence[ClipResult], doc: MetricsDoc,
                 command: str = "") -> dict[str, Path]:
    """Write ``metrics.json``, ``report.md``, ``report.html`` and ``figures/*.png`` to ``out``."""
    out = Path(out)
    res = sorted(results, key=lambda r: (r.method, r.dataset, r.clip))
    write_json_atomic(out / "metrics.json", doc.to_json())
    figs: dict[str, bytes] = {}
    if res:
        figs.update(_pr_figures(res, doc.summary))
        figs.update(_bar_figures(doc.entries))
        figs.update(_panel_figures(res))
    figdir = out / "figures"
    figdir.mkdir(parents=True, exist_ok=True)
    for name, data in figs.items():
        (figdir / f"{name}.png").write_bytes(data)
    gallery = _gallery(res)
    mhead, mrows = _matrix(doc)
    tables = _summary_tables(doc)
    chead, crows = _clip_rows(doc)
    run = doc.run
    failures = [f.to_json() for f in doc.failures]
    issues = [i.to_json() for i in doc.issues]
    not_applicable = [i.to_json() for i in doc.not_applicable]

    # ---- markdown
    md = [f"# firesight evaluation: {doc.dataset}", ""]
    if command:
        md += ["Command:", "", "```", command, "```", ""]
    md += [f"Methods: {', '.join(doc.methods)}. firesight {doc.firesight}, harness "
           f"{doc.harness}. Run: {_run_line(run)}.", "",
           "Frame-level: a frame counts as *detected* when the method's final mask has any "
           "pixel (det TPR/FPR: at least one detection of the target kind). Box hits: IoU ≥ "
           "0.1 or detection centre inside the labelled box. Undefined values (zero "
           "denominators) are shown as –.", "",
           "## Summary (methods × datasets)", "", _md_table(mhead, mrows), "",
           "Definitions:", "", *(f"- {d}" for d in DEFINITIONS), ""]
    for title, head, rows in tables:
        md += [f"### {title}", "", _md_table(head, rows), ""]
    for by in ("camera", "site"):  # eval/groups.py: clips of one camera type / one site pooled
        rows = group_rows(getattr(doc, f"per_{by}"), by)
        if rows:
            md += [f"## Per {by}" + (" type (pooled over sites)" if by == "camera" else
                                     " (pooled over its cameras)"), "",
                   _md_table(["method", "dataset", by, *GROUP_COLUMNS], rows), ""]
    md += ["## Figures", ""]
    for name in figs:
        md += [f"![{name}](figures/{name}.png)", ""]
    md += ["## Per clip", "", _md_table(chead, crows), ""]
    if failures:
        md += ["## Failed tasks", ""] + [f"- {f['method']} on {f['dataset']}/{f['clip']}: "
                                         f"{f['error']}" for f in failures] + [""]
    if not_applicable:
        md += ["## Not applicable", ""] + _grouped_na(doc.not_applicable) + [""]
    md += [f"## Dataset issues ({len(issues)})", ""]
    md += [f"- `{i['path']}`: {i['problem']}" for i in issues] or ["none"]
    (out / "report.md").write_text("\n".join(md) + "\n", encoding="utf-8")

    # ---- html
    e = html.escape
    h = [f"<!doctype html><html><head><meta charset='utf-8'><title>firesight evaluation: "
         f"{e(doc.dataset)}</title><style>{_CSS}</style></head><body>",
         f"<h1>firesight evaluation: {e(doc.dataset)}</h1>"]
    if command:
        h.append(f"<p>Command: <code>{e(command)}</code></p>")
    h.append(f"<p class='small'>Methods: {e(', '.join(doc.methods))}. firesight "
             f"{e(str(doc.firesight))}, harness {e(str(doc.harness))}. "
             f"Run: {e(_run_line(run))}. "
             "A frame is <i>detected</i> when the method's final mask has any pixel (det: ≥ 1 "
             "detection of the target kind); a box is hit at IoU ≥ 0.1 or when a detection's "
             "centre lies inside it; "
             "– = undefined (zero denominator). Frames/s measures the detector's "
             "<code>process</code> calls only, on a shared machine.</p>")
    if failures:
        h.append("<h2>Failed tasks</h2><ul>" + "".join(
            f"<li>{e(f['method'])} on {e(f['dataset'])}/{e(f['clip'])}: {e(f['error'])}</li>"
            for f in failures) + "</ul>")
    h.append("<h2>Summary: methods × datasets</h2>" + _html_table(mhead, mrows))
    h.append("<details><summary>Definitions</summary><ul>"
             + "".join(f"<li>{e(d)}</li>" for d in DEFINITIONS) + "</ul></details>")
    for title, head, rows in tables:
        h.append(f"<h3>{e(title)}</h3>" + _html_table(head, rows))
    pr = [n for n in figs if n.startswith("pr-")]
    if pr:
        h.append("<h2>Precision–recall</h2><p class='small'>Frame level: the threshold sweeps "
                 "the largest detection score of a frame where the method gives scores, else the "
                 "largest detection area (a minimum-area threshold). Pixel level: from a score "
                 "map in <code>stages['score']</code>.</p>")
        h += [f"<figure class='fig'><img src='{_b64png(figs[n])}' alt='{e(n)}'></figure>"
              for n in pr]
    bars = [n for n in figs if n.startswith("bars-")]
    if bars:
        h.append("<h2>Per clip</h2>")
        h += [f"<div class='fig'><img src='{_b64png(figs[n])}' alt='{e(n)}'></div>"
              for n in bars]
    h.append("<details><summary>Per-clip table</summary>" + _html_table(chead, crows)
             + "</details>")
    panels = _html_panels(res, figs)
    if panels:
        h.append("<h2>Per-frame panels (thesis Figs. 3.13–3.15)</h2><p class='small'>original | "
                 "colour-layer mask | motion-layer mask | tracked result; a grey tile means the "
                 "method has no such stage. One dataset per method here (videos first); "
                 "<code>figures/panel-*.png</code> has every method × dataset.</p>")
        h += [f"<div class='fig'><img src='{_b64jpg(figs[n])}' alt='{e(n)}'></div>"
              for n in panels]
    if gallery:
        h.append("<h2>Gallery: best and worst frames</h2><p class='small'>Red tint: predicted "
                 "mask; green: label outline/boxes; orange: detection boxes; yellow: labelled "
                 "non-target objects. Ranked by per-frame F1 (pixels), (hits − false boxes) / "
                 "labels (boxes), or correct/wrong (image labels).</p>")
        for k, ((m, d), g) in enumerate(sorted(gallery.items())):
            h.append(f"<details{' open' if k == 0 else ''}><summary><b>{e(m)} on {e(d)}</b>"
                     "</summary>")
            for kind in ("best", "worst"):
                for it, clip, name in g[kind]:
                    h.append(f"<figure><img src='data:image/jpeg;base64,{it.jpg}'>"
                             f"<figcaption>{kind}: {e(clip)} {e(name)} "
                             f"(score {it.q:.2f})</figcaption></figure>")
            h.append("</details>")
    if not_applicable:
        h.append("<details><summary>Not applicable method × clip pairs "
                 f"({len(not_applicable)})</summary><ul>" + "".join(
                     f"<li>{e(i['path'])}: {e(i['problem'])}</li>"
                     for i in not_applicable) + "</ul></details>")
    h.append(f"<h2>Dataset issues ({len(issues)})</h2>")
    if issues:
        h.append("<details open><summary>file by file</summary><ul>" + "".join(
            f"<li><code>{e(i['path'])}</code>: {e(i['problem'])}</li>" for i in issues)
            + "</ul></details>")
    else:
        h.append("<p>none</p>")
    h.append("</body></html>")
    (out / "report.html").write_text("\n".join(h), encoding="utf-8")
    return {"metrics": out / "metrics.json", "md": out / "report.md",
            "html": out / "report.html"}
