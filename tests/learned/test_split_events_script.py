"""``scripts/split_events.py``: the harness's event halves are exactly training's."""

from __future__ import annotations

from pathlib import Path

from firesight.train.data import load_sources

from ..conftest import load_script


def _training_halves(shared_data: Path, name: str) -> dict[str, list[str]]:
    return {s.name: sorted(it.name for it in s.items) for s in load_sources(
        shared_data, include=[f"{name}:*"], max_side=64, split_events=[name])}


def test_halves_equal_the_training_split_on_real_smoke_masks(shared_data: Path,
                                                             tmp_path: Path) -> None:
    script = load_script("split_events")
    src = shared_data / "smoke-masks" / "smokeseg-fosp"
    halves = script.split(src, tmp_path)
    parts = _training_halves(shared_data, "smoke-masks/smokeseg-fosp")
    for j in (1, 2):
        assert halves[j] == parts[f"smoke-masks/smokeseg-fosp:events-{j}"]
        linked = sorted(p.stem for p in
                        (tmp_path / f"events-{j}" / "smoke-masks" / "smokeseg-fosp" /
                         "images").iterdir())
        assert linked == halves[j]
    assert not set(halves[1]) & set(halves[2]) and len(halves[1]) + len(halves[2]) == 24
    assert script.main([str(src), "--out", str(tmp_path)]) == 0  # rerun over existing links


def test_a_missing_mask_is_named(tmp_path: Path) -> None:
    import pytest

    script = load_script("split_events")
    (tmp_path / "src" / "images").mkdir(parents=True)
    (tmp_path / "src" / "masks").mkdir()
    (tmp_path / "src" / "images" / "a_b__1_2.jpg").write_bytes(b"")
    with pytest.raises(SystemExit, match="no mask for a_b__1_2"):
        script.split(tmp_path / "src", tmp_path / "out")


def test_class_folder_halves_equal_the_training_split(shared_data: Path, tmp_path: Path) -> None:
    script = load_script("split_events")
    src = shared_data / "image-labels" / "cair"
    halves = script.split(src, tmp_path)
    parts = _training_halves(shared_data, "image-labels/cair")
    for j in (1, 2):
        assert halves[j] == parts[f"image-labels/cair:events-{j}"]
        root = tmp_path / f"events-{j}" / "image-labels" / "cair"
        linked = sorted(f"{d.name}/{p.stem}" for d in root.iterdir() for p in d.iterdir())
        assert linked == halves[j]
    assert not set(halves[1]) & set(halves[2])
    assert len(halves[1]) + len(halves[2]) == 272


def test_a_folder_without_images_is_named(tmp_path: Path) -> None:
    import pytest

    script = load_script("split_events")
    (tmp_path / "src" / "fire").mkdir(parents=True)
    with pytest.raises(SystemExit, match="no images/ folder and no class folders"):
        script.split(tmp_path / "src", tmp_path / "out")
