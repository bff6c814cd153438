"""Write the labelled frames of a FURG video (video + XML of flame boxes) as a YOLO still
folder, so ``firesight eval`` reads each frame as an unrelated photo: a held-out box set for
what method ``learned`` does on stills (docs/learned.md, "A scene encoder for stills").

    .venv/bin/python scripts/furg_stills.py ../shared/data/visible-fire-boxes/furg-house6 \\
        --out /tmp/furgst --step 3
    firesight eval /tmp/furgst --methods learned

Every ``step``-th labelled frame becomes ``<out>/<video folder>-stills/images/<frame>.png``
with ``labels/<frame>.txt`` (class 0 = fire, YOLO: centre and size, normalised; an empty file
for a frame labelled fire-free) and ``data.yaml`` naming the class. Frames the XML does not
label are skipped, as the harness skips them on the video.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import cv2

from firesight.eval.datasets.furg import FurgClip, furg_clips


def write_stills(source: Path, out: Path, step: int = 1) -> int:
    """Write the stills of the FURG clip in ``source`` under ``out``; returns how many."""
    clips = [c for c in furg_clips(source, source.parent.name, source.name, "fire")
             if isinstance(c, FurgClip) and c.video is not None]
    if len(clips) != 1:
        raise SystemExit(f"{source}: expected one FURG video + XML pair, found {len(clips)}")
    d = out / f"{source.name}-stills"
    (d / "images").mkdir(parents=True, exist_ok=True)
    (d / "labels").mkdir(exist_ok=True)
    (d / "data.yaml").write_text("names:\n  0: fire\n")
    n = 0
    for s in clips[0].samples("visible"):
        if s.label is None or s.index % step:
            continue
        h, w = s.image.shape[:2]
        cv2.imwrite(str(d / "images" / f"{s.name}.png"), cv2.cvtColor(s.image, cv2.COLOR_RGB2BGR))
        (d / "labels" / f"{s.name}.txt").write_text("".join(
            f"0 {(x + bw / 2) / w:.6f} {(y + bh / 2) / h:.6f} {bw / w:.6f} {bh / h:.6f}\n"
            for x, y, bw, bh in s.label.boxes or ()))
        n += 1
    return n


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("source", type=Path, help="folder with a FURG video and its boxes XML")
    ap.add_argument("--out", type=Path, required=True, help="output folder")
    ap.add_argument("--step", type=int, default=1, help="every N-th frame (default 1)")
    a = ap.parse_args(argv)
    if a.step < 1:
        ap.error(f"--step must be ≥ 1, got {a.step}")
    print(f"{write_stills(a.source, a.out, a.step)} labelled frames -> "
          f"{a.out / (a.source.name + '-stills')}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
