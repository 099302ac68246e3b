"""Tables and the summary: a study's records become layouts.csv, contacts.csv, faces.csv, summary.json.

:func:`layout_tables` turns (records, candidate set, origin) triples into the ranked layouts and
contacts tables (columns of :mod:`fixturekit.tables`); :func:`study_summary` assembles
summary.json's dictionary; :func:`search_info` is its "search" entry.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from .. import __version__, status
from ..access.fixels import contact_radius
from ..config import StudyConfig
from ..fixture.locating import assign_roles
from ..geometry.candidates import face_widths
from ..planning.search import STOP_REASONS
from ..tables import CONTACT_COLUMNS, LAYOUT_COLUMNS, LAYOUT_EXTRAS
from .evaluate import INACCESSIBLE
from .ranking import final_status, rank_layouts, tie_margins
from .records import LayoutRecords

__all__ = ["contact_roles", "faces_table", "layout_tables", "rank1_build", "scheme_stop_reason", "search_info", "study_counts",
           "study_summary"]


def contact_roles(points: np.ndarray, normals: np.ndarray, config: StudyConfig) -> np.ndarray:
    """Role of each contact of free layouts: "locator" or "clamp".

    ``fixture.clamps`` contacts of each layout (1 by default) are clamps: those whose removal leaves
    the best locating set (:func:`fixturekit.locating.assign_roles`: the highest locator Jacobian
    rank, then the largest D-optimality, then the clamps pressing down most).

    Parameters
    ----------
    points, normals : (K, m, 3) float
    config : StudyConfig

    Returns
    -------
    (K, m) str
    """
    return assign_roles(points, normals, config.fixture.n_clamps())


def _raw_tables(rec: LayoutRecords, candidates, config: StudyConfig,
                first_id: int, origin: str = "search") -> tuple[pd.DataFrame, pd.DataFrame]:
    """The layouts and contacts of one set of records, ids from ``first_id``.

    ``origin`` says where the layouts came from: "search" (candidate indices into the study's
    candidates), "refined" (moved on the surface from a searched layout), "seed" (a warm start
    given to the study), "scheme" (a 3-2-1 / N-2-1 layout of :mod:`fixturekit.schemes`) or "given"
    (``check``); only "search" and "scheme" rows list candidate indices. ``rec.roles`` (K, m),
    when present, gives the contacts' roles; otherwise :func:`contact_roles` assigns them.
    """
    layouts = rec.layouts
    K, m = layouts.shape
    st, reason = final_status(rec, config)
    face_id = candidates.face_id[layouts] if K else np.zeros((0, m), dtype=np.int64)
    ids = np.arange(first_id, first_id + K, dtype=np.int64)
    table = pd.DataFrame({
        "layout_id": ids,
        "status": pd.array(st.astype(str), dtype="str"),
        "category": pd.array(rec.category.astype(str), dtype="str"),
        "force_closure": rec.force_closure.astype(bool),
        "on_boundary": rec.on_boundary.astype(bool),
        "accessible": (rec.access_status == status.OK).astype(bool),
        "p": rec.p.astype(float),
        "safety_factor": rec.safety_factor.astype(float),
        "sigma": rec.sigma.astype(float),
        "residual": rec.residual.astype(float),
        "wrench_rank": rec.wrench_rank.astype(np.int64),
        "min_clearance": rec.min_clearance.astype(float),
        "accessibility": rec.accessibility.astype(float),
        "n_contacts": np.full(K, m, dtype=np.int64),
        "faces": [";".join(str(f) for f in row) for row in face_id],
        "candidates": [";".join(str(c) for c in row) for row in layouts] if origin in ("search", "scheme") else [""] * K,
        "origin": pd.array([origin] * K, dtype="str"),
        "reason": pd.array(reason.astype(str), dtype="str"),
        "closure_reason": pd.array(rec.closure_reason.astype(str), dtype="str"),
        "p_is_bound": rec.p_is_bound.astype(bool),
    })
    if rec.clamp_total is not None:
        known = rec.locating_rank >= 0
        table["locating_rank"] = pd.array(np.where(known, rec.locating_rank, 0), dtype="Int64")
        table.loc[~known, "locating_rank"] = pd.NA
        computed = ~np.isnan(rec.clamp_total)
        holds = pd.array(np.isfinite(rec.clamp_total), dtype="boolean")
        holds[~computed] = pd.NA
        table["clamp_holds"] = holds
        table["min_clamp_force"] = np.where(np.isfinite(rec.clamp_total), rec.clamp_total, np.nan)
    roles = rec.roles
    if roles is None:
        roles = contact_roles(candidates.points[layouts], candidates.normals[layouts], config)
    pts = candidates.points[layouts].reshape(-1, 3)
    nrm = candidates.normals[layouts].reshape(-1, 3)
    contacts = pd.DataFrame({
        "layout_id": np.repeat(ids, m),
        "contact": np.tile(np.arange(m, dtype=np.int64), K),
        "face_id": face_id.reshape(-1).astype(np.int64),
        "x": pts[:, 0], "y": pts[:, 1], "z": pts[:, 2],
        "nx": nrm[:, 0], "ny": nrm[:, 1], "nz": nrm[:, 2],
        "role": pd.array(np.asarray(roles).reshape(-1).astype(str), dtype="str"),
        "normal_force": rec.normal_forces.reshape(-1),
        "xi_bound": rec.xi_bound.reshape(-1),
    })
    return table, contacts


def part_reference(part) -> tuple[np.ndarray, float]:
    """The part's centre of mass and its largest vertex distance from it (epsilon's reference)."""
    center = np.asarray(part.mesh.center_mass, dtype=float)
    radius = float(np.max(np.linalg.norm(np.asarray(part.mesh.vertices) - center, axis=1)))
    return center, radius or 1.0


def layout_tables(recs: list[tuple[LayoutRecords, Any, str]], config: StudyConfig,
                  reference: tuple[np.ndarray, float]) -> tuple[pd.DataFrame, pd.DataFrame]:
    """layouts.csv and contacts.csv from (records, their candidate set, origin) triples, ranked.

    ``reference`` is :func:`part_reference`'s (centre of mass, radius): epsilon's reference.
    """
    tables, contact_tables = [], []
    next_id = 1
    for rec, candidates, origin in recs:
        t, c = _raw_tables(rec, candidates, config, next_id, origin)
        next_id += len(t)
        tables.append(t)
        contact_tables.append(c)
    table = pd.concat(tables, ignore_index=True)
    contacts = pd.concat(contact_tables, ignore_index=True)
    table["epsilon"] = tie_margins(table, contacts, config, reference)
    table.insert(0, "rank", rank_layouts(table, config))
    # ranked layouts first, then the rejected ones by status order, then p
    order_status = {s: i for i, s in enumerate(status.STATUSES)}
    table["_s"] = table["status"].map(order_status)
    table["_r"] = table["rank"].fillna(np.iinfo(np.int64).max).astype(np.int64)
    table = table.sort_values(["_r", "_s", "p", "layout_id"], kind="mergesort", na_position="last")
    table = table.drop(columns=["_s", "_r"]).reset_index(drop=True)
    table = table[[*LAYOUT_COLUMNS, *LAYOUT_EXTRAS, *(c for c in _FIXTURE_SCORES if c in table)]]
    # contacts in the same order as the layouts table
    pos = pd.Series(np.arange(len(table)), index=table["layout_id"].to_numpy())
    contacts["_o"] = contacts["layout_id"].map(pos)
    contacts = contacts.sort_values(["_o", "contact"], kind="mergesort").drop(columns="_o").reset_index(drop=True)
    return table, contacts[list(CONTACT_COLUMNS)]


#: the fixture scores a scheme's evaluation gives every layout (the analysis adds the others)
_FIXTURE_SCORES = ("locating_rank", "clamp_holds", "min_clamp_force")


def faces_table(faces, candidates, kept_free: np.ndarray) -> pd.DataFrame:
    """faces.csv: the faces' table plus candidates per face and whether each is kept free."""
    table = faces.table().copy()
    counts = np.bincount(candidates.face_id, minlength=len(table)) if len(candidates.face_id) else \
        np.zeros(len(table), dtype=np.int64)
    table["candidates"] = counts[: len(table)].astype(np.int64)
    table["kept_free"] = np.isin(table["face_id"].to_numpy(), kept_free)
    return table


