"""Typed row schemas of the CSV files a sweep writes: one per file, shared by its writer and its report's reader.

A :class:`RowSchema` names the file's columns in order, each with its type
(:class:`Column`). The sweep writes its rows through :meth:`RowSchema.write`
(the column order is the file's header, exactly), and the report reads them
back through :meth:`RowSchema.read`, which gives each cell its column's type,
so the writer and the reader cannot drift apart. Each technique keeps its
schemas in its own folder (``techniques/<name>/rows.py``).

Types
    ``str`` (empty becomes None), ``int`` (an integer or an error naming the
    line; None when empty and the column is optional), ``float`` (finite, or
    None when empty or not a number), ``number_or_word`` (a float, or the
    stripped text when it is not a number, e.g. pyrender's fixed bias
    ``fixed``).
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

from texval.errors import TexvalError

KINDS = ("str", "int", "float", "number_or_word")


@dataclass(frozen=True)
class Column:
    """One CSV column: its ``name`` (the header cell), its ``kind`` (:data:`KINDS`) and whether every file has it."""

    name: str
    kind: str = "str"
    required: bool = False

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"column {self.name}: kind {self.kind!r} is not one of {', '.join(KINDS)}")


def to_float(s):
    """A cell as a finite float, None when it is empty, not a number or not finite."""
    if s is None:
        return None
    if isinstance(s, (int, float)) and not isinstance(s, bool):
        return float(s) if math.isfinite(float(s)) else None
    s = str(s).strip()
    if not s:
        return None
    try:
        v = float(s)
    except ValueError:
        return None
    return v if math.isfinite(v) else None


def to_int(s):
    """A cell as an int, None when it is empty or not an integer."""
    v = to_float(s)
    if v is None or v != int(v):
        return None
    return int(v)


@dataclass(frozen=True)
class RowSchema:
    """The columns of one CSV file, in order; rows are dicts keyed by column name."""

    file: str
    columns: tuple[Column, ...]

    @property
    def names(self) -> list[str]:
        """The column names, in the file's order."""
        return [c.name for c in self.columns]

    @property
    def required(self) -> list[str]:
        return [c.name for c in self.columns if c.required]

    def write(self, path, rows, extra=()) -> Path:
        """Write ``rows`` (dicts) to ``path`` atomically with the schema's columns, then ``extra`` string columns."""
        from texval.kit.io import write_csv

        return write_csv(path, self.names + list(extra), rows)

    def parse(self, raw: dict, where: str) -> dict:
        """A typed row from a dict of stripped strings (None for empty); ``where`` names the file and line in errors."""
        row = dict(raw)
        bad = []
        for c in self.columns:
            v = row.get(c.name)
            if c.kind == "float":
                row[c.name] = to_float(v)
            elif c.kind == "int":
                row[c.name] = to_int(v)
                if row[c.name] is None and (c.required or v is not None):
                    bad.append(c.name)
            elif c.kind == "number_or_word":
                f = to_float(v)
                row[c.name] = f if f is not None else (v or ("missing" if c.required else None))
            elif c.name in row:
                row[c.name] = v
        if bad:
            got = " and ".join(f"{n} {raw.get(n)!r}" for n in bad)
            raise TexvalError(f"{where}: {got} must be {'an integer' if len(bad) == 1 else 'integers'}")
        return row

    def read(self, path) -> list[dict]:
        """The typed rows of the CSV at ``path`` (blank lines skipped; columns not in the schema stay strings).

        Raises
        ------
        TexvalError
            When the file cannot be read, is not CSV, lacks a required column
            or an integer column holds something else.
        """
        path = Path(path)
        try:
            with open(path, newline="", encoding="utf-8") as f:
                reader = csv.DictReader(f)
                header = [h.strip() for h in (reader.fieldnames or [])]
                missing = [c for c in self.required if c not in header]
                if missing:
                    raise TexvalError(f"{path}: missing column(s) {', '.join(missing)} (header: {', '.join(header)})")
                reader.fieldnames = header
                rows = []
                for n, raw in enumerate(reader, start=2):
                    if not any((v or "").strip() for v in raw.values() if isinstance(v, str)):
                        continue
                    cells = {k: (v.strip() if isinstance(v, str) else v) or None for k, v in raw.items() if k is not None}
                    rows.append(self.parse(cells, f"{path}: line {n}"))
        except OSError as e:
            raise TexvalError(f"{path}: cannot read: {e.strerror or e}") from e
        except csv.Error as e:
            raise TexvalError(f"{path}: malformed CSV: {e}") from e
        return rows
