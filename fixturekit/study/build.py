"""Building the fixture: the best layouts realised with catalogue elements on the baseplate grid.

The study's ranked fixtures are contact points; :func:`build_fixtures` turns the best
``hardware.build_top`` of them, and every snapped one (:mod:`fixturekit.study.snapping`), into
hardware (:mod:`fixturekit.hardware`): the part is set on the plate in its set-up pose
(:func:`fixturekit.study.snapping.setup_mm`), turned, moved over the grid and seated where its
contacts are nearest to what elements reach (:func:`fixturekit.hardware.placing.place_on_grid`),
each contact gets an element and a grid hole, the elements' bodies are checked against the part,
the plate and each other, and the part must be lowerable onto its locators with the clamps open.
Buildable layouts then rank first; for the new rank 1 the shop gets fixture.csv, bom.csv and a
printable setup sheet.
"""

from __future__ import annotations

import logging
from collections import Counter
from typing import Any

import numpy as np
import pandas as pd

from ..config import UNITS, StudyConfig
from ..hardware.assembly import fixture_solids
from ..hardware.catalog import Catalog
from ..hardware.checks import check_realised, loading_check
from ..hardware.placing import place_on_grid
from ..hardware.realise import realise_contacts
from ..hardware.shop import bom_table, fixture_table, setup_html
from .ranking import _sorted_by_rank
from .snapping import footprint, layout_key, setup_mm

__all__ = ["BUILD_COLUMNS", "build_fixtures"]

log = logging.getLogger(__name__)

#: layouts.csv columns of the build (NA / "" for layouts not built)
BUILD_COLUMNS = {"buildable": "boolean", "build_reason": "str"}


def _apply(T: np.ndarray, points: np.ndarray) -> np.ndarray:
    return points @ T[:3, :3].T + T[:3, 3]


def build_fixtures(part, table: pd.DataFrame, contacts: pd.DataFrame, config: StudyConfig, up,
                   catalog: Catalog, datum_names=None, placements: dict | None = None, *, starmap=None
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
        The rank-1 fixture's ``fixture`` and ``bom`` tables, ``setup_html``, ``solids`` and its
        ``realisation`` (the report's assembly holds its element bodies); None when no ranked
        layout could be built.
    """
    hw = config.hardware
    table = table.copy()
    table["buildable"] = pd.array([pd.NA] * len(table), dtype="boolean")
    table["build_reason"] = pd.array([""] * len(table), dtype="str")
    ranked = table[table["rank"].notna()].sort_values("rank")
    ranked = ranked[(np.arange(len(ranked)) < hw.build_top) | (ranked["origin"] == "snapped").to_numpy()]
    M = setup_mm(part, up)
    outline = footprint(part, M)
    by_layout = contacts.groupby("layout_id", sort=False).indices
    built: dict[int, tuple] = {}
    reasons: Counter = Counter()
    jobs = []
    for lid in ranked["layout_id"]:
        c = contacts.iloc[by_layout[lid]].sort_values("contact")
        roles = c["role"].to_numpy(str)
        preload = np.nan_to_num(c["clamp_force"].to_numpy(float)) if "clamp_force" in c else None
        given = (placements or {}).get(layout_key(c[["x", "y", "z"]].to_numpy(float), part))
        jobs.append((part, M, outline, c, roles, preload, catalog, hw, given))
    outcomes = starmap(_realise, jobs) if starmap else [_realise(*job) for job in jobs]
    for lid, job, outcome in zip(ranked["layout_id"], jobs, outcomes, strict=True):
        c = job[3]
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
    info: dict[str, Any] = {"catalog": catalog.source, "built": len(ranked), "buildable": len(built),
                            "rejected": dict(reasons.most_common()), "transform": None}
    first = table[table["rank"].notna()].sort_values("rank")
    shop = None
    if len(first) and int(first["layout_id"].iloc[0]) in built:
        T, mesh, r, check, load, c = built[int(first["layout_id"].iloc[0])]
        info["transform"] = T.tolist()
        info["elements"] = len(r)
        faces = c["face_id"].to_numpy()
        names = datum_names or [f"face {f}" for f in dict.fromkeys(faces[c["role"].to_numpy(str) == "locator"])]
        groups = None
        if config.fixture.scheme != "free":
            # a scheme lists its locators primary first, then the secondary pair (or a V), then the tertiary
            n_primary = config.fixture.n_locators() - 3
            k = np.arange(len(c))
            groups = np.where(c["role"].to_numpy(str) == "clamp", -1, np.where(k < n_primary, 0, np.where(
                k < n_primary + 2, 1, 2)))
        shop = {"fixture": fixture_table(r), "bom": bom_table(r), "realisation": r,
                "solids": fixture_solids(r, T, mm_per_unit=UNITS[part.units]),
                "setup_html": setup_html(mesh, r, part_name=part.name, datums=list(names)[:3], build=check,
                                         loading=load, groups=groups, setup_note=f"up = ({', '.join(f'{x:.3g}' for x in up)}) "
                                                              "in the part's coordinates")}
    return table, contacts, info, shop


#: placements tried per layout (least contact move first)
_PLACEMENTS = 3


def _realise(part, M, outline, c, roles, preload, catalog, hw, given=None):
    """((T, mesh, realisation, build check, loading check), "") for the first placement on the grid
    at which the layout is buildable (``given``, the (4, 4) set-up -> plate transform a snapped
    layout was snapped for, first), else (None, the reason at the best placement)."""
    points = _apply(M, c[["x", "y", "z"]].to_numpy(float))
    normals = c[["nx", "ny", "nz"]].to_numpy(float) @ M[:3, :3].T
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)

    def transforms():
        # a snapped layout's own placement first; the search only when it does not build
        if given is not None:
            yield given, 0.0, ""
        placements, why = place_on_grid(points, normals, roles, catalog, hw, footprint=outline, keep=_PLACEMENTS)
        if not placements:
            yield None, np.inf, why
        for p in placements:
            yield p.transform, p.cost, ""

    first_reason = ""
    for transform, cost, why in transforms():
        if transform is None:
            first_reason = first_reason or why
            break
        T = transform @ M
        on_grid = cost <= hw.position_tol * len(points)
        if not on_grid and first_reason:
            continue
        mesh = part.mesh.copy()
        mesh.apply_transform(T)
        # off the grid: the elements' reasons without the (costly) body checks
        r = realise_contacts(_apply(transform, points), normals @ transform[:3, :3].T, roles, preload, catalog, hw,
                             part_mesh=mesh if on_grid else None)
        if not on_grid:
            first_reason = r.reason or f"its contacts are off the grid ({cost:.1f} mm in all from where elements reach)"
            continue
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
    """Every ranked layout re-ranked 1..n: the buildable ones first, then the others (not buildable
    or not built), each group in its old order. (Re-ranking only the built ones in their own ranks'
    span would collide with the ranks of layouts not built, once a snapped layout far down is built.)"""
    if len(ranked) == 0:
        return table, contacts
    sub = table[table["rank"].notna()]
    order = np.lexsort((sub["rank"].to_numpy(float), ~sub["buildable"].fillna(False).to_numpy(bool)))
    table.loc[sub.index[order], "rank"] = np.arange(1, len(sub) + 1)
    return _sorted_by_rank(table, contacts)
