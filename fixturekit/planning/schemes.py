"""Scheme layouts: 3-2-1 and N-2-1 locating with clamps, built over the candidates.

A 3-2-1 layout puts 3 locators on a primary datum face, 2 on a secondary and 1 on a tertiary; the
three faces are planar and mutually non-parallel (pairwise at least ``fixture.datum_angle`` apart,
and their normals spanning space), so the six locators fix the part (rank J = 6). N-2-1 puts
``fixture.locators - 3`` locators on the primary face. Clamps push the part onto the locators: the
first opposes the primary face, the second the secondary, the third the tertiary (further ones
oppose the primary again), each at the opposing face's candidate nearest the line through its
datum locators' centroid along the datum's normal, so the clamp presses through them.

The part sits on a baseplate in its set-up pose (``setup.up``): unless the datums are named, the
primary is among the planar faces looking down (outward normal within ``setup.primary_angle_deg`` of
-up: its locators push up, against gravity) and the secondary and tertiary among the side faces
(normal within ``setup.side_angle_deg`` of horizontal), the largest first; slopes and chamfers are
used only when no face of the right orientation is left. The first clamp then presses down.

The builder works per datum triple (the given faces, or the largest suitable faces' combinations):
locators spread on their faces (the largest triangle, or greedy farthest points, on the primary;
the widest pair along the primary's plane on the secondary; on the tertiary the candidate that
makes |det J| largest), a few variants each, then the clamps. Layouts are (K, m) candidate indices,
locators first (primary, secondary, tertiary), then clamps; only deterministic ones are kept.
They are scored by the study's evaluator like any searched layout; :func:`fixturekit.run_study`
refines the best of them on the surface (contacts stay on their faces, so the datums keep their
locators) and keeps a refined layout only when its locators still fix the part.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from ..config import StudyConfig
from ..errors import ConfigError
from ..fixture.locating import locator_jacobian, locator_rank
from ..geometry.candidates import keep_free_faces

__all__ = ["SchemeLayouts", "scheme_layouts"]

#: datum triples tried when the search chooses: primary among this many largest planar faces, ...
_PRIMARY_FACES, _SECONDARY_FACES, _TERTIARY_FACES = 4, 6, 8
#: variants per datum triple (primary spreads x secondary pairs)
_PRIMARY_VARIANTS, _SECONDARY_VARIANTS = 2, 2
#: at most this many candidates of a face enter the spread search (the best spread first)
_FACE_POOL = 40


@dataclass(frozen=True)
class SchemeLayouts:
    """Layouts of a scheme.

    Attributes
    ----------
    layouts : (K, m) int
        Candidate indices, locators first, then clamps.
    roles : (K, m) str
        "locator" or "clamp".
    datums : (K, 3) int
        Primary, secondary and tertiary face ids.
    triples : int
        Datum triples tried.
    reason : str
        Why there is no layout, in words ("" when there are some).
    round_side : int
        See the attribute's comment.
    """

    layouts: np.ndarray
    roles: np.ndarray
    datums: np.ndarray
    triples: int
    reason: str = ""
    #: the round side's face where the layouts locate a part that is not a body of revolution in a
    #: V on it and stop its spin with the tertiary (a flange's rim), else -1
    round_side: int = -1


def _named_face(faces, selector: str, field: str) -> list[int]:
    try:
        ids = keep_free_faces(faces, (selector,))
    except ConfigError as exc:
        raise ConfigError(str(exc).replace("candidates.keep_free", f"fixture.{field}")) from None
    ids = [int(f) for f in ids if faces.kind[f] == "planar"]
    if not ids:
        raise ConfigError(f"fixture.{field}: {selector!r} names no planar face of the part")
    return sorted(ids, key=lambda f: -faces.area[f])


def _max_triangles(pts: np.ndarray, k: int) -> list[np.ndarray]:
    """Up to k index triples of ``pts`` with the largest triangle areas (distinct triples)."""
    n = len(pts)
    if n < 3:
        return []
    combos = np.array(list(itertools.combinations(range(n), 3)))
    a, b, c = pts[combos[:, 0]], pts[combos[:, 1]], pts[combos[:, 2]]
    area = np.linalg.norm(np.cross(b - a, c - a), axis=1)
    order = np.argsort(-area, kind="stable")[:k]
    return [combos[i] for i in order if area[i] > 0]


def _spread(pts: np.ndarray, count: int, k: int) -> list[np.ndarray]:
    """Up to k index sets of ``count`` points spread out: the largest triangles plus farthest points."""
    out = []
    for tri in _max_triangles(pts, k):
        chosen = list(tri)
        while len(chosen) < count and len(chosen) < len(pts):
            d = np.min(np.linalg.norm(pts[:, None] - pts[chosen][None], axis=2), axis=1)
            d[chosen] = -1
            chosen.append(int(np.argmax(d)))
        if len(chosen) == count:
            out.append(np.array(chosen))
    return out


def _widest_pairs(pts: np.ndarray, direction: np.ndarray, k: int) -> list[np.ndarray]:
    """Up to k index pairs of ``pts`` farthest apart along ``direction``."""
    n = len(pts)
    if n < 2:
        return []
    s = pts @ direction
    pairs = np.array(list(itertools.combinations(range(n), 2)))
    gap = np.abs(s[pairs[:, 0]] - s[pairs[:, 1]])
    order = np.argsort(-gap, kind="stable")[:k]
    return [pairs[i] for i in order if gap[i] > 0]


def scheme_layouts(candidates, usable: np.ndarray, faces, config: StudyConfig, symmetry=None,
                   pins: np.ndarray | None = None) -> SchemeLayouts:
    """3-2-1 or N-2-1 layouts with clamps over the usable candidates.

    Why one long function: the datum-face choice, the locator sets on them and the clamps over
    them are one enumeration whose steps narrow the same candidate arrays.

    Parameters
    ----------
    candidates : CandidateSet
    usable : (u,) int
        Indices of the candidates that pass the per-candidate access checks.
    faces : FaceSet
    config : StudyConfig
        ``fixture.scheme`` "3-2-1" or "N-2-1", ``fixture.clamps``, ``fixture.locators``, the datum
        selectors and ``fixture.datum_angle``; at most ``search.max_layouts`` layouts are built.
    symmetry : (point (3,), direction (3,)), optional
        The part's axis of revolution (``Part.revolution``). Standing upright (the axis within
        ``setup.primary_angle_deg`` of up), a round part gets 3-2 layouts instead (N-2 for N-2-1):
        the primary as above and two side locators in a V on its round side (their inward normals
        about 90 degrees apart, at one height), as a shop sets a turned part against a V-block or
        two stops. Its spin about the axis moves no surface, so five locators locate it. A 3-2-1
        layout whose tertiary does not stop that spin (a facet of the round side) is dropped.
    pins : (q,) int, optional
        Candidates a locating pin from the plate reaches (:func:`fixturekit.access.checks.pin_reach`)
        that ``usable`` lacks: a bolt hole's wall. A part with no 3-2-1 layout and no axis of
        revolution, but with a round side standing upright (a convex cylindrical face, a flange's
        rim), gets 3-2-1 layouts of the same V plus a tertiary that stops its spin, among the
        usable candidates and these: a pin in a bolt hole, a stop on a flat or a key.

    Returns
    -------
    SchemeLayouts
        Possibly empty (no three usable, mutually non-parallel planar faces).

    Raises
    ------
    ConfigError
        A datum selector that names no planar face, or two datums naming the same face.
    """
    fx = config.fixture
    n_loc = fx.n_locators()
    n_primary = n_loc - 3
    n_clamps = fx.n_clamps()
    m = n_loc + n_clamps
    usable = np.asarray(usable, dtype=np.int64)
    pools, inward, face_of, size = _datum_pools(candidates, usable, faces)
    planar = sorted(pools, key=lambda k: -size[k])
    cos_par = np.cos(np.radians(fx.datum_angle))
    cos_wedge = np.cos(2 * np.arctan(config.mu)) - 1e-9

    up = np.asarray(config.up_vector(), dtype=float)
    cos_primary = np.cos(np.radians(config.setup.primary_angle_deg))
    sin_side = np.sin(np.radians(config.setup.side_angle_deg))

    def oriented(field: str) -> list[int]:
        """The planar faces a datum of the set-up may use: the primary looks down onto the
        baseplate, the others are side faces (chamfers and slopes only when nothing else is left)."""
        if field == "primary":
            fit = [k for k in planar if inward[k] @ up >= cos_primary]
        else:
            fit = [k for k in planar if abs(inward[k] @ up) <= sin_side]
        return fit or list(planar)

    def choices(field: str, limit: int) -> list[int]:
        sel = str(getattr(fx, field)).strip()
        if sel:
            return [f for f in _named_face(faces, sel, field) if f in pools] or []
        return [int(f) for f in oriented(field)[:limit]]

    prim, sec, ter = (choices("primary", _PRIMARY_FACES), choices("secondary", _SECONDARY_FACES),
                      choices("tertiary", _TERTIARY_FACES))
    rows, datums, triples = [], [], 0
    for f1, f2, f3 in itertools.product(prim, sec, ter):
        if len({f1, f2, f3}) < 3:
            continue
        n1, n2, n3 = inward[f1], inward[f2], inward[f3]
        if max(abs(n1 @ n2), abs(n1 @ n3), abs(n2 @ n3)) > cos_par:
            continue
        # two datums closer to opposing than twice the friction angle wedge the part: their
        # locators alone could hold it by friction, which no passive locator can be relied on for
        if min(n1 @ n2, n1 @ n3, n2 @ n3) < -cos_wedge:
            continue
        if abs(np.linalg.det(np.stack([n1, n2, n3]))) < (1 - cos_par) / 2:
            continue
        if len(pools[f1]) < n_primary or len(pools[f2]) < 2 or len(pools[f3]) < 1:
            continue
        triples += 1
        line = np.cross(n1, n2)
        line /= np.linalg.norm(line)
        for p_set in _spread(candidates.points[pools[f1]], n_primary, _PRIMARY_VARIANTS):
            for s_pair in _widest_pairs(candidates.points[pools[f2]], line, _SECONDARY_VARIANTS):
                base = np.concatenate([pools[f1][p_set], pools[f2][s_pair]])
                t = _best_tertiary(candidates, base, pools[f3])
                if t is None:
                    continue
                locators = np.append(base, t)
                clamps = _clamps(candidates, usable, locators, [f1, f2, f3], n_primary, n_clamps, cos_par,
                                 np.cos(np.radians(config.hardware.angle_tol_deg)), up=(up, cos_primary))
                if clamps is None:
                    continue
                rows.append(np.concatenate([locators, clamps]))
                datums.append((face_of[f1], face_of[f2], face_of[f3]))
        if len(rows) >= config.search.max_layouts:
            break
    if symmetry is not None and rows:
        # on a round part, locators on its round side leave the spin as good as free
        stops_spin = _stops_spin(candidates.points[np.stack(rows)[:, :n_loc]],
                                 candidates.normals[np.stack(rows)[:, :n_loc]], symmetry)
        rows = [r for r, keep in zip(rows, stops_spin, strict=True) if keep]
        datums = [d for d, keep in zip(datums, stops_spin, strict=True) if keep]
    upright = symmetry is not None and abs(np.asarray(symmetry[1], float) @ up) >= cos_primary
    if upright and not rows and not str(fx.secondary).strip() and not str(fx.tertiary).strip():
        n_loc = n_primary + 2
        m = n_loc + n_clamps
        rows, datums, triples = _round_layouts(candidates, usable, prim, pools, face_of, symmetry, up, sin_side,
                                               n_primary, n_clamps, cos_par, config)
    side = None
    if not rows and symmetry is None and not str(fx.secondary).strip() and not str(fx.tertiary).strip():
        side = _round_side(candidates, usable, faces, up, cos_primary)
    if side is not None:
        spin_pool = np.union1d(usable, np.asarray([] if pins is None else pins, dtype=np.int64))
        rows, datums, triples = _round_layouts(candidates, usable, prim, pools, face_of, side[:2], up, sin_side,
                                               n_primary, n_clamps, cos_par, config, spin_pool=spin_pool)
    roles = np.array(["locator"] * n_loc + ["clamp"] * n_clamps, dtype=object)
    if not rows and side is not None:
        reason = (f"no {fx.scheme} layout: the part has no three flat datums, and its round side (face "
                  f"{side[2]}) gets a V, but no flat primary face looking down, or no two usable candidates "
                  "90 degrees apart on the round side, or no locator that stops its spin about the side's axis "
                  "(a pin in a hole from the plate, a stop on a flat), or no clamp candidates, were found")
        return SchemeLayouts(np.zeros((0, m), dtype=np.int64), np.zeros((0, m), dtype=object),
                             np.zeros((0, 3), dtype=np.int64), triples, reason)
    if not rows and upright:
        reason = (f"no {fx.scheme} layout: the part is round about its axis (a body of revolution) and gets "
                  f"{n_primary}-2 layouts (a V on its round side), but no flat primary face looking down, or no "
                  "two usable candidates 90 degrees apart on its round side, or no clamp candidates, were found")
        return SchemeLayouts(np.zeros((0, m), dtype=np.int64), np.zeros((0, m), dtype=object),
                             np.zeros((0, 3), dtype=np.int64), triples, reason)
    if not rows:
        reason = (f"no {fx.scheme} layout: the part has {len(planar)} flat datum(s) with usable candidates "
                  "(planar faces, or flat patches of curved ones); "
                  f"a {fx.scheme} layout needs three flat datums at least {fx.datum_angle:g} degrees "
                  f"from parallel with {n_primary}, 2 and 1 usable candidates"
                  + (", and clamp candidates" if triples else "")
                  + " (try fixture.primary/secondary/tertiary, a smaller fixel or a finer candidates.spacing)")
        return SchemeLayouts(np.zeros((0, m), dtype=np.int64), np.zeros((0, m), dtype=object),
                             np.zeros((0, 3), dtype=np.int64), triples, reason)
    layouts = np.stack(rows)[: config.search.max_layouts].astype(np.int64)
    datums = np.asarray(datums, dtype=np.int64)[: len(layouts)]
    _, first = np.unique(layouts, axis=0, return_index=True)
    first = np.sort(first)
    layouts, datums = layouts[first], datums[first]
    return SchemeLayouts(layouts, np.tile(roles, (len(layouts), 1)), datums, triples,
                         round_side=-1 if side is None else side[2])


#: a V's two inward normals lie this far from 90 degrees apart at most (degrees), their heights
#: within this many candidate spacings, and each within this angle of radial (degrees)
_VEE_ANGLE_DEG, _VEE_HEIGHT_SPACINGS, _RADIAL_DEG = 15.0, 1.5, 5.0
#: V pairs tried per primary spread
_VEE_VARIANTS = 3


def _radial(points: np.ndarray, symmetry) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each point's offset square to a round part's axis, its length, and the axis direction."""
    c, a = (np.asarray(x, dtype=float) for x in symmetry)
    rel = points - c
    radial = rel - (rel @ a)[..., None] * a
    return radial, np.linalg.norm(radial, axis=-1), a


