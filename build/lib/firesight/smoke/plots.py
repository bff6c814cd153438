"""Figures of thesis Chapter 5 (matplotlib, Agg backend, files only).

- :func:`plot_memberships` — membership functions of I, Ts and the output before (Fig. 5.4) and
  after (Fig. 5.6) EKF tuning, one panel per variable, initial dashed, tuned solid.
- :func:`plot_comparison` — rows of original | Otsu | proposed (Fig. 5.5).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .fuzzy import INPUT_SETS, OUTPUT_SETS, membership
from .params import FuzzyParams

__all__ = ["plot_memberships", "plot_comparison"]


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_memberships(before: FuzzyParams, after: FuzzyParams | None, path: str | Path,
                     title: str = "") -> Path:
    """Three panels (I, Ts, output): dashed = ``before`` (Fig. 5.4), solid = ``after``
    (Fig. 5.6)."""
    plt = _pyplot()
    fig, axes = plt.subplots(3, 1, figsize=(7, 8))
    panels = [
        ("(a) input 1: intensity I", "intensity", INPUT_SETS, (100, 255)),
        ("(b) input 2: RGB spread Ts", "spread", INPUT_SETS, (0, 60)),
        ("(c) output: smoke likelihood y", "output", OUTPUT_SETS, (-0.1, 1.1)),
    ]
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for ax, (label, var, names, (lo, hi)) in zip(axes, panels, strict=True):
        sets_b = getattr(before, var)
        sets_a = getattr(after, var) if after is not None else None
        lo = min(lo, float((sets_b.centre - sets_b.lower).min()))
        hi = max(hi, float((sets_b.centre + sets_b.upper).max()))
        if sets_a is not None:
            lo = min(lo, float((sets_a.centre - sets_a.lower).min()))
            hi = max(hi, float((sets_a.centre + sets_a.upper).max()))
        z = np.linspace(lo, hi, 1200)
        fb = membership(z, sets_b)
        fa = membership(z, sets_a) if sets_a is not None else None
        for k, name in enumerate(names):
            col = colours[k % len(colours)]
            ax.plot(z, fb[k], "--" if fa is not None else "-", color=col, lw=1.2,
                    label=f"{name} initial" if fa is not None else name)
            if fa is not None:
                ax.plot(z, fa[k], "-", color=col, lw=2, label=f"{name} tuned")
        ax.set_title(label, fontsize=10)
        ax.set_ylim(0, 1.08)
        ax.set_ylabel("membership")
        ax.legend(fontsize=6, ncol=5, loc="upper center", bbox_to_anchor=(0.5, -0.12))
    if title:
        fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(p, dpi=110)
    plt.close(fig)
    return p


def plot_comparison(rows: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray]],
                    path: str | Path, names: Sequence[str] | None = None,
                    truth: Sequence[np.ndarray | None] | None = None) -> Path:
    """Fig. 5.5: each row = (original RGB, Otsu mask, proposed mask); the ground-truth outline is
    drawn in the mask panels when ``truth`` is given."""
    plt = _pyplot()
    n = len(rows)
    fig, axes = plt.subplots(n, 3, figsize=(9, 3 * n), squeeze=False)
    for r, (img, otsu, prop) in enumerate(rows):
        panels = [(img, "Original"), (otsu, "Otsu method"), (prop, "Proposed method")]
        for c, (im, label) in enumerate(panels):
            ax = axes[r][c]
            ax.imshow(im if im.ndim == 3 else im, cmap=None if im.ndim == 3 else "gray")
            if c > 0 and truth is not None and truth[r] is not None:
                ax.contour(truth[r].astype(float), levels=[0.5], colors="red", linewidths=0.8)
            ax.set_xticks([])
            ax.set_yticks([])
            if r == 0:
                ax.set_title(label, fontsize=10)
            if c == 0 and names is not None:
                ax.set_ylabel(names[r][:28], fontsize=7)
    fig.tight_layout()
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(p, dpi=90)
    plt.close(fig)
    return p
