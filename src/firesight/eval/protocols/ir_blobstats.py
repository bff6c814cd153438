"""``ir-blobstats``: LK flow statistics of fire vs hot non-fire blobs on FLAME-T labels
(``docs/notes/infrared.md``).

Per labelled box (pixel grid) and frame: ``(class, c_k, b_k, e_k)`` of the hot blob under the
box — the per-blob circular statistics (51), (53) of its LK flow (blobs more than 20× the box's
area, i.e. merged with terrain, are skipped). Shows whether fire blobs move more incoherently
than hot non-fire objects, the premise of the motion rule. Prints one JSON line per class with
the medians and the shares above the rule's thresholds.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from ...config import Config
from ...ir.motion_rule import motion_rule
from ...ir.thermal import gray_to_rgb, read_thermal
from ...methods.ir import IRCore
from ...pipeline.detector import Stopwatch
from ...types import Frame
from . import Protocol
from ._common import add_ir_config_arguments, ir_config
from .ir_boxes import sequences, site_labels

__all__ = ["blob_flow_statistics", "PROTOCOL"]


def blob_flow_statistics(site: Path, config: Config, max_frames: int | None = None
                         ) -> list[tuple[int, float, float, float]]:
    """``(class, c_k, b_k, e_k)`` per labelled box and frame of one site (module doc)."""
    rows = []
    for files in sequences(site).values():
        core = IRCore(config.ir)
        for k, path in enumerate(files[:max_frames]):
            raw = read_thermal(path)
            st = core(Frame(gray_to_rgb(raw), k, k / 25.0, path.stem, site.name, ir=raw),
                      Stopwatch())
            if st.flow is None:
                continue
            res = motion_rule(st.hot.alpha, st.flow, "circular", "blob")
            h, w = raw.shape
            for cls, (x, y, bw, bh) in site_labels(site, path.stem, w, h):
                under = res.labels[max(y, 0):y + bh, max(x, 0):x + bw]
                under = under[under > 0]
                if under.size == 0:
                    continue
                lab = int(np.bincount(under).argmax())
                if res.stats.k[lab] < 2 or (res.labels == lab).sum() > 20 * bw * bh:
                    continue
                rows.append((cls, float(res.stats.c_k[lab]), float(res.stats.b_k[lab]),
                             float(res.stats.e_k[lab])))
    return rows


def run(args: argparse.Namespace) -> int:
    cfg = ir_config(args)
    rows = []
    for site in args.sites:
        rows += blob_flow_statistics(Path(site), cfg, args.max_frames)
    arr = np.asarray(rows, np.float64).reshape(-1, 4)
    for cls, name in ((1, "fire"), (0, "hot non-fire")):
        a = arr[arr[:, 0] == cls]
        if not len(a):
            continue
        print(json.dumps({"class": cls, "name": name, "blobs": len(a),
                          "median_speed_c_k": round(float(np.median(a[:, 1])), 3),
                          "median_dir_var_b_k": round(float(np.median(a[:, 2])), 3),
                          "median_speed_var_e_k": round(float(np.median(a[:, 3])), 3),
                          "frac_dir_var_ge_1": round(float((a[:, 2] >= 1).mean()), 3),
                          "frac_speed_ge_0.2": round(float((a[:, 1] >= 0.2).mean()), 3)}))
    return 0


def _add(p: argparse.ArgumentParser) -> None:
    p.add_argument("sites", nargs="+", help="thermal-boxes site folders")
    p.add_argument("--max-frames", type=int)
    add_ir_config_arguments(p)


PROTOCOL = Protocol("ir-blobstats",
                    "FLAME-T: LK flow statistics (51), (53) of fire vs hot non-fire blobs",
                    _add, run, __doc__ or "")