def study_counts(recs, table: pd.DataFrame, faces, candidates, cand_access, usable, outcomes, part=None) -> dict:
    """summary.json's "counts": how many triangles, faces, candidates and layouts each stage kept.

    With ``part`` and no candidate at all, ``usable_face_width`` is the widest usable face's width
    (:func:`~fixturekit.geometry.candidates.face_widths`, part units): what the "why nothing"
    note compares with the fixel's contact radius.
    """
    cstat = pd.Series(np.asarray(cand_access.status, dtype=str)).value_counts().to_dict()
    usable_faces = np.flatnonzero(np.asarray(candidates.usable, dtype=bool))
    width = None
    if part is not None and len(candidates.face_id) == 0 and len(usable_faces):
        width = float(np.max(face_widths(part, faces, usable_faces)))
    return {
        "triangles": len(faces.triangle_face),
        "faces": len(faces.area),
        "faces_usable": len(usable_faces),
        "usable_face_width": width,
        "candidates": len(candidates.face_id),
        "candidates_usable": len(usable),
        "candidates_by_status": {str(k): int(v) for k, v in cstat.items()},
        # the most clearance a colliding candidate's fixel body keeps (part units; None if none collides)
        "collides_clearance_max": _collides_clearance(cand_access),
        "combinations": int(sum(o.combinations for o in outcomes)),
        "layouts_evaluated": len(table),
        "layouts_pruned": int(sum(r.pruned.sum() for r, _, _ in recs)),
        "layouts_scored": int(sum((~r.pruned).sum() for r, _, _ in recs)),
        # layouts whose LP failed with every solver (status SOLVER_FAILED unless access rejected them)
        "layouts_solver_failed": int(sum((r.closure_status == status.SOLVER_FAILED).sum() for r, _, _ in recs)),
        "accessible": int(table["accessible"].sum()),
        "force_closure": int(table["force_closure"].sum()),
        "accessible_force_closure": int((table["accessible"] & table["force_closure"]).sum()),
        "ranked": int(table["rank"].notna().sum()),
    }


