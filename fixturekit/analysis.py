"""The fixture analysis of ranked layouts: locating, clamping, placement tolerance.

:func:`fixture_columns` adds the per-layout columns of ``layouts.csv`` (:data:`FIXTURE_COLUMNS`
in :mod:`fixturekit.tables`) for the best ``fixture.analysis_top`` ranked layouts (every layout of
a ``check``), and returns the details of the rank-1 layout that the report shows.
"""

from __future__ import annotations

import logging
from typing import Any

import numpy as np
import pandas as pd

from .clamping import clamping_forces
from .config import UNITS, StudyConfig
from .locating import locating_analysis
from .placement import face_curvature, placement_tolerance
from .tables import FIXTURE_COLUMNS

__all__ = ["fixture_columns", "load_wrenches"]

log = logging.getLogger(__name__)

#: the load case gravity adds (and adds to every other case)
GRAVITY = "gravity"


def load_wrenches(config: StudyConfig, part=None) -> tuple[tuple[str, ...], np.ndarray]:
    """The study's load cases as wrenches: names and (L, 6) force (N), moment about the origin.

    With ``fixture.mass`` or ``fixture.density`` (and a part), gravity (along -z, through the
    mesh's centre of mass) is a load case of its own, named "gravity", and acts in every other
    case too.

    Returns
    -------
    names : tuple of str
    wrenches : (L, 6) float
        N and N x the part's length unit.
    """
    names = [c.name for c in config.loads]
    wrenches = [np.asarray(c.wrench(), dtype=float) for c in config.loads]
    fx = config.fixture
    mass = fx.mass
    if mass is None and fx.density is not None and part is not None:
        unit_m = UNITS[part.units] / 1000.0
        mass = fx.density * abs(float(part.mesh.volume)) * unit_m**3
    if mass is not None and part is not None and fx.gravity > 0:
        force = np.array([0.0, 0.0, -mass * fx.gravity])
        at = np.asarray(part.mesh.center_mass, dtype=float)
        g = np.concatenate([force, np.cross(at, force)])
        wrenches = [w + g for w in wrenches]
        names = [GRAVITY, *names]
        wrenches = [g, *wrenches]
    if not wrenches:
        return (), np.zeros((0, 6))
    return tuple(names), np.stack(wrenches)


def _empty_columns(n: int) -> pd.DataFrame:
    cols = {}
    for name, dtype in FIXTURE_COLUMNS.items():
        if dtype == "str":
            cols[name] = pd.array([""] * n, dtype="str")
        elif dtype in ("Int64", "boolean"):
            cols[name] = pd.array([pd.NA] * n, dtype=dtype)
        else:
            cols[name] = np.full(n, np.nan)
    return pd.DataFrame(cols)


