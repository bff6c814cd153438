"""The fuzzy rule base of the smoke system (spec §7, Table 5.1): 25 rules "IF Ts is A AND I is
B THEN y is C" as a 5×5 table of output-set indices, the printed table and its corrected form."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..tomlfile import read_toml

__all__ = ["N_SETS", "INPUT_SETS", "OUTPUT_SETS", "RuleBase", "RULE_TABLES", "TABLE_5_1",
           "CORRECTED", "get_rules"]

N_SETS = 5
"""Fuzzy sets per variable (ZE, PS, PM, PB, PVB / Z, S, M, B, VB)."""

INPUT_SETS = ("ZE", "PS", "PM", "PB", "PVB")
OUTPUT_SETS = ("Z", "S", "M", "B", "VB")


@dataclass(frozen=True, eq=False)
class RuleBase:
    """A 5×5 rule table: ``table[k, i]`` = output set index for Ts set ``k`` and I set ``i``
    (rows Ts, columns I, as printed in Table 5.1)."""

    table: np.ndarray
    name: str = "custom"

    def __post_init__(self) -> None:
        t = np.asarray(self.table)
        if t.shape != (N_SETS, N_SETS):
            raise InputError(f"rule table {self.name!r}", f"expected 5×5, got shape {t.shape}")
        if not np.issubdtype(t.dtype, np.integer) or t.min() < 0 or t.max() >= N_SETS:
            raise InputError(f"rule table {self.name!r}", "entries must be output set indices 0–4")
        t = t.astype(np.int64).copy()
        t.flags.writeable = False
        object.__setattr__(self, "table", t)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, RuleBase) and np.array_equal(self.table, other.table)

    def __hash__(self) -> int:
        return hash(self.table.tobytes())

    def output_of(self, ts_set: str, i_set: str) -> str:
        """The consequent of rule "IF Ts is ``ts_set`` AND I is ``i_set``" (set names)."""
        try:
            k, i = INPUT_SETS.index(ts_set), INPUT_SETS.index(i_set)
        except ValueError:
            raise InputError("fuzzy set", f"input sets are {INPUT_SETS}, got "
                             f"{ts_set!r}, {i_set!r}") from None
        return OUTPUT_SETS[int(self.table[k, i])]

    def names(self) -> list[list[str]]:
        """The table as output set names, rows Ts ZE…PVB."""
        return [[OUTPUT_SETS[int(v)] for v in row] for row in self.table]

    @classmethod
    def from_names(cls, rows: object, name: str = "custom", where: str = "rule table") -> RuleBase:
        """From 5 rows of 5 output set names (``"Z"``, ``"S"``, ``"M"``, ``"B"``, ``"VB"``)."""
        if not isinstance(rows, list | tuple) or len(rows) != N_SETS:
            raise InputError(where, f"expected {N_SETS} rows of {N_SETS} output set names")
        out = []
        for r, row in enumerate(rows):
            if not isinstance(row, list | tuple) or len(row) != N_SETS:
                raise InputError(f"{where}[{r}]", f"expected {N_SETS} output set names")
            for c, v in enumerate(row):
                if v not in OUTPUT_SETS:
                    raise InputError(f"{where}[{r}][{c}]",
                                     f"unknown output set {v!r} (known: {', '.join(OUTPUT_SETS)})")
            out.append([OUTPUT_SETS.index(v) for v in row])
        return cls(np.array(out), name)

    @classmethod
    def load(cls, path: str | Path) -> RuleBase:
        """A rule table from a TOML file with ``table = [[…], …]`` (and optional ``name``)."""
        p = Path(path)
        data = read_toml(p, "rule table", InputError)
        if "table" not in data:
            raise InputError(f"{p}: table", "missing")
        return cls.from_names(data["table"], str(data.get("name", p.stem)), f"{p}: table")


TABLE_5_1 = RuleBase.from_names(
    [  # Ts \ I:  ZE    PS    PM    PB    PVB
        ["Z", "Z", "Z", "M", "B"],  # ZE
        ["Z", "Z", "S", "M", "B"],  # PS
        ["S", "S", "M", "B", "VB"],  # PM
        ["M", "M", "M", "B", "VB"],  # PB
        ["M", "M", "M", "B", "VB"],  # PVB
    ],
    "table-5.1",
)
"""Table 5.1 as printed: likelihood grows with I and (contrary to rule (57)) with Ts."""

CORRECTED = RuleBase(TABLE_5_1.table[::-1].copy(), "corrected")
"""Table 5.1 with its rows reversed: likelihood still grows with I but now *falls* with Ts, as
rule (57) (smoke is grey: small channel differences) implies."""

RULE_TABLES: dict[str, RuleBase] = {"table-5.1": TABLE_5_1, "corrected": CORRECTED}


def get_rules(name_or_path: str) -> RuleBase:
    """A rule table by name (``table-5.1``, ``corrected``) or from a TOML file path."""
    if name_or_path in RULE_TABLES:
        return RULE_TABLES[name_or_path]
    p = Path(name_or_path)
    if p.suffix == ".toml" or p.exists():
        return RuleBase.load(p)
    raise InputError("rules", f"unknown rule table {name_or_path!r} "
                     f"(known: {', '.join(RULE_TABLES)}, or a .toml file)")