def _collides_clearance(cand_access) -> float | None:
    hit = np.asarray(cand_access.status, dtype=str) == status.COLLIDES
    return float(np.max(cand_access.clearance[hit])) if hit.any() else None


def _round_down(value: float) -> float:
    """``value`` rounded down to two significant digits (a setting a user types)."""
    if not np.isfinite(value) or value <= 0:
        return 0.0
    scale = 10.0 ** (np.floor(np.log10(value)) - 1)
    return float(np.floor(value / scale) * scale)


def _collides_advice(counts: dict, config: StudyConfig) -> str:
    """What to change when every candidate's fixel collides: the clearance the bodies do keep, or a slimmer body."""
    u, fx, need = config.units, config.fixel, config.access.part_clearance
    kept = counts.get("collides_clearance_max")
    if kept and need and kept > 0:
        return (f"the fixel bodies keep at most {_num(kept)} {u} from the part, less than access.part_clearance "
                f"{_num(need)} {u}: try --set access.part_clearance={_round_down(0.9 * kept):g}")
    if fx.body_radius is None:
        return "the fixel bodies meet the part: try a slimmer fixel (fixel.body_radius)"
    return (f"the fixel bodies (radius {_num(fx.body_radius)} {u}) meet the part: try "
            f"--set fixel.body_radius={_round_down(0.5 * fx.body_radius):g}")