def _stops_spin(points: np.ndarray, normals: np.ndarray, symmetry) -> np.ndarray:
    """(K,) whether some locator of each layout (K, l, 3) pushes across a round part's spin: its
    normal at least ``_RADIAL_DEG`` off radial in the plane square to the axis (a flat, a key, a
    hole's wall). Locators on the round side itself, however faceted, do not: their spin
    stiffness is the facets' few tenths of a degree."""
    radial, r, a = _radial(points, symmetry)
    lever = np.abs(np.einsum("...k,k->...", np.cross(radial, normals), a))      # |(r x n) . a|
    with np.errstate(invalid="ignore", divide="ignore"):
        across = np.where(r > 0, lever / r, 0.0) >= np.sin(np.radians(_RADIAL_DEG))
    return across.any(axis=-1)


def _vee_pairs(candidates, usable: np.ndarray, symmetry, up: np.ndarray, sin_side: float, k: int) -> list[np.ndarray]:
    """Up to k candidate pairs forming a V on a round part's side: inward normals horizontal (within
    ``setup.side_angle_deg``), radial, about 90 degrees apart and at one height; the widest
    (largest radius) first, then the lowest (nearest the primary), in distinct directions."""
    pts, nrm = candidates.points[usable], candidates.normals[usable]
    radial, r, _ = _radial(pts, symmetry)
    with np.errstate(invalid="ignore", divide="ignore"):
        inward = -radial / r[:, None]
    fit = (np.abs(nrm @ up) <= sin_side) & (r > 0) & (np.sum(nrm * inward, axis=1) >= np.cos(np.radians(_RADIAL_DEG)))
    idx = np.flatnonzero(fit)
    if len(idx) < 2:
        return []
    height = pts[idx] @ up
    order = np.lexsort((height, -np.round(r[idx], 6)))[:4 * _FACE_POOL]
    idx, height = idx[order], height[order]
    spacing = float(candidates.spacing) if np.isfinite(candidates.spacing) else float(np.ptp(height)) or 1.0
    n = nrm[idx]
    cos = np.clip(n @ n.T, -1.0, 1.0)
    off = np.abs(np.degrees(np.arccos(cos)) - 90.0)
    same = np.abs(height[:, None] - height[None, :]) <= _VEE_HEIGHT_SPACINGS * spacing
    ok = np.triu((off <= _VEE_ANGLE_DEG) & same, 1)
    i, j = np.nonzero(ok)
    if len(i) == 0:
        return []
    # the best-ranked pair first (the order above), then the nearest 90 degrees
    pick = np.lexsort((off[i, j], np.maximum(i, j)))
    out, bisectors = [], []
    for q in pick:
        b = n[i[q]] + n[j[q]]
        b /= np.linalg.norm(b)
        if any(float(b @ d) > np.cos(np.radians(30.0)) for d in bisectors):
            continue
        out.append(usable[idx[[i[q], j[q]]]])
        bisectors.append(b)
        if len(out) == k:
            break
    return out


