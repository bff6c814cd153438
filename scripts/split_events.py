"""Write the two event halves of an image/mask folder or of an image-level class folder as
folders ``firesight eval`` reads, so a network trained on one half (``firesight train …
--split-events``) is scored by the harness on the other half only.

    .venv/bin/python scripts/split_events.py ../shared/data/smoke-masks/smokeseg-fosp \\
        --out /tmp/smokeseg-split
    firesight eval /tmp/smokeseg-split/events-1 --methods learned-smoke,learned-plume
    .venv/bin/python scripts/split_events.py ../shared/data/image-labels/cair --out /tmp/cair-split

The halves are exactly those of training (:func:`firesight.train.data.event_parts`: the
recording events in name order go alternately to ``events-1`` and ``events-2``; one fire and its
camera views stay on one side). The files are symbolic links into the source folder (nothing is
copied); each half is ``<out>/events-<j>/<the source's last two path parts>/{images,masks}``
(or ``/<class>/`` for a class folder, whose items are named ``<class>/<stem>`` as in training,
each its own event), so the harness names the dataset as it names the source.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from firesight.io.sources import IMAGE_EXTENSIONS
from firesight.train.data import event_of, event_parts


def _link(f: Path, d: Path) -> None:
    d.mkdir(parents=True, exist_ok=True)
    link = d / f.name
    if link.is_symlink() or link.exists():
        link.unlink()
    os.symlink(f.resolve(), link)


def _write_halves(source: Path, out: Path, items: dict[str, list[tuple[str, Path]]]
                  ) -> dict[int, list[str]]:
    """Link each item's files (``(subfolder, file)`` pairs) into the half training gives it;
    returns the item names of each half."""
    part = event_parts(items)
    halves: dict[int, list[str]] = {1: [], 2: []}
    name = Path(*source.resolve().parts[-2:])
    for item in sorted(items):
        j = part[item]
        halves[j].append(item)
        for sub, f in items[item]:
            _link(f, out / f"events-{j}" / name / sub)
    return halves


def split_classes(source: Path, out: Path) -> dict[int, list[str]]:
    """Link the halves of a class folder (``<class>/<image>``) under ``out``; returns the item
    names (``<class>/<stem>``) of each half."""
    items = {f"{d.name}/{p.stem}": [(d.name, p)] for d in sorted(source.iterdir()) if d.is_dir()
             for p in sorted(d.iterdir()) if p.suffix.lower() in IMAGE_EXTENSIONS}
    if not items:
        raise SystemExit(f"{source}: no images/ folder and no class folders with images")
    return _write_halves(source, out, items)


def split(source: Path, out: Path) -> dict[int, list[str]]:
    """Link the halves of ``source`` (``images/`` + ``masks/``, or class folders) under ``out``;
    returns the stems (the item names of a class folder) of each half."""
    if not (source / "images").is_dir():
        return split_classes(source, out)
    images = {p.stem: p for p in sorted((source / "images").iterdir())
              if p.suffix.lower() in IMAGE_EXTENSIONS}
    masks = {p.stem: p for p in sorted((source / "masks").iterdir())
             if p.suffix.lower() in IMAGE_EXTENSIONS}
    missing = sorted(set(images) - set(masks))
    if missing:
        raise SystemExit(f"{source}: no mask for {', '.join(missing[:5])}")
    return _write_halves(source, out, {s: [("images", images[s]), ("masks", masks[s])]
                                       for s in images})


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("source", type=Path,
                    help="folder with images/ and masks/, or with one folder per class")
    ap.add_argument("--out", type=Path, required=True, help="output folder")
    a = ap.parse_args(argv)
    halves = split(a.source, a.out)
    for j, stems in halves.items():
        print(f"events-{j}: {len(stems)} images of "
              f"{len({event_of(s) for s in stems})} events -> {a.out / f'events-{j}'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
