"""Plain-text tables and number formatting shared by the benchmark reports."""
from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

__all__ = ["fmt", "pct", "table"]


def fmt(value: Any, spec: str = ".3f") -> str:
    """``value`` formatted by ``spec``; "-" for None, inf and nan."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    return format(value, spec)


def pct(x: Any) -> float | None:
    """A fraction as a percentage (None stays None)."""
    return None if x is None else 100.0 * float(x)


def table(headers: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    """A plain-text table: first column left-aligned, the others right-aligned."""
    widths = [max(len(h), *(len(r[c]) for r in rows)) if rows else len(h)
              for c, h in enumerate(headers)]

    def line(cells: Sequence[str]) -> str:
        return "  ".join(cell.ljust(w) if c == 0 else cell.rjust(w)
                         for c, (cell, w) in enumerate(zip(cells, widths))).rstrip()

    return "\n".join([line(headers), line(["-" * w for w in widths]), *map(line, rows)])
