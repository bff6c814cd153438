"""The reference pages in docs/methods/ stay true to the code: every configuration key is listed
with its default on its method's page, every old flat [motion] key and every preset value is
listed, and every relative link in the docs and the README resolves."""

from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path

import pytest

from firesight.config import Config
from firesight.config.loader import toml_fields
from firesight.config.motion import FLAT_KEYS
from firesight.config.presets import load_preset, preset_names

ROOT = Path(__file__).resolve().parents[1]
METHODS = ROOT / "docs" / "methods"

#: Top-level section → the reference page that documents its keys.
PAGES = {"colour": "colour.md", "opening": "tail.md", "blobs": "tail.md", "tracker": "tail.md",
         "alarm": "tail.md", "motion": "visible.md", "ir": "infrared.md", "fusion": "fusion.md",
         "smoke": "smoke.md", "learned": "learned.md"}

_HEADING = re.compile(r"^#+ ")
_SECTION = re.compile(r"`\[([\w.]+)\]`")
_ROW = re.compile(r"^\| `(\w+)` \| `([^`]*)`")
_INLINE_ROW = re.compile(r"^\| `\[([\w.]+)\] (\w+)` \| `([^`]*)`")


def _defaults(obj: object, prefix: str = "") -> dict[str, object]:
    out: dict[str, object] = {}
    for f in toml_fields(obj):
        v = getattr(obj, f.name)
        key = f"{prefix}.{f.name}" if prefix else f.name
        if dataclasses.is_dataclass(v):
            out |= _defaults(v, key)
        else:
            out[key] = v
    return out


def documented_defaults(text: str) -> dict[str, str]:
    """``{dotted key: default as written}`` from a page's parameter tables: rows
    ``| `key` | `default` |`` under a heading naming ``[section]``, and rows
    ``| `[section] key` | `default` |``."""
    found: dict[str, str] = {}
    section = None
    for line in text.splitlines():
        if _HEADING.match(line):
            m = _SECTION.search(line)
            section = m.group(1) if m else None
            continue
        m = _INLINE_ROW.match(line)
        if m:
            found.setdefault(f"{m.group(1)}.{m.group(2)}", m.group(3))
            continue
        m = _ROW.match(line)
        if m and section:
            found.setdefault(f"{section}.{m.group(1)}", m.group(2))
    return found


def _matches(written: str, value: object) -> bool:
    if isinstance(value, bool):
        return written == str(value).lower()  # as a TOML file spells it
    if isinstance(value, str):
        return written == f'"{value}"'
    if isinstance(value, tuple):
        return written == "[" + ", ".join(repr(x) for x in value) + "]"
    if isinstance(value, float) and math.isinf(value):
        return written == ("-inf" if value < 0 else "inf")
    if isinstance(value, float):
        number = written.split()[0].rstrip("…")
        try:
            return math.isclose(float(number), value, rel_tol=1e-6)
        except ValueError:
            return False
    return written == repr(value)


def test_parser_reads_a_table_and_ignores_other_sections():
    text = ("## `[alarm]`\n| key | default |\n|---|---|\n| `n` | `6` | frames |\n"
            "## Example\n| `m` | `10` |\n| `[colour] rule` | `\"chen\"` |\n")
    assert documented_defaults(text) == {"alarm.n": "6", "colour.rule": '"chen"'}
    assert _matches("0.7853981… (π/4)", math.pi / 4)
    assert not _matches("0.5", 0.05)
    assert not _matches('"mean"', "median")


@pytest.mark.parametrize("key, value", sorted(_defaults(Config()).items()))
def test_every_config_key_is_documented_with_its_default(key, value):
    page = METHODS / PAGES[key.split(".")[0]]
    found = documented_defaults(page.read_text(encoding="utf-8"))
    assert key in found, f"{key} is not in the parameter tables of {page.name}"
    assert _matches(found[key], value), (
        f"{page.name} gives {key} = {found[key]}, the code's default is {value!r}")


def test_every_old_flat_motion_key_is_listed():
    text = (METHODS / "visible.md").read_text(encoding="utf-8")
    table = text[text.index("### Old flat keys"):]
    table = table[:table.index("\n### ", 1)]
    for old, new in FLAT_KEYS.items():
        assert f"`{old}`" in table, f"old key {old} (now motion.{new}) missing in visible.md"


def _leaves(data: dict, prefix: str = "") -> dict[str, object]:
    out: dict[str, object] = {}
    for k, v in data.items():
        key = f"{prefix}.{k}" if prefix else k
        out |= _leaves(v, key) if isinstance(v, dict) else {key: v}
    return out


@pytest.mark.parametrize("name", preset_names())
def test_every_preset_value_is_in_the_preset_table(name):
    page = {"learned": "learned.md"}.get(name, "visible.md")
    text = (METHODS / page).read_text(encoding="utf-8")
    table = text[text.index("### Presets"):]
    header = next(line for line in table.splitlines() if line.startswith("| key |"))
    column = [c.strip() for c in header.strip("|").split("|")].index(f"`{name}`")
    rows = {}
    for line in table.splitlines():
        m = re.match(r"^\| `\[([\w.]+)\] (\w+)` \|", line)
        if m:
            cells = [c.strip() for c in line.strip("|").split("|")]
            rows[f"{m.group(1)}.{m.group(2)}"] = cells[column].strip("`()")
    for key, value in _leaves(load_preset(name)).items():
        assert key in rows, f"preset {name}: {key} missing in the preset table"
        want = str(value).lower() if isinstance(value, bool) else str(value)  # TOML spelling
        assert rows[key] == want, f"preset {name}: {key} is {value!r}, table {rows[key]}"


def _markdown_files() -> list[Path]:
    return sorted((ROOT / "docs").rglob("*.md")) + [ROOT / "README.md"]


@pytest.mark.parametrize("path", _markdown_files(), ids=lambda p: str(p.relative_to(ROOT)))
def test_relative_links_resolve(path):
    text = path.read_text(encoding="utf-8")
    for link in re.findall(r"\]\(([^)\s]+)\)", text):
        if re.match(r"^[a-z]+:", link) or link.startswith("#"):
            continue
        target = (path.parent / link.split("#")[0]).resolve()
        assert target.exists(), f"{path.relative_to(ROOT)}: broken link {link}"
