"""``scripts/split_events.py``: the harness's event halves are exactly training's."""

from __future__ import annotations

from pathlib import Path

import pytest

from firesight.train.data import load_sources

from ..conftest import load_script


def _training_halves(shared_data: Path, name: str) -> dict[str, list[str]]:
    return {s.name: sorted(it.name for it in s.items) for s in load_sources(
        shared_data, include=[f"{name}:*"], max_side=64, split_events=[name])}


def _linked_masks(root: Path) -> list[str]:
    return sorted(p.stem for p in (root / "images").iterdir())


def _linked_classes(root: Path) -> list[str]:
    return sorted(f"{d.name}/{p.stem}" for d in root.iterdir() for p in d.iterdir())


@pytest.mark.parametrize("name,count,linked", [
    ("smoke-masks/smokeseg-fosp", 24, _linked_masks),   # images/ + masks/, split by fire
    ("image-labels/cair", 272, _linked_classes),         # class folders, one event per photo
])
def test_halves_equal_the_training_split(shared_data: Path, tmp_path: Path, name: str,
                                         count: int, linked) -> None:
    script = load_script("split_events")
    src = shared_data / name
    halves = script.split(src, tmp_path)
    parts = _training_halves(shared_data, name)
    for j in (1, 2):
        assert halves[j] == parts[f"{name}:events-{j}"]
        assert linked(tmp_path / f"events-{j}" / name) == halves[j]
    assert not set(halves[1]) & set(halves[2]) and len(halves[1]) + len(halves[2]) == count
    assert script.main([str(src), "--out", str(tmp_path)]) == 0  # rerun over existing links


def test_a_missing_mask_is_named(tmp_path: Path) -> None:
    script = load_script("split_events")
    (tmp_path / "src" / "images").mkdir(parents=True)
    (tmp_path / "src" / "masks").mkdir()
    (tmp_path / "src" / "images" / "a_b__1_2.jpg").write_bytes(b"")
    with pytest.raises(SystemExit, match="no mask for a_b__1_2"):
        script.split(tmp_path / "src", tmp_path / "out")


def test_a_folder_without_images_is_named(tmp_path: Path) -> None:
    script = load_script("split_events")
    (tmp_path / "src" / "fire").mkdir(parents=True)
    with pytest.raises(SystemExit, match="no images/ folder and no class folders"):
        script.split(tmp_path / "src", tmp_path / "out")
