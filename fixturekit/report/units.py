"""The report's length unit: a study's result seen in ``report.units``, converted once, at the boundary.

A study computes in the part file's unit (``config.units``). Its report files and page show
every length in ``config.report.units`` (mm by default): :func:`report_view` converts the
tables (the columns :data:`fixturekit.tables.LENGTH_POWERS` names), the summary's lengths, the
part's mesh and the fixel dimensions the 3-D view draws, so that everything the writers and the
page see is in one unit. summary.json records both units (``units``: the part's; ``report_units``:
the files'); its "config" stays the study's configuration, lengths in ``units``, so that it can
be run again as it is.

:func:`convert_contacts` is the reverse for readers: contacts written in one unit, read for a
part in another (``check --layouts``, ``--seed-layouts``).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import pandas as pd

from ..config import RELATIVE_LENGTHS, UNITS
from ..tables import LENGTH_POWERS

__all__ = ["convert_contacts", "length_factor", "report_view", "scale_table"]


def length_factor(from_units: str, to_units: str) -> float:
    """How many ``to_units`` one ``from_units`` is (25.4 from "in" to "mm")."""
    return UNITS[from_units] / UNITS[to_units]


def scale_table(table: pd.DataFrame, powers: dict[str, int], factor: float) -> pd.DataFrame:
    """A copy of ``table`` with each column of ``powers`` multiplied by ``factor ** power``.

    Numeric columns are multiplied; vector cells ((3,) arrays, or "x y z" strings as faces.csv
    writes them) are scaled element by element; empty cells stay empty.
    """
    out = table.copy()
    if factor == 1.0:
        return out
    for col, power in powers.items():
        if col not in out.columns:
            continue
        k = factor ** power
        series = out[col]
        if pd.api.types.is_numeric_dtype(series) and not pd.api.types.is_bool_dtype(series):
            out[col] = series * k
        else:
            out[col] = [_scale_cell(v, k) for v in series]
    return out


def _scale_cell(value: Any, k: float) -> Any:
    if isinstance(value, str):
        return " ".join(repr(float(v) * k) for v in value.split()) if value.strip() else value
    if isinstance(value, np.ndarray):
        return value * k
    return value


def _scale_json(value: Any, k: float) -> Any:
    """A number, or nested lists of numbers, times k (None and NaN stay)."""
    if value is None or isinstance(value, bool):
        return value
    if isinstance(value, (int, float, np.floating, np.integer)):
        return float(value) * k
    if isinstance(value, (list, tuple, np.ndarray)):
        return [_scale_json(v, k) for v in value]
    return value


#: summary.json entries that are lengths (power 1), areas (2) or volumes (3): (path, power)
_SUMMARY_LENGTHS: tuple[tuple[tuple[str, ...], int], ...] = (
    (("part", "area"), 2), (("part", "volume"), 3), (("part", "extents"), 1), (("part", "diagonal"), 1),
    (("best", "min_clearance"), 1),
    (("counts", "usable_face_width"), 1), (("counts", "collides_clearance_max"), 1),
    (("fixture", "tolerance"), 1),
    (("fixture", "layout", "placement_tolerance"), 1),
    (("fixture", "layout", "locating", "length"), 1), (("fixture", "layout", "locating", "worst_error"), 1),
    (("fixture", "layout", "locating", "rss_error"), 1), (("fixture", "layout", "locating", "worst_point"), 1),
    # |det J| of the locator Jacobian (rows [n, r x n]) is a length cubed
    (("fixture", "layout", "locating", "det"), 3),
)


def _summary_in(summary: dict, factor: float, report_units: str) -> dict:
    out = _copy(summary)
    out["report_units"] = report_units
    if factor == 1.0:
        return out
    for path, power in _SUMMARY_LENGTHS:
        node = out
        for key in path[:-1]:
            node = node.get(key) if isinstance(node, dict) else None
            if node is None:
                break
        if isinstance(node, dict) and path[-1] in node:
            node[path[-1]] = _scale_json(node[path[-1]], factor ** power)
    # load cases: force (N), moment (N x length) about the origin
    for holder in (out, out.get("fixture")):
        if isinstance(holder, dict) and holder.get("loads"):
            holder["loads"] = [_load_in(w, factor) for w in holder["loads"]]
    setup = out.get("setup")
    if isinstance(setup, dict) and setup.get("frame") == "set-up" and setup.get("transform"):
        # part -> set-up frame: its translation is a length (the plate frame is mm by definition)
        setup["transform"] = [[*row[:3], _scale_json(row[3], factor)] if i < 3 else row
                              for i, row in enumerate(setup["transform"])]
    elif isinstance(setup, dict) and setup.get("transform"):
        # part -> plate (mm): it takes the part's coordinates as the report's files give them
        setup["transform"] = [[*_scale_json(list(row[:3]), 1.0 / factor), row[3]] if i < 3 else row
                              for i, row in enumerate(setup["transform"])]
    return out


def _load_in(load: Any, factor: float) -> Any:
    if isinstance(load, dict):
        return {**load, **({"moment": _scale_json(load["moment"], factor)} if "moment" in load else {})}
    if isinstance(load, (list, tuple)) and len(load) == 6:
        return [*load[:3], *_scale_json(list(load[3:]), factor)]
    return load


def _copy(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _copy(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_copy(v) for v in value]
    return value


def report_view(result, report_units: str | None = None):
    """``result`` with every length in ``report_units`` (default ``result.config.report.units``).

    Returns a new :class:`~fixturekit.study.results.StudyResult`: tables, summary (with
    ``report_units`` added), part mesh and configuration lengths converted; the stage results
    the page does not show (faces, candidates, access) are shared. ``result`` is not changed.
    """
    config = result.config
    report_units = report_units or config.report.units
    factor = length_factor(config.units, report_units)
    summary = _summary_in(result.summary or {}, factor, report_units)
    if factor == 1.0:
        return dataclasses.replace(result, summary=summary)
    part = result.part
    mesh = part.mesh.copy()
    mesh.apply_scale(factor)
    extents = None if part.extents is None else np.asarray(part.extents, dtype=float) * factor
    part = dataclasses.replace(part, mesh=mesh, units=report_units, diagonal=part.diagonal * factor,
                               area=part.area * factor**2, volume=part.volume * factor**3, extents=extents)
    lengths = {name: config.get(name) * factor for name in RELATIVE_LENGTHS if config.get(name) is not None}
    config = config.replace(units=report_units, **lengths)
    return dataclasses.replace(
        result, part=part, config=config, summary=summary,
        layouts=scale_table(result.layouts, LENGTH_POWERS["layouts"], factor),
        contacts=scale_table(result.contacts, LENGTH_POWERS["contacts"], factor),
        faces_table=scale_table(result.faces_table, LENGTH_POWERS["faces"], factor))


def convert_contacts(table: pd.DataFrame, from_units: str, to_units: str) -> pd.DataFrame:
    """A contacts table (x, y, z) written in ``from_units``, in ``to_units`` (normals have no unit)."""
    return scale_table(table, LENGTH_POWERS["contacts"], length_factor(from_units, to_units))
