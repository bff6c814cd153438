"""The model card (``model_card.json`` + ``model_card.md``) written next to a trained model."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

__all__ = ["source_licence", "write_card", "SOURCE_FILES"]

SOURCE_FILES = {
    "visifire-": "visifire_fireseg_wahyono.txt",
    "yomvol": "web_fire_smoke_yomvol.txt",
    "roboflow-fire8": "roboflow_fire8_cctv.txt",
    "furg-": "furg_fire_dataset.txt",
    "smokeseg": "smokeseg_fosp_samples.txt",
    "fesb": "fesb_smoke_aiformankind_maskrcnn.txt",
    "image-labels/cair": "cair_fire_normal_images.txt",
    "forest250-train": "forest_fire_dataset_250px_training.txt",
    "image-labels/forest250": "forest_fire_dataset_250px_testing.txt",
    "skg-composites": "synthetic_smoke_skg.txt",
}
"""Source-folder name fragment → provenance file in ``<data>/sources/`` (first match wins)."""


def source_licence(data_root: Path, name: str) -> dict[str, str]:
    """The provenance file and its licence line for source ``name`` (empty when unknown)."""
    for frag, fn in SOURCE_FILES.items():
        if frag in name:
            f = Path(data_root) / "sources" / fn
            lic = ""
            if f.is_file():
                for line in f.read_text(encoding="utf-8", errors="replace").splitlines():
                    if line.strip().lower().startswith(("license", "licence")):
                        lic = line.split(":", 1)[1].strip()
                        break
            return {"provenance": f"sources/{fn}", "licence": lic or "not stated"}
    return {"provenance": "", "licence": "unknown (no provenance file)"}


def _fmt(v: Any) -> str:
    if v is None:
        return "–"
    if isinstance(v, float):
        return f"{v:.3f}"
    return str(v)


def card_stem(model_file: str) -> str:
    """The card's file stem beside ``model_file``: ``model_card`` for the shipped
    ``fire_smoke.onnx``, else ``<model stem>_model_card`` (``plume_model_card`` for
    ``plume.onnx``), so two models' cards can live in one folder."""
    stem = Path(model_file).stem
    return "model_card" if stem == "fire_smoke" else f"{stem}_model_card"


