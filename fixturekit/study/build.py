"""Building the fixture: the best layouts realised with catalogue elements on the baseplate grid.

The study's ranked fixtures are contact points; :func:`build_fixtures` turns the best
``hardware.build_top`` of them into hardware (:mod:`fixturekit.hardware`): the part is set on the
plate in its set-up pose (:func:`fixturekit.study.setup.setup_transform`, in mm, its centre of
mass over the plate's middle hole, lifted so that the primary locators' contacts sit at a height
the catalogue's rest elements have), each contact gets an element and a grid hole, the elements'
bodies are checked against the part, the plate and each other, and the part must be lowerable onto
its locators with the clamps open. Buildable layouts then rank first; for the new rank 1 the
shop gets fixture.csv, bom.csv and a printable setup sheet.
"""

from __future__ import annotations

import logging
from collections import Counter
from typing import Any

import numpy as np
import pandas as pd

from ..config import UNITS, StudyConfig
from ..hardware.assembly import fixture_solids
from ..hardware.catalog import load_catalog
from ..hardware.checks import check_realised, loading_check
from ..hardware.realise import realise_contacts, seat_lift
from ..hardware.shop import bom_table, fixture_table, setup_html
from .ranking import _sorted_by_rank
from .setup import setup_transform

__all__ = ["BUILD_COLUMNS", "build_fixtures", "plate_transform"]

log = logging.getLogger(__name__)

#: layouts.csv columns of the build (NA / "" for layouts not built)
BUILD_COLUMNS = {"buildable": "boolean", "build_reason": "str"}


