"""The model card of an ``ir-learned`` verifier (Markdown next to the model file)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ..ir.features import FEATURE_NAMES
from ..ir.verifier import VerifierModel

__all__ = ["write_card", "card_text"]

_SOURCES = {
    "flame-t": ("flame_t_thermal.txt", "FLAME-T (Galvan-Hernandez et al., IEEE TGRS 2026; "
                "github AntonioIDeTIC/IFTH), ground-based LWIR, cameras FLIR A35 / Lepton / Tau",
                "CC BY-NC 4.0"),
    "flame3": ("flame3_thresholding_samples.txt", "FLAME 3 sample triplets "
               "(mnmarinaccio/FLAME3_ThresholdingUtils; arXiv:2412.02831), UAV radiometric TIFF, "
               "masks derived by thresholding temperature", "CC BY-NC 4.0"),
}


def _f(v: Any, nd: int = 3) -> str:
    if isinstance(v, float):
        return "nan" if v != v else f"{v:.{nd}f}"
    return str(v)


def card_text(model: VerifierModel, report: dict[str, Any], data_root: Path | None = None
              ) -> str:
    m = model.meta
    lines = [
        "# Model card: `ir-learned` candidate verifier",
        "",
        "Gradient-boosted trees (scikit-learn `HistGradientBoostingClassifier`, "
        f"version {m.get('sklearn_version', '?')} at train time) flattened to JSON and "
        "evaluated with NumPy at run time (`firesight.ir.verifier`). Decides, for each "
        "candidate hot spot of `ir-learned` (spot score ≥ "
        f"{model.candidate['prominence']:g} grey levels, extent {model.candidate['extent']:g}), "
        "whether it is a fire.",
        "",
        f"- **Command**: `{m.get('command', '?')}`",
        f"- **Seed**: {m.get('seed')}; hyper-parameters (fixed, not tuned): `{m.get('hyper')}`",
        f"- **Decision threshold**: P(fire) ≥ **{model.threshold:.4f}**, chosen on the "
        "leave-one-site-out out-of-fold predictions (validation only) as the lowest threshold "
        f"with ≤ {report.get('max_false')} false boxes per frame pooled over the sites.",
        f"- **Input it was built for**: thermal image kinds {', '.join(model.kinds)}; frame "
        f"size {model.min_size[1]}×{model.min_size[0]} … {model.max_size[1]}×"
        f"{model.max_size[0]} px (others are refused with an error).",
        f"- **Features** ({len(FEATURE_NAMES)}): " + ", ".join(f"`{n}`" for n in model.features),
        "",
        "## Training data and licences",
        "",
        f"Rows (candidates): {m.get('rows')}, of which fire {m.get('fire_rows')} and on labelled "
        f"hot non-fire objects (class 0: vehicles, roofs, people — the hard negatives) "
        f"{m.get('hot_rows')}. Groups (sites): {', '.join(m.get('trained_on', []))}; "
        f"triplets: {', '.join(m.get('triplets', [])) or 'none'}.",
        "",
        "| source | what | licence | provenance file |",
        "|---|---|---|---|",
    ]
    for _key, (fname, what, lic) in _SOURCES.items():
        if _key == "flame3" and not m.get("triplets"):
            continue  # not trained on (docs: measured on the FLAME 3 stills only)
        lines.append(f"| {_key} | {what} | {lic} | `sources/{fname}` of the data root |")
    lines += [
        "",
        "The data is not redistributed with firesight (non-commercial licences); only the "
        "trained tree parameters are. The data is CC BY-NC 4.0: the model file inherits "
        "that non-commercial condition as far as it is a derivative of the data.",
        "",
        "## Validation protocol",
        "",
        "Nested leave-one-site-out: for each held-out site the trees are fitted on the other "
        "sites and the threshold chosen by an inner leave-one-site-out over those other sites; "
        "the held-out site is then scored at that threshold. The held-out site influences "
        "neither the trees nor the threshold. Scores here are candidate-level (a kept "
        "candidate's box as the detection, before growth and tracking; hit = IoU ≥ 0.1 or "
        "centre inside the fire box, as `firesight eval` counts); `docs/notes/infrared.md` has the "
        "full-method scores from `firesight eval`.",
        "",
        "| held-out site | threshold | frames | fire hit rate | false boxes/frame | "
        "on hot objects/frame | candidate precision | candidate recall |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for site, e in report.get("per_site", {}).items():
        b = e.get("boxes", {})
        c = e["candidates"]
        lines.append(f"| {site} | {_f(e['threshold'])} | {b.get('frames', '–')} | "
                     f"{_f(b.get('hit_rate', float('nan')))} | "
                     f"{_f(b.get('false_per_frame', float('nan')), 2)} | "
                     f"{_f(b.get('hot_false_per_frame', float('nan')), 2)} | "
                     f"{_f(c['precision'])} | {_f(c['recall'])} |")
    lines += ["", "Per camera (held-out site, its nested threshold):", "",
              "| site | camera | frames | fire hit rate | false boxes/frame | on hot objects |",
              "|---|---|---|---|---|---|"]
    for site, e in report.get("per_site", {}).items():
        for cam, b in e.get("per_camera", {}).items():
            lines.append(f"| {site} | {cam} | {b['frames']} | {_f(b['hit_rate'])} | "
                         f"{_f(b['false_per_frame'], 2)} | {_f(b['hot_false_per_frame'], 2)} |")
    oof = report.get("oof_boxes")
    if oof:
        lines += ["", f"Out-of-fold over all sites at the shipped threshold "
                  f"{_f(report.get('oof_threshold'), 4)} (the threshold was chosen on these "
                  f"same predictions, so this row is not an independent score): hit rate "
                  f"{_f(oof['hit_rate'])}, false boxes/frame {_f(oof['false_per_frame'], 2)}."]
    lines += ["", "## Limits", "",
              "- Trained on ground-camera sites of three cameras (FLIR A35, Lepton, Tau; "
              "8-bit frames). °C frames (UAV stills) are accepted — the features are computed "
              "on the same 8-bit intensity — and were measured (docs/notes/infrared.md), not "
              "trained "
              "on unless `--triplets` was given. A new camera type or scene (sea, city, an "
              "airborne video with a burned-in display) is outside what was validated.",
              "- Persistence, flicker and motion features need a frame sequence; on single "
              "stills they are missing (NaN) and the trees use the missing-value branches "
              "learned from the first frames of each sequence and the stills.",
              ""]
    return "\n".join(lines)


def write_card(path: Path, model: VerifierModel, report: dict[str, Any],
               data_root: Path | None = None) -> None:
    path.write_text(card_text(model, report, data_root))