def _round_side(candidates, usable: np.ndarray, faces, up: np.ndarray, cos_primary: float):
    """The round side a V locates a part by that is not a body of revolution (a flange's rim):
    (a point of its axis, the axis, the face) of the largest convex cylindrical face standing
    upright (its axis within ``setup.primary_angle_deg`` of up) with two usable candidates, or None."""
    best = None
    for f in np.flatnonzero(np.asarray(faces.kind) == "cylindrical"):
        a = np.asarray(faces.axis[f], dtype=float)
        if not np.all(np.isfinite(a)) or abs(a @ up) < cos_primary:
            continue
        idx = usable[candidates.face_id[usable] == f]
        if len(idx) < 2:
            continue
        radial, _, _ = _radial(candidates.points[idx], (faces.axis_point[f], a))
        # convex: the inward normals point towards the axis (a hole's wall points away)
        if np.mean(np.sum(candidates.normals[idx] * radial, axis=1) < 0) <= 0.5:
            continue
        if best is None or faces.area[f] > faces.area[best]:
            best = int(f)
    return None if best is None else (np.asarray(faces.axis_point[best], float), np.asarray(faces.axis[best], float), best)


def _spin_stop(candidates, locators: np.ndarray, pool: np.ndarray, symmetry, up: np.ndarray, sin_side: float):
    """The tertiary that stops a V-located part's spin about its round side's axis: of the side
    candidates of ``pool`` off the locators' faces that push across the spin (:func:`_stops_spin`),
    the one that makes |det J| largest, or None."""
    fid = candidates.face_id
    pool = pool[~np.isin(fid[pool], fid[locators])]
    pool = pool[np.abs(candidates.normals[pool] @ up) <= sin_side]
    if len(pool) == 0:
        return None
    pool = pool[_stops_spin(candidates.points[pool][:, None], candidates.normals[pool][:, None], symmetry)]
    return _best_tertiary(candidates, locators, pool) if len(pool) else None


