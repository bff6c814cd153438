"""Where the faithful ``visible`` loses the colour layer's fire pixels (docs/motion.md).

    .venv/bin/python scripts/motion_breakdown.py [--limit 40] [--data DIR]

For each labelled clip, of the true fire pixels the colour rule finds (frames 2…N: the first has
no motion evidence), the fraction that survives the motion rule (P_FC ∧ P_FM) and then the
opening, for three settings of the thesis rule: as shipped (f̄ = π/4, c = 0.1), without the
angle test (f̄ = 0: essential pixels (20) only), and with neither (f̄ = 0, c = 0: any OMT flow).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from motion_eval import load_clip

from firesight.config import config_from_dict
from firesight.methods.visible import VisibleDetector
from firesight.types import Frame

VARIANTS = {
    "shipped (f̄ = π/4, c = 0.1)": {},
    "f̄ = 0 (essential pixels only)": {"f_bar": 0.0},
    "f̄ = 0, c = 0 (any OMT flow)": {"f_bar": 0.0, "c": 0.0},
}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", default="../shared/data/visible-fire-video")
    ap.add_argument("--limit", type=int, default=40, help="first N frames of each clip")
    args = ap.parse_args(argv)
    clips = sorted(p for p in Path(args.data).iterdir() if (p / "frames").is_dir())
    print("| clip | " + " | ".join(f"{v}: motion / +opening" for v in VARIANTS) + " |")
    print("|---|" + "---|" * len(VARIANTS))
    for clip in clips:
        imgs, masks = load_clip(clip, args.limit)
        cells = []
        for kw in VARIANTS.values():
            cfg = config_from_dict({"motion": {"rule": kw}})
            det = VisibleDetector(cfg)
            found = kept = final = 0
            for k, (img, gt) in enumerate(zip(imgs, masks, strict=True)):
                r = det.process(Frame(img, k, k / 15.0, f"{k:04d}", clip.name))
                if k == 0:
                    continue
                col = r.stages["colour"] & gt
                found += int(col.sum())
                kept += int((col & r.stages["motion"]).sum())
                final += int((r.mask & gt).sum())
            cells.append(f"{kept / max(found, 1):.2f} / {final / max(found, 1):.2f}")
        print(f"| {clip.name} | " + " | ".join(cells) + " |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
