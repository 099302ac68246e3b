"""What every fixturekit page shares: the base stylesheet, escaping, and number formatting.

The study report (:mod:`.html`), the batch index (:mod:`.batch_page`) and the sweep page
(:mod:`.sweep_page`) format numbers and missing values with these functions, so that one value
reads the same on every page.
"""

from __future__ import annotations

import html
import math
import numbers
from typing import Any

import numpy as np
import pandas as pd

__all__ = ["BASE_CSS", "esc", "fmt_cell", "fmt_int", "fmt_value", "is_number"]

#: the look of the batch index and the sweep page (the study report adds its own on top)
BASE_CSS = """
body{font:14px/1.4 system-ui,sans-serif;margin:1.5em;color:#222}
h1{font-size:1.4em;margin:0 0 .3em} h2{font-size:1.15em;margin:1.4em 0 .4em}
table{border-collapse:collapse}
th,td{border:1px solid #ccc;padding:.25em .6em;text-align:left;vertical-align:top}
th{background:#f2f2f2}
td.num{text-align:right;font-variant-numeric:tabular-nums}
tr.failed td{background:#fdecea}
.muted{color:#777}
"""


def esc(value: Any) -> str:
    """``value`` as HTML text, quotes escaped too (safe in attributes)."""
    return html.escape(str(value), quote=True)


def is_number(value: Any) -> bool:
    """A finite real number (not a bool, not NaN or inf)."""
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_)) and math.isfinite(value)


def fmt_value(value: Any, digits: int = 4) -> str:
    """A value for reading: ``digits`` significant digits, yes/no, "–" when missing, ∞."""
    if value is None or value is pd.NA:
        return "–"
    if isinstance(value, (bool, np.bool_)):
        return "yes" if value else "no"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    try:
        v = float(value)
    except (TypeError, ValueError):
        return str(value)
    if not np.isfinite(v):
        return "–" if np.isnan(v) else ("∞" if v > 0 else "−∞")
    return f"{v:.{digits}g}"


def fmt_cell(value: Any, spec: str = "") -> str:
    """A table cell: ``format(value, spec)``, or "" (an empty cell) when the value is missing."""
    try:
        if value is None or pd.isna(value):
            return ""
    except (TypeError, ValueError):
        pass
    return format(value, spec) if spec else str(value)


def fmt_int(value: Any) -> str:
    """An integer cell ("" unless a finite number)."""
    return str(int(value)) if is_number(value) else ""