def _round_layouts(candidates, usable, primaries, pools, face_of, symmetry, up, sin_side, n_primary, n_clamps,
                   cos_par, config: StudyConfig, spin_pool: np.ndarray | None = None):
    """A round part's N-2 layouts: (rows, datums, primaries tried) for :func:`scheme_layouts`.

    With ``spin_pool`` (a round side on a part that is not a body of revolution) each gets a
    tertiary that stops the spin (:func:`_spin_stop`): N-2-1 layouts."""
    rows, datums = [], []
    pairs = _vee_pairs(candidates, usable, symmetry, up, sin_side, _VEE_VARIANTS)
    cos_straight = np.cos(np.radians(config.hardware.angle_tol_deg))
    tried = 0
    for f1 in primaries:
        if len(pools[f1]) < n_primary or not pairs:
            continue
        tried += 1
        for p_set in _spread(candidates.points[pools[f1]], n_primary, _PRIMARY_VARIANTS):
            for pair in pairs:
                locators = np.concatenate([pools[f1][p_set], pair])
                third = -1
                if spin_pool is not None:
                    t = _spin_stop(candidates, locators, spin_pool, symmetry, up, sin_side)
                    if t is None:
                        continue
                    locators, third = np.append(locators, t), int(candidates.face_id[t])
                if locator_rank(candidates.points[locators], candidates.normals[locators],
                                symmetry if spin_pool is None else None) != 6:
                    continue
                # the further clamps press down (primary, V, primary, ...) or into the V again
                orders = {tuple(k % 2 for k in range(n_clamps)), tuple(min(k, 1) for k in range(n_clamps))}
                for order in sorted(orders):
                    clamps = _clamps(candidates, usable, locators, None, n_primary, n_clamps, cos_par, cos_straight,
                                     round_side=True, order=order, up=(up, np.cos(np.radians(config.setup.primary_angle_deg))))
                    if clamps is None:
                        continue
                    rows.append(np.concatenate([locators, clamps]))
                    datums.append((face_of[f1], int(candidates.face_id[pair[0]]), third))
        if len(rows) >= config.search.max_layouts:
            break
    return rows, datums, tried