def why_nothing(counts: dict, config: StudyConfig, table: pd.DataFrame) -> str | None:
    """Why a study ranked no layout: the last stage that emptied the pipeline, its cause, and the
    settings that would get past it, computed from the part (None when some layout is ranked).

    Why one long function: the stages are checked in pipeline order and the first that emptied it
    answers; each answer is a few lines of the same counts.

    Stages, in order: usable faces, candidates on them (a face narrower than twice the inset gets
    none), candidates a fixel can stand on (access), enough of them for a layout, accessible
    layouts, force-closure layouts, and the ranking's p_max.
    """
    if counts.get("ranked"):
        return None
    u = config.units
    m = config.search.min_contacts or config.contacts
    fx, cand = config.fixel, config.candidates
    if counts.get("faces_usable") == 0:
        return (f"no face can take a fixel: of {counts['faces']} faces, none is both at least "
                f"faces.min_area_fraction = {config.faces.min_area_fraction:g} of the part's area and not kept free: "
                "try --set faces.min_area_fraction=0 or fewer --keep-free faces")
    if counts["candidates"] == 0:
        radius_name = "fixel.tip_radius" if fx.kind == "pin" else "fixel.pad_radius"
        radius = contact_radius(fx) if all(v is not None for v in (fx.tip_radius, fx.pad_radius)) else None
        margin = cand.inset_margin
        if radius is None or margin is None:
            return "no candidates were sampled: try a smaller fixel tip or candidates.inset_margin"
        inset = radius + margin
        width = counts.get("usable_face_width")
        text = (f"no candidates: faces under {_num(2 * inset)} {u} wide get none with {radius_name.split('.')[1]} "
                f"{_num(radius)} {u} and candidates.inset_margin {_num(margin)} {u}")
        if width is None or not np.isfinite(width) or width <= 0:
            return text + f": try a smaller --set {radius_name}"
        # the widest face then holds a band of candidates: radius + margin at 35% of its width
        half = 0.35 * width
        new_margin = min(margin, _round_down(0.1 * half))
        new_radius = _round_down(half - new_margin)
        sets = f"--set {radius_name}={new_radius:g}"
        if new_margin < margin:
            sets += f" --set candidates.inset_margin={new_margin:g}"
        clearance = config.access.part_clearance
        if clearance is not None and clearance >= 0.9 * new_radius:
            # a pin's body starts about a tip radius off the face: its clearance must be less
            sets += f" --set access.part_clearance={_round_down(0.5 * new_radius):g}"
        return text + f" (the widest usable face is {_num(width)} {u} across): try {sets}"
    by_status = counts.get("candidates_by_status", {})
    usable = counts["candidates_usable"]
    if usable == 0:
        worst, n = max(((k, v) for k, v in by_status.items() if k != status.OK), key=lambda kv: kv[1])
        share = f"{n} of {counts['candidates']} candidates are {worst}"
        advice = {
            status.COLLIDES: _collides_advice(counts, config),
            status.NO_ACCESS: (f"no straight approach over length + stroke {_num(fx.length + fx.stroke)} {u}: try "
                               f"--set fixel.length={_round_down(0.5 * fx.length):g} "
                               f"--set fixel.stroke={_round_down(0.5 * fx.stroke):g}")
            if fx.length is not None and fx.stroke is not None else "try a shorter fixel",
            status.CROSSES_BASEPLATE: "the fixels cross the baseplate: try --no-baseplate",
            status.BLOCKS_MACHINING: "the fixels stand in the tool corridors of the faces kept free: keep fewer "
                                     "faces free or shorten access.tool_length",
        }.get(worst, "")
        return f"no candidate a fixel can stand on: {share}; {advice}"
    if usable < m:
        tries = [f"--contacts {usable}"] if usable >= 3 else []
        if cand.spacing:
            tries.append(f"--set candidates.spacing={_round_down(0.5 * cand.spacing):g}")
        return (f"only {usable} usable candidate{'s' * (usable != 1)} for {m} contacts"
                + (f": try {' or '.join(tries)}" if tries else ""))
    if counts["layouts_evaluated"] == 0:
        return f"no layout could be formed from {usable} usable candidates for {m} contacts"
    if counts["accessible"] == 0:
        st = table["status"].value_counts()
        worst = str(st.index[0])
        text = f"none of the {counts['layouts_evaluated']} layouts evaluated is accessible (most are {worst})"
        if worst == status.TOO_CLOSE and config.access.fixel_clearance:
            near = table.loc[table["status"] == status.TOO_CLOSE, "min_clearance"].max()
            value = _round_down(0.9 * float(near)) if np.isfinite(near) and near > 0 else \
                _round_down(0.5 * config.access.fixel_clearance)
            return text + f": their fixels are closer than access.fixel_clearance " \
                          f"{_num(config.access.fixel_clearance)} {u}: try --set access.fixel_clearance={value:g}"
        return text
    if counts["accessible_force_closure"] == 0:
        acc = table[table["accessible"].astype(bool)]
        best = acc["p"].min() if len(acc) else np.nan
        more = f"--contacts {config.contacts + 1}" if config.contacts < 8 else ""
        mu = f"--mu {max(0.5, round(config.mu * 1.5, 2)):g}" if config.mu < 1 else ""
        tries = " or ".join(t for t in (more, mu) if t)
        return (f"none of the {counts['accessible']} accessible layouts is force-closure"
                + (f" (least p {_num(best)}; force closure needs p < 1)" if np.isfinite(best) else "")
                + (f": try {tries}" if tries else ""))
    p_max = config.ranking.p_max
    if p_max is not None:
        fc = table[table["accessible"].astype(bool) & table["force_closure"].astype(bool)]
        best = float(fc["p"].min()) if len(fc) else np.nan
        return (f"every accessible force-closure layout has p above ranking.p_max = {p_max:g} (least p "
                f"{_num(best)}): try --set ranking.p_max={float(np.ceil(best * 100) / 100):g}")
    return None


