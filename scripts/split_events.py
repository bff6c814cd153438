"""Write the two event halves of an image/mask folder as folders ``firesight eval`` reads, so a
network trained on one half (``firesight train … --split-events``) is scored by the harness on
the other half only.

    .venv/bin/python scripts/split_events.py ../shared/data/smoke-masks/smokeseg-fosp \\
        --out /tmp/smokeseg-split
    firesight eval /tmp/smokeseg-split/events-1 --methods learned-smoke,learned-plume

The halves are exactly those of training (:func:`firesight.train.data.event_parts`: the
recording events in name order go alternately to ``events-1`` and ``events-2``; one fire and its
camera views stay on one side). The files are symbolic links into the source folder (nothing is
copied); each half is ``<out>/events-<j>/<the source's last two path parts>/{images,masks}``,
so the harness names the dataset as it names the source.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from firesight.train.data import event_of, event_parts

IMAGE_EXTS = (".jpg", ".jpeg", ".png", ".bmp")


def split(source: Path, out: Path) -> dict[int, list[str]]:
    """Link the halves of ``source`` (``images/`` + ``masks/``) under ``out``; returns the stems
    of each half."""
    images = {p.stem: p for p in sorted((source / "images").iterdir())
              if p.suffix.lower() in IMAGE_EXTS}
    masks = {p.stem: p for p in sorted((source / "masks").iterdir())
             if p.suffix.lower() in IMAGE_EXTS}
    missing = sorted(set(images) - set(masks))
    if missing:
        raise SystemExit(f"{source}: no mask for {', '.join(missing[:5])}")
    part = event_parts(images)
    halves: dict[int, list[str]] = {1: [], 2: []}
    name = Path(*source.resolve().parts[-2:])
    for stem in sorted(images):
        j = part[stem]
        halves[j].append(stem)
        for sub, f in (("images", images[stem]), ("masks", masks[stem])):
            d = out / f"events-{j}" / name / sub
            d.mkdir(parents=True, exist_ok=True)
            link = d / f.name
            if link.is_symlink() or link.exists():
                link.unlink()
            os.symlink(f.resolve(), link)
    return halves


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("source", type=Path, help="folder with images/ and masks/")
    ap.add_argument("--out", type=Path, required=True, help="output folder")
    a = ap.parse_args(argv)
    halves = split(a.source, a.out)
    for j, stems in halves.items():
        print(f"events-{j}: {len(stems)} images of "
              f"{len({event_of(s) for s in stems})} events -> {a.out / f'events-{j}'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