def fixture_columns(table: pd.DataFrame, contacts: pd.DataFrame, config: StudyConfig, part, faces,
                    *, analyse_all: bool = False) -> tuple[pd.DataFrame, pd.DataFrame, dict[str, Any]]:
    """layouts.csv and contacts.csv with the fixture analysis added, and the best layout's details.

    Parameters
    ----------
    table, contacts : DataFrame
        The ranked tables of :func:`fixturekit.study.run_study` (contacts with their ``role``).
    config : StudyConfig
        With lengths resolved (``fixture.tolerance`` a number).
    part : Part
        Its vertices are the feature points of the position error (those of its convex hull: the
        largest displacement of any vertex is at one of them).
    faces : FaceSet
        Face kinds and radii give each contact's face curvature (placement tolerance).
    analyse_all : bool
        Analyse every layout (``check``), not only the best ``fixture.analysis_top`` ranked ones.

    Returns
    -------
    table, contacts : DataFrame
        New tables: the columns of :data:`FIXTURE_COLUMNS` added to the layouts (NaN or empty
        where not analysed), ``clamp_force`` to the contacts (a clamp's preload; NaN for locators);
        when ``ranking.rank_by`` is "clamp_force" the analysed layouts are re-ranked.
    details : dict
        JSON-ready: the load cases, and the rank-1 (or first analysed) layout's locating and
        clamping figures for the report ("" / empty when none was analysed).
    """
    fx = config.fixture
    names, loads = load_wrenches(config, part)
    extra = _empty_columns(len(table))
    extra.index = table.index
    clamp_force = np.full(len(contacts), np.nan)
    if analyse_all:
        rows = np.arange(len(table))
    else:
        ranked = table["rank"].notna().to_numpy()
        rows = np.flatnonzero(ranked)[: fx.analysis_top]
    by_layout = {lid: idx for lid, idx in contacts.groupby("layout_id", sort=False).indices.items()}
    kappa_face = face_curvature(faces.kind, faces.radius)
    # a point's displacement is affine in the point, its norm convex: the largest over the part is
    # at a vertex of its convex hull, so those are the feature points that matter
    feats = np.asarray(part.mesh.convex_hull.vertices, dtype=float)
    details: dict[str, Any] = {"scheme": fx.scheme, "clamps": fx.n_clamps(), "tolerance": fx.tolerance,
                               "clamp_rating": fx.clamp_rating, "load_cases": list(names),
                               "loads": loads.tolist(), "layout": None}
    per_layout: dict[int, dict[str, Any]] = {}
    for row in rows:
        lid = table["layout_id"].iloc[row]
        idx = by_layout[lid]
        c = contacts.iloc[idx]
        pts = c[["x", "y", "z"]].to_numpy(float)
        nrm = c[["nx", "ny", "nz"]].to_numpy(float)
        roles = c["role"].to_numpy().astype(str)
        loc = roles == "locator"
        info: dict[str, Any] = {"layout_id": int(lid)}
        if loc.any():
            la = locating_analysis(pts[loc], nrm[loc], tolerance=fx.tolerance, feature_points=feats)
            extra.iloc[row, extra.columns.get_loc("locating_rank")] = la.rank
            extra.iloc[row, extra.columns.get_loc("deterministic")] = la.deterministic
            for name, value in (("d_optimality", la.d_optimality), ("a_optimality", la.a_optimality),
                                ("e_optimality", la.e_optimality), ("position_error", la.worst_error),
                                ("rss_position_error", la.rss_error)):
                extra.iloc[row, extra.columns.get_loc(name)] = value
            extra.iloc[row, extra.columns.get_loc("free_motions")] = "; ".join(la.free_motions_text)
            extra.iloc[row, extra.columns.get_loc("locating_warning")] = la.warning
            info["locating"] = {
                "rank": la.rank, "deterministic": la.deterministic, "det": la.det, "length": la.length,
                "d_optimality": la.d_optimality, "a_optimality": la.a_optimality,
                "e_optimality": la.e_optimality, "free_motions": list(la.free_motions_text),
                "worst_error": la.worst_error, "rss_error": la.rss_error,
                "worst_point": la.worst_point.tolist(), "warning": la.warning,
                "loading_direction": None if la.loading_direction is None else la.loading_direction.tolist(),
                "locators": np.flatnonzero(loc).tolist(),
            }
        if len(loads):
            cr = clamping_forces(pts, nrm, roles, loads, mu=config.mu, cone_sides=config.cone_sides,
                                 ratings=fx.clamp_rating)
            extra.iloc[row, extra.columns.get_loc("clamp_holds")] = cr.holds
            extra.iloc[row, extra.columns.get_loc("min_clamp_force")] = cr.total_clamp_force
            extra.iloc[row, extra.columns.get_loc("load_capacity")] = cr.capacity
            clamp_force[idx[cr.clamp_index]] = cr.clamp_forces
            info["clamping"] = {
                "status": cr.status, "holds": cr.holds, "clamp_contacts": cr.clamp_index.tolist(),
                "clamp_forces": cr.clamp_forces.tolist(), "total_clamp_force": cr.total_clamp_force,
                "locator_contacts": cr.locator_index.tolist(), "locator_forces": cr.locator_forces.tolist(),
                "carrying": cr.carrying.tolist(), "capacity": cr.capacity,
            }
        per_layout[int(lid)] = info
    for row in rows:
        c = contacts.iloc[by_layout[table["layout_id"].iloc[row]]]
        radius = 0.0
        if bool(table["force_closure"].iloc[row]):
            radius = float(placement_tolerance(
                c[["x", "y", "z"]].to_numpy(float)[None], c[["nx", "ny", "nz"]].to_numpy(float)[None],
                kappa_face[c["face_id"].to_numpy()][None], mu=config.mu, cone_sides=config.cone_sides)[0])
        extra.iloc[row, extra.columns.get_loc("placement_tolerance")] = radius
    out = pd.concat([table, extra], axis=1)
    contacts = contacts.assign(clamp_force=clamp_force)
    if config.ranking.rank_by == "clamp_force" and len(rows) and not analyse_all:
        out, contacts = _rerank_by_clamp_force(out, contacts, rows)
    first = out[out["rank"].notna()].sort_values("rank")
    pick = int(first["layout_id"].iloc[0]) if len(first) else (int(out["layout_id"].iloc[rows[0]]) if len(rows) else None)
    if pick is not None and pick in per_layout:
        details["layout"] = per_layout[pick]
        row = out[out["layout_id"] == pick].iloc[0]
        details["layout"]["placement_tolerance"] = float(row["placement_tolerance"])
    return out, contacts, details


def _rerank_by_clamp_force(table: pd.DataFrame, contacts: pd.DataFrame, rows: np.ndarray):
    """Ranks 1..k of the analysed layouts by the least total clamp preload (holding ones first).

    Layouts that hold nothing come after those that hold; ties (to 6 significant digits of the
    largest force) keep their order by p.
    """
    sub = table.iloc[rows]
    holds = sub["clamp_holds"].fillna(False).to_numpy(bool)
    force = np.where(holds, sub["min_clamp_force"].to_numpy(float), np.inf)
    # forces equal to 6 significant digits tie (LP noise), and tied layouts keep their order by p
    scale = np.max(force[np.isfinite(force)], initial=1.0) or 1.0
    force = np.where(np.isfinite(force), np.round(force / scale, 6), np.inf)
    order = np.lexsort((sub["rank"].to_numpy(float), force))
    table = table.copy()
    table.loc[sub.index[order], "rank"] = np.arange(1, len(rows) + 1)
    r = table["rank"].astype("Float64").fillna(np.inf).to_numpy(float)
    pos = np.argsort(r, kind="stable")
    table = table.iloc[pos].reset_index(drop=True)
    where = pd.Series(np.arange(len(table)), index=table["layout_id"].to_numpy())
    contacts = contacts.assign(_o=contacts["layout_id"].map(where)).sort_values(["_o", "contact"], kind="mergesort")
    return table, contacts.drop(columns="_o").reset_index(drop=True)