def study_summary(part, config: StudyConfig, table, counts, timings, search) -> dict:
    """summary.json's dictionary (``search`` is :func:`search_info`'s)."""
    cats = table["category"].value_counts().to_dict()
    categories = {c: int(cats.get(c, 0)) for c in ("a", "b", "c", "d")}
    # category '' is both a layout pruned before the LP and a rank-6 layout whose LP failed
    unscored = int(((table["category"] == "") & (table["wrench_rank"] >= 0)).sum())
    if counts["layouts_pruned"]:
        categories["pruned"] = counts["layouts_pruned"]
    if unscored:
        categories["solver_failed"] = unscored
    best = None
    ranked = table[table["rank"].notna()]
    if len(ranked):
        row = ranked.sort_values("rank").iloc[0]
        best = {"layout_id": int(row["layout_id"]), "p": float(row["p"]), "p_is_bound": bool(row["p_is_bound"]),
                "safety_factor": float(row["safety_factor"]), "accessibility": float(row["accessibility"]),
                "min_clearance": float(row["min_clearance"]), "faces": str(row["faces"])}
        for name in ("locating_rank", "min_clamp_force", "position_error", "epsilon"):
            if name in row.index and pd.notna(row[name]):
                best[name] = float(row[name])
    return {
        "part": part.summary(),
        "units": part.units,
        # the length unit a STEP/IGES file declares (its coordinates were converted to units)
        "file_units": part.file_units,
        "warnings": list(part.warnings),
        "counts": counts,
        "categories": categories,
        "statuses": {s: int(v) for s, v in table["status"].value_counts().items()},
        "best": best,
        # why nothing was ranked (the terminal line and the report's banner show it)
        "note": why_nothing(counts, config, table),
        "search": search,
        "timings": {k: round(v, 6) for k, v in timings.items()},
        "config": config.to_dict(),
        "version": __version__,
    }


def scheme_stop_reason(info: dict) -> str:
    """How a 3-2-1 / N-2-1 study ended, in words (summary.json's search "stop_reason" for a scheme)."""
    if info.get("reason"):
        return str(info["reason"])
    built, triples = int(info.get("layouts", 0)), int(info.get("datum_triples", 0))
    refined = int(info.get("refined", 0))
    text = (f"built {built} {info.get('scheme', '')} layout{'s' * (built != 1)} over {triples} datum "
            f"triple{'s' * (triples != 1)}")
    return text + (f", refined the best {refined}" if refined else "")