def write_card(out_dir: Path, card: dict[str, Any]) -> tuple[Path, Path]:
    """Write ``<stem>.json`` (everything) and ``<stem>.md`` (readable summary), with the stem of
    :func:`card_stem` for the card's model file."""
    out_dir = Path(out_dir)
    stem = card_stem(card["model_file"])
    jp = out_dir / f"{stem}.json"
    jp.write_text(json.dumps(card, indent=1, sort_keys=True) + "\n")
    L = [f"# Model card — {card['model_file']}", ""]
    L += [card.get("summary", ""), ""]
    L += ["## Reproduce", "", "```sh", card["command"], "```", ""]
    L += [f"- seed {card['seed']}, {card['config']['steps']} steps of batch "
          f"{card['config']['batch']} at {card['config']['crop']}×{card['config']['crop']}, "
          f"{card['config']['threads']} thread(s); training took {card['train_seconds'] / 60:.1f} "
          f"min ({card.get('machine', '')})",
          f"- parameters: {card['parameters']:,}; file size {card['file_bytes'] / 1e6:.2f} MB; "
          f"ONNX opset {card['opset']}; max |ONNX − PyTorch| on random input "
          f"{card['export_max_abs_error']:.2e}", ""]
    ens = card.get("ensemble")
    if ens:
        L[-1:-1] = [f"- an ensemble of {ens['members']} networks (seeds "
                    f"{', '.join(map(str, ens['seeds']))}): {ens['rule']}, one graph"]
    L += ["## Output and thresholds", "",
          "Two maps at 1/2 resolution, `fire` and `smoke`, calibrated probabilities "
          "p = sigmoid(logit / T); a pixel is detected when p ≥ threshold.", "",
          "| class | temperature T | threshold (chosen on validation) |", "|---|---|---|"]
    for c in card["classes"]:
        L.append(f"| {c} | {card['temperature'][c]:.2f} | {card['thresholds'][c]:.2f} |")
    L += ["", f"Threshold rule: {card['threshold_rule']}", ""]
    L += ["## Data", "", "| role | source | layout | items | licence (provenance) |",
          "|---|---|---|---|---|"]
    for role in ("train", "pretrain", "validation"):
        for s in card["sources"].get(role, []):
            L.append(f"| {role} | {s['name']} | {s['layout']} | {s['counts']['items']} | "
                     f"{s['licence']} ({s['provenance']}) |")
    L += ["", f"Protocol: {card['protocol']}", ""]
    if card.get("issues"):
        L += [f"Data issues reported and skipped: {len(card['issues'])} (listed in "
              "model_card.json).", ""]
    L += ["## Validation scores per source (held-out sources, at the chosen thresholds)", "",
          "| source | class | pixel P | pixel R | pixel F1 | image TPR | image FPR | pos | neg |",
          "|---|---|---|---|---|---|---|---|---|"]
    for name, per in sorted(card["validation"]["per_source"].items()):
        for c, r in sorted(per.items()):
            L.append(f"| {name} | {c} | {_fmt(r.get('pixel_precision'))} | "
                     f"{_fmt(r.get('pixel_recall'))} | {_fmt(r.get('pixel_f1'))} | "
                     f"{_fmt(r.get('image_tpr'))} | {_fmt(r.get('image_fpr'))} | "
                     f"{r.get('images_positive')} | {r.get('images_negative')} |")
    L += ["", "Pooled over the validation sources:", ""]
    for c, r in sorted(card["validation"]["pooled"].items()):
        L.append(f"- {c}: " + ", ".join(f"{k} {_fmt(v)}" for k, v in r.items()))
    L += ["", "These are validation numbers: the thresholds and the temperature were chosen on "
          "these same sources (the network never trained on them).", ""]
    members = card["validation"].get("members") or []
    if members:
        L += ["### Each member alone (at its own thresholds, chosen by the same rule)", "",
              "| seed | thresholds | pooled |", "|---|---|---|"]
        for m in members:
            th = ", ".join(f"{c} {v:.2f}" for c, v in sorted(m["thresholds"].items()))
            pooled = "; ".join(f"{c}: " + ", ".join(f"{k} {_fmt(v)}" for k, v in r.items()
                                                    if k in ("pixel_f1", "image_tpr",
                                                             "image_fpr"))
                               for c, r in sorted(m["pooled"].items()))
            L.append(f"| {m['seed']} | {th} | {pooled} |")
        L.append("")
    sc = card["validation"].get("source_curves") or {}
    if sc:
        show = (0.3, 0.5, 0.7, 0.9)
        L += ["### Per source at other thresholds (for `[learned] fire_threshold` / "
              "`smoke_threshold`)", "",
              "Pixel F1 · image TPR · image FPR (– where the source has no such label):", "",
              "| source | class | " + " | ".join(f"p ≥ {t}" for t in show) + " |",
              "|---|---|" + "---|" * len(show)]
        for name, per in sorted(sc.items()):
            for c, rows in sorted(per.items()):
                by = {round(r["threshold"], 2): r for r in rows}
                cells = [" · ".join(_fmt(by[t].get(k)) for k in ("pixel_f1", "image_tpr",
                                                                "image_fpr"))
                         if t in by else "" for t in show]
                L.append(f"| {name} | {c} | " + " | ".join(cells) + " |")
        L.append("")
    if card.get("notes"):
        L += ["## Notes", ""] + [f"- {n}" for n in card["notes"]] + [""]
    mp = out_dir / f"{stem}.md"
    mp.write_text("\n".join(L))
    return jp, mp
