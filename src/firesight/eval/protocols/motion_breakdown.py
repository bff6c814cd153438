"""``motion-breakdown``: where the faithful ``visible`` loses the colour layer's fire pixels
(``docs/notes/motion.md``).

For each labelled clip (first ``--limit`` frames, read as in :mod:`.motion`), of the true fire
pixels the colour rule finds (frames 2…N: the first has no motion evidence), the fraction that
survives the motion rule (P_FC ∧ P_FM) and then the opening, for three settings of the thesis
rule: as shipped (f̄ = π/4, c = 0.1), without the angle test (f̄ = 0: essential pixels (20)
only), and with neither (f̄ = 0, c = 0: any OMT flow). ``–`` when the colour rule finds none.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ...config import config_from_dict
from ...methods.visible import VisibleDetector
from ...types import Frame
from .. import metrics as M
from . import Protocol
from ._common import default_data, fmt
from .motion import FPS, labelled_clips, load_clip

__all__ = ["VARIANTS", "PROTOCOL"]

VARIANTS = {
    "shipped (f̄ = π/4, c = 0.1)": {},
    "f̄ = 0 (essential pixels only)": {"f_bar": 0.0},
    "f̄ = 0, c = 0 (any OMT flow)": {"f_bar": 0.0, "c": 0.0},
}


def run(args: argparse.Namespace) -> int:
    clips = labelled_clips(Path(args.data))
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
                r = det.process(Frame(img, k, k / FPS, f"{k:04d}", clip.name))
                if k == 0:
                    continue
                col = r.stages["colour"] & gt
                found += int(col.sum())
                kept += int((col & r.stages["motion"]).sum())
                final += int((r.mask & gt).sum())
            cells.append(f"{fmt(M.ratio(kept, found), 2)} / {fmt(M.ratio(final, found), 2)}")
        print(f"| {clip.name} | " + " | ".join(cells) + " |", flush=True)
    return 0


def _add(p: argparse.ArgumentParser) -> None:
    p.add_argument("--data", default=str(default_data() / "visible-fire-video"))
    p.add_argument("--limit", type=int, default=40, help="first N frames of each clip")


PROTOCOL = Protocol("motion-breakdown",
                    "visible: share of the colour layer's true fire pixels kept by the motion "
                    "rule and the opening, three rule settings", _add, run, __doc__ or "")