def search_info(sizes, outcomes, refinements, seeds) -> dict:
    """summary.json's "search": what was searched, why it stopped, and the best key's history."""
    order = ["time", "budget", "converged", "complete", "none"]
    stops = [o.stop for o in outcomes]
    # the study stopped for the most limiting reason of its sizes
    stop = min(stops, key=order.index) if stops else "none"
    history, offset = [], 0
    for o in outcomes:
        for n, best in o.history:
            history.append([int(n + offset), float(best) if best < INACCESSIBLE else None])
        offset += int(o.history[-1, 0]) if len(o.history) else 0
    return {
        "strategy": ",".join(sorted({o.strategy for o in outcomes})),
        "sizes": sizes,
        "stop": stop,
        "stop_reason": STOP_REASONS[stop],
        "stops": dict(zip([str(m) for m in sizes], stops, strict=True)),
        "starts": int(sum(o.starts for o in outcomes)),
        "rounds": int(sum(o.rounds for o in outcomes)),
        "truncated": bool(any(o.truncated for o in outcomes)),
        "refined": int(sum(len(r.p) for r in refinements)),
        "refine_evaluated": int(sum(r.evaluated for r in refinements)),
        "refine_converged": bool(all(r.converged.all() for r in refinements)),
        "seed_layouts": int(sum(len(s[0]) for s in seeds.values())),
        "history": history,
    }


def _num(x: float, digits: int = 3) -> str:
    """A number for a sentence: ``digits`` significant digits, never -0."""
    if not np.isfinite(x):
        return str(x)
    text = f"{float(x):.{digits}g}"
    return "0" if text in ("-0", "0") else text


def verdict(table: pd.DataFrame, contacts: pd.DataFrame, summary: dict, config: StudyConfig) -> str:
    """The study's answer in one sentence: what the report's first line and the batch index say.

    For example "Locates the part (3-2-1 on faces 3, 7, 12); holds the 13 load cases with 3
    clamps, 410 N in total; position error 0.012 mm for +/-0.01 mm locators; force closure
    p = 0.23." A rank 1 whose position error exceeds ``fixture.error_limit`` tolerances "Locates
    the part poorly", and the position error says how many tolerances it is.
    """
    units = summary.get("units", config.units)
    ranked = table[table["rank"].notna()].sort_values("rank")
    if ranked.empty:
        why = summary.get("note") or "no layout is accessible and force closure"
        return f"No fixture found: {why}"
    row = ranked.iloc[0]
    mine = contacts[contacts["layout_id"] == row["layout_id"]]
    roles = mine["role"].astype(str).to_numpy()
    locator_faces = list(dict.fromkeys(int(f) for f in mine["face_id"].to_numpy()[roles == "locator"]))
    n_clamps = int((roles == "clamp").sum())
    parts = []
    lrank = row.get("locating_rank")
    scheme = config.fixture.scheme
    where = f"{scheme} on faces {', '.join(map(str, locator_faces))}" if scheme != "free" else \
        f"{int((roles == 'locator').sum())} locators on faces {', '.join(map(str, locator_faces))}"
    spin = row.get("free_spin") if isinstance(row.get("free_spin"), str) else ""
    if spin and scheme != "free" and int((roles == "locator").sum()) == config.fixture.n_locators() - 1:
        # a round part's N-2: a V on its round side, no tertiary
        n_primary = config.fixture.n_locators() - 3
        where = f"{n_primary}-2 on faces {', '.join(map(str, locator_faces))}, a V on the round side"
    round_side = int(((summary.get("search") or {}).get("scheme") or {}).get("round_side", -1))
    if round_side >= 0 and scheme != "free":
        # a V on a round side that is not a body of revolution's, and a tertiary that stops the spin
        spin_face = int(mine["face_id"].to_numpy()[roles == "locator"][-1])
        where += f": a V on the round side (face {round_side}), the spin stopped on face {spin_face}"
    if pd.notna(lrank) and int(lrank) == 6 and spin:
        parts.append(f"Locates the part ({where}; its spin about its axis, which moves no surface, is left free)")
    elif pd.notna(lrank) and int(lrank) == 6:
        parts.append(f"Locates the part{' poorly' if _locates_poorly(row, config) else ''} ({where})")
    elif pd.notna(lrank):
        free = str(row.get("free_motions") or "").split(";")[0].strip()
        parts.append(f"Does not locate the part ({where}: locator rank {int(lrank)}"
                     + (f", {free}" if free else "") + ")")
    else:
        parts.append(f"Locating not analysed ({where})")
    n_cases = len(summary.get("loads") or [])
    holds = row.get("clamp_holds")
    if n_cases and pd.notna(holds) and bool(holds):
        total = float(row["min_clamp_force"])
        parts.append(f"holds the {n_cases} load cases with {n_clamps} clamp{'s' if n_clamps != 1 else ''}, "
                     f"{_num(total)} N in total")
    elif n_cases and pd.notna(holds):
        parts.append(f"does not hold the {n_cases} load cases with {n_clamps} clamp{'s' if n_clamps != 1 else ''}")
    err = row.get("position_error")
    if pd.notna(err) and config.fixture.tolerance is not None:
        tol = float(config.fixture.tolerance)
        parts.append(f"position error {_num(float(err))} {units} for +/-{_num(tol)} {units} locators"
                     + (f", {float(err) / tol:.0f} times their tolerance (over fixture.error_limit, "
                        f"{_num(config.fixture.error_limit)})" if _locates_poorly(row, config) else ""))
    p = float(row["p"])
    parts.append(f"force closure p <= {_num(p)}" if bool(row.get("p_is_bound", False)) else
                 f"force closure p = {_num(p)}")
    return "; ".join(parts) + "." + _hardware_sentence(row, summary.get("hardware"))