def plate_transform(part, up, catalog) -> np.ndarray:
    """(4, 4) part coordinates -> plate coordinates in mm, before the seat lift: the set-up frame
    scaled to mm, its origin (under the centre of mass) moved over the plate's middle hole."""
    mm = UNITS[part.units]
    T = setup_transform(part, up)
    S = np.diag([mm, mm, mm, 1.0])
    nx, ny = catalog.plate.grid_shape
    centre = np.array([(nx // 2) * catalog.plate.pitch, (ny // 2) * catalog.plate.pitch, 0.0])
    M = S @ T
    M[:3, 3] += centre
    return M


def _apply(T: np.ndarray, points: np.ndarray) -> np.ndarray:
    return points @ T[:3, :3].T + T[:3, 3]


def build_fixtures(part, table: pd.DataFrame, contacts: pd.DataFrame, config: StudyConfig, up,
                   datum_names=None, *, starmap=None
                   ) -> tuple[pd.DataFrame, pd.DataFrame, dict[str, Any], dict[str, Any] | None]:
    """Realise the best ranked layouts with catalogue elements; buildable ones rank first.

    Each layout is realised alone, in ``starmap(fn, arguments)`` when given (the study's workers,
    :meth:`fixturekit.study.workers.StudyWorkers.starmap`), so the result does not depend on it.

    Returns
    -------
    table, contacts : DataFrame
        ``buildable`` and ``build_reason`` added (for the layouts built), re-ranked.
    info : dict
        summary.json's "hardware": the catalogue, how many layouts were built and why the others
        were not, by reason, and the rank-1 layout's plate transform.
    shop : dict or None
        The rank-1 fixture's ``fixture`` and ``bom`` tables and ``setup_html``; None when no
        ranked layout could be built.
    """
    hw = config.hardware
    catalog = load_catalog(hw.catalog or None)
    table = table.copy()
    table["buildable"] = pd.array([pd.NA] * len(table), dtype="boolean")
    table["build_reason"] = pd.array([""] * len(table), dtype="str")
    ranked = table[table["rank"].notna()].sort_values("rank").head(hw.build_top)
    base = plate_transform(part, up, catalog)
    by_layout = contacts.groupby("layout_id", sort=False).indices
    built: dict[int, tuple] = {}
    reasons: Counter = Counter()
    jobs = []
    for lid in ranked["layout_id"]:
        c = contacts.iloc[by_layout[lid]].sort_values("contact")
        pts = _apply(base, c[["x", "y", "z"]].to_numpy(float))
        nrm = c[["nx", "ny", "nz"]].to_numpy(float) @ base[:3, :3].T
        nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
        roles = c["role"].to_numpy(str)
        preload = np.nan_to_num(c["clamp_force"].to_numpy(float)) if "clamp_force" in c else None
        jobs.append((part, base, c, pts, nrm, roles, preload, catalog, hw))
    outcomes = starmap(_realise, jobs) if starmap else [_realise(*job) for job in jobs]
    for lid, (_, _, c, *_), outcome in zip(ranked["layout_id"], jobs, outcomes, strict=True):
        row = table.index[table["layout_id"] == lid][0]
        if outcome[0] is None:
            why = outcome[1]
            table.loc[row, ["buildable", "build_reason"]] = [False, why]
            # count by the first contact's reason, without the contact number
            first = why.split("; ")[0]
            first = first.split(": ", 1)[1] if first.startswith("contact ") and ": " in first else first
            reasons[first.split(" (")[0]] += 1
            continue
        table.loc[row, ["buildable", "build_reason"]] = [True, ""]
        built[int(lid)] = (*outcome[0], c)
    table, contacts = _buildable_first(table, contacts, ranked)
    info: dict[str, Any] = {"catalog": catalog.source if hasattr(catalog, "source") else (hw.catalog or "default"),
                            "built": len(ranked), "buildable": len(built),
                            "rejected": dict(reasons.most_common()), "transform": None}
    first = table[table["rank"].notna()].sort_values("rank")
    shop = None
    if len(first) and int(first["layout_id"].iloc[0]) in built:
        T, mesh, r, check, load, c = built[int(first["layout_id"].iloc[0])]
        info["transform"] = T.tolist()
        faces = c["face_id"].to_numpy()
        names = datum_names or [f"face {f}" for f in dict.fromkeys(faces[c["role"].to_numpy(str) == "locator"])]
        shop = {"fixture": fixture_table(r), "bom": bom_table(r),
                "solids": fixture_solids(r, T, mm_per_unit=UNITS[part.units]),
                "setup_html": setup_html(mesh, r, part_name=part.name, datums=list(names)[:3], build=check,
                                         loading=load, setup_note=f"up = ({', '.join(f'{x:.3g}' for x in up)}) "
                                                              "in the part's coordinates")}
    return table, contacts, info, shop


#: seat heights tried per layout (the least that fits the catalogue's heights, then the next ones)
_SEATS = 6


def _realise(part, base, c, pts, nrm, roles, preload, catalog, hw):
    """((T, mesh, realisation, build check, loading check), "") for the first seat height at which
    the layout is buildable, else (None, the reason at the least seat height)."""
    lift = seat_lift(pts, nrm, roles, catalog, hw)
    if lift is None:
        return None, "no seat height puts every contact within an element's height range"
    heights = np.unique([h for e in catalog.elements for h in e.height])
    seats = [lift, *[float(h) for h in heights if h > lift]][:_SEATS]
    first_reason = ""
    for seat in seats:
        T = base.copy()
        T[2, 3] += seat
        mesh = part.mesh.copy()
        mesh.apply_transform(T)
        r = realise_contacts(_apply(T, c[["x", "y", "z"]].to_numpy(float)), nrm, roles, preload, catalog, hw,
                             part_mesh=mesh)
        why = r.reason
        if r.buildable:
            check = check_realised(mesh, r, hw)
            load = loading_check(mesh, r, hw)
            why = "; ".join(x.reason for x in (check, load) if x.status != "OK")
            if not why:
                return (T, mesh, r, check, load), ""
        first_reason = first_reason or why
    return None, first_reason


def _buildable_first(table: pd.DataFrame, contacts: pd.DataFrame, ranked: pd.DataFrame):
    """The built layouts re-ranked: buildable ones first, each group in its old order."""
    if len(ranked) == 0:
        return table, contacts
    rows = table.index[table["layout_id"].isin(ranked["layout_id"])]
    sub = table.loc[rows]
    order = np.lexsort((sub["rank"].to_numpy(float), ~sub["buildable"].fillna(False).to_numpy(bool)))
    first = int(np.min(sub["rank"]))
    table.loc[sub.index[order], "rank"] = np.arange(first, first + len(sub))
    return _sorted_by_rank(table, contacts)