#: candidates of a curved face whose normals lie within this angle of each other form one flat
#: datum patch (the flat sides of a plate merged with its rounded corners into one smooth face)
_PATCH_ANGLE_DEG = 3.0


def _datum_pools(candidates, usable: np.ndarray, faces):
    """The flat datums a scheme may use: planar faces, and flat patches of curved faces.

    Returns dicts keyed by datum: the candidate pool (best spread first, at most ``_FACE_POOL``),
    the inward normal, the face id, and a size to rank by (the face's area; a patch's candidate
    count times the squared spacing).
    """
    fid = candidates.face_id
    pools, inward, face_of, size = {}, {}, {}, {}
    next_key = len(faces.area)
    spacing = float(candidates.spacing) if np.isfinite(candidates.spacing) else 1.0
    cos_patch = np.cos(np.radians(_PATCH_ANGLE_DEG))
    for f in np.unique(fid[usable]):
        idx = usable[fid[usable] == f]
        if faces.kind[f] == "planar":
            key = int(f)
            pools[key], inward[key], face_of[key], size[key] = (idx[:_FACE_POOL], -np.asarray(faces.normal[f], float),
                                                                int(f), float(faces.area[f]))
            continue
        rest = idx
        while len(rest) >= 2:
            n = candidates.normals[rest]
            member = n @ n[0] >= cos_patch
            if member.sum() >= 2:
                mean = n[member].mean(axis=0)
                pools[next_key] = rest[member][:_FACE_POOL]
                inward[next_key] = mean / np.linalg.norm(mean)
                face_of[next_key] = int(f)
                size[next_key] = float(member.sum()) * spacing**2
                next_key += 1
            rest = rest[~member]
    return pools, inward, face_of, size