def _locates_poorly(row, config: StudyConfig) -> bool:
    """Whether the layout's worst-case position error exceeds ``fixture.error_limit`` locator
    tolerances (the fixture ranking puts such layouts after those that locate well; when rank 1 is
    one, none locates well)."""
    err, tol = row.get("position_error"), config.fixture.tolerance
    return bool(pd.notna(err) and tol and float(err) > config.fixture.error_limit * float(tol))


def rank1_build(table: pd.DataFrame, hardware: dict | None) -> dict | None:
    """summary.json's ``hardware.rank_1``: whether the rank-1 layout was built, and if not, why.

    Returns
    -------
    dict or None
        ``{"buildable": bool, "reason": str}``: the reason is its first contact's, without the
        figures ("contact 2: no free grid hole within reach of an element that fits"; "" when
        built). None without a build or a ranked layout.
    """
    ranked = table[table["rank"].notna()].sort_values("rank")
    if not hardware or ranked.empty:
        return None
    return _build_outcome(ranked.iloc[0], hardware)


def _build_outcome(row, hardware: dict) -> dict:
    """:func:`rank1_build` for the rank-1 layout's ``row``."""
    if hardware.get("transform") is not None and bool(row.get("buildable", False)):
        return {"buildable": True, "reason": ""}
    reason = str(row.get("build_reason") or "")
    if not reason:
        rejected = hardware.get("rejected") or {}
        reason = next(iter(rejected), "") if rejected else ""
    return {"buildable": False, "reason": reason.split("; ")[0].split(" (")[0]}


def _hardware_sentence(row, hardware: dict | None) -> str:
    """" Built from <catalogue>: ..." or " Not buildable from <catalogue>: <reason>." ("" without a build)."""
    if not hardware:
        return ""
    catalogue = str(hardware.get("catalog") or "the catalogue")
    built = _build_outcome(row, hardware)
    if built["buildable"]:
        n = hardware.get("elements")
        what = f"{int(n)} elements" if n else "catalogue elements"
        before = [c for c in hardware.get("catalogs_tried") or [] if c != catalogue]
        why = f" ({', '.join(before)} built none of the best layouts: the part is small for its grid)" if before else ""
        return f" Built from {catalogue}{why}: {what} on the baseplate grid (setup.html, fixture.csv, bom.csv)."
    reason = built["reason"]
    return f" Not buildable from {catalogue}" + (f": {reason}." if reason else ".")
