"""Compare two ``metrics.json`` files of ``firesight eval``: every number, per entry.

    .venv/bin/python scripts/compare_metrics.py BASE/metrics.json NEW/metrics.json [--tol 0]

Entries are matched by (method, dataset, clip), summaries by (method, dataset); the
not-applicable pairs, failures and dataset issues are compared as sets. Ignored: timing by design
(every ``speed`` section, ``run``, any ``seconds``/``fps`` key) and where the data lay (the
dataset argument is replaced by ``<DATA>`` in every string, and ``root`` keys are dropped), so two
runs from different checkouts compare equal when their numbers are equal. Numbers are compared
exactly unless ``--tol`` gives an absolute tolerance. Exit 0 when equal, 1 with a readable diff
(one line per differing value), 2 on unreadable input.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

IGNORED_KEYS = frozenset({"speed", "run", "seconds", "fps", "root"})


def _clean(value: Any, root: str) -> Any:
    if isinstance(value, dict):
        return {k: _clean(v, root) for k, v in value.items() if k not in IGNORED_KEYS}
    if isinstance(value, list):
        return [_clean(v, root) for v in value]
    if isinstance(value, str) and root:
        return value.replace(root, "<DATA>")
    return value


def _load(path: Path) -> dict[str, Any]:
    p = path / "metrics.json" if path.is_dir() else path
    doc = json.loads(p.read_text(encoding="utf-8"))
    if not isinstance(doc, dict) or "entries" not in doc:
        raise ValueError(f"{p}: not a firesight metrics.json (no 'entries')")
    return _clean(doc, str(doc.get("dataset", "")).rstrip("/"))


def _equal(a: Any, b: Any, tol: float) -> bool:
    if isinstance(a, bool) or isinstance(b, bool):
        return a is b
    if isinstance(a, int | float) and isinstance(b, int | float):
        if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
            return True
        return a == b if tol == 0 else abs(a - b) <= tol
    return a == b


def _diff(a: Any, b: Any, where: str, tol: float, out: list[str]) -> None:
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b)):
            if k not in b:
                out.append(f"{where}.{k}: only in BASE ({json.dumps(a[k])[:80]})")
            elif k not in a:
                out.append(f"{where}.{k}: only in NEW ({json.dumps(b[k])[:80]})")
            else:
                _diff(a[k], b[k], f"{where}.{k}", tol, out)
    elif isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _diff(x, y, f"{where}[{i}]", tol, out)
    elif not _equal(a, b, tol):
        out.append(f"{where}: BASE {json.dumps(a)[:120]} != NEW {json.dumps(b)[:120]}")


def _keyed(items: list[dict[str, Any]], keys: tuple[str, ...]) -> dict[str, dict[str, Any]]:
    return {"/".join(str(it.get(k)) for k in keys): it for it in items}


def _as_set(items: list[Any]) -> set[str]:
    return {json.dumps(i, sort_keys=True) for i in items}


def compare(base: dict[str, Any], new: dict[str, Any], tol: float = 0.0) -> list[str]:
    """Differences between two cleaned metrics documents, one readable line each."""
    out: list[str] = []
    for section, keys in (("entries", ("method", "dataset", "clip")),
                          ("summary", ("method", "dataset"))):
        a, b = _keyed(base.get(section, []), keys), _keyed(new.get(section, []), keys)
        for k in sorted(set(a) - set(b)):
            out.append(f"{section}[{k}]: only in BASE")
        for k in sorted(set(b) - set(a)):
            out.append(f"{section}[{k}]: only in NEW")
        for k in sorted(set(a) & set(b)):
            _diff(a[k], b[k], f"{section}[{k}]", tol, out)
    for section in ("not_applicable", "failures", "issues"):
        a_set, b_set = _as_set(base.get(section, [])), _as_set(new.get(section, []))
        out += [f"{section}: only in BASE {s}" for s in sorted(a_set - b_set)]
        out += [f"{section}: only in NEW {s}" for s in sorted(b_set - a_set)]
    for key in sorted((set(base) | set(new)) - {"entries", "summary", "not_applicable",
                                                 "failures", "issues", "dataset"}):
        _diff(base.get(key), new.get(key), key, tol, out)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("base", type=Path, help="metrics.json (or its folder) before")
    ap.add_argument("new", type=Path, help="metrics.json (or its folder) after")
    ap.add_argument("--tol", type=float, default=0.0, help="absolute tolerance (default exact)")
    args = ap.parse_args(argv)
    try:
        base, new = _load(args.base), _load(args.new)
    except (OSError, ValueError) as exc:
        print(f"compare_metrics: {exc}", file=sys.stderr)
        return 2
    diffs = compare(base, new, args.tol)
    n = len(base["entries"])
    if diffs:
        print(f"{len(diffs)} difference(s) between {args.base} and {args.new}:")
        for d in diffs:
            print(f"  {d}")
        return 1
    print(f"equal: {n} entries, {len(base['summary'])} summaries "
          f"(timings and paths ignored)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