def _best_tertiary(candidates, base: np.ndarray, pool: np.ndarray) -> int | None:
    """The candidate of ``pool`` that makes the locators' |det J| (or its Gram volume) largest."""
    J = locator_jacobian(candidates.points[np.concatenate([np.repeat(base[None], len(pool), 0),
                                                           pool[:, None]], axis=1)],
                         candidates.normals[np.concatenate([np.repeat(base[None], len(pool), 0),
                                                            pool[:, None]], axis=1)])
    gram = np.linalg.det(np.swapaxes(J, 1, 2) @ J)
    i = int(np.argmax(gram))
    return int(pool[i]) if gram[i] > 0 else None


def _clamps(candidates, usable, locators, datum_faces, n_primary, n_clamps, cos_par,
            cos_straight: float = 1.0, round_side: bool = False, order=None, up=None) -> np.ndarray | None:
    """Clamp candidates opposing the datums in turn (primary, secondary, tertiary, primary ...).

    ``round_side``: the secondary is a V on a round side (no tertiary): the clamps oppose the
    primary and the V (along its bisector); ``order`` (n_clamps,) names the datum (0 or 1) each
    clamp opposes (by default primary, V, primary, ...). A further clamp against a datum that has
    one already stands away from the clamps there are. ``up``: (the set-up's up, cos of
    ``setup.primary_angle_deg``): no clamp pushes up from under the part (a face looking down onto
    the plate is for the primary locators; no catalogue clamp pushes up)."""
    groups = [locators[:n_primary], locators[n_primary:n_primary + 2], locators[n_primary + 2:]]
    if round_side:
        groups = groups[:2]
    if order is None:
        order = [k % len(groups) for k in range(n_clamps)]
    taken = set(int(i) for i in locators)
    out = []
    pts, nrm = candidates.points, candidates.normals
    if up is not None:
        usable = usable[nrm[usable] @ up[0] < up[1]]
    for k in range(n_clamps):
        g = groups[order[k]]
        n_d = nrm[g[0]]
        if round_side:
            n_d = nrm[g].sum(axis=0) / np.linalg.norm(nrm[g].sum(axis=0))
        through = pts[g].mean(axis=0)
        free = np.array([i for i in usable if int(i) not in taken], dtype=np.int64)
        if len(free) == 0:
            return None
        facing = nrm[free] @ n_d
        # a clamp pressing straight against the datum (within the hardware's angle, so that a
        # catalogue clamp can), else one within the datum angle, else the most opposed
        straight = free[facing < -cos_straight]
        opposed = free[facing < -cos_par]
        pool = straight if len(straight) else opposed if len(opposed) else free[facing == facing.min()]
        # distance from the line through the datum locators' centroid along the datum normal
        rel = pts[pool] - through
        off = np.linalg.norm(rel - (rel @ n_d)[:, None] * n_d, axis=1)
        if order[k] in order[:k]:
            # a further clamp on the same side: away from the clamps already there
            off = -np.min(np.linalg.norm(pts[pool][:, None] - pts[out][None], axis=2), axis=1)
        pick = int(pool[np.argmin(off)])
        out.append(pick)
        taken.add(pick)
    return np.array(out, dtype=np.int64)
