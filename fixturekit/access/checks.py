"""Access checks of the fixels: per candidate once, then per layout by table look-ups.

:func:`check_candidates` places a fixel (:mod:`fixturekit.fixels`) on every candidate contact,
standing along the outward normal, and checks it against the part with FCL (the part's BVH is
built once per call). The checks run in this order and the first that fails names the
candidate's status (so a candidate's checks do not follow :data:`~fixturekit.status.STATUSES`:
the corridor, check 3, contains the body and decides ``NO_ACCESS`` before the body clearance,
check 4, can decide ``COLLIDES``):

1. buried (``COLLIDES``): a point of the fixel's axis above the tip zone lies inside the part
   (FCL's mesh queries see surfaces only, so a fixel entirely inside the part needs this test);
2. tip (``COLLIDES``): the tip zone, lifted off its contact by ``access.contact_allowance``, still
   meets the part (a flat pad on a concave face, a tip wedged in a fillet), or holds a vertex of
   the part;
3. corridor (``NO_ACCESS``): the approach corridor, the fixel body swept out along its axis to
   ``length + stroke`` (:class:`~fixturekit.fixels.FixelSolids`), meets the part or holds a
   vertex of it: the contact is at the bottom of a pocket narrower than the fixel, under an
   overhang, beside a wall, or a separate body of the part lies wholly inside the corridor
   (surfaces that do not cross, so only the volume test sees it);
4. clearance (``COLLIDES``): the body (the fixel above its tip zone) passes closer than
   ``access.part_clearance`` to the part;
5. baseplate (``CROSSES_BASEPLATE``, with a baseplate: the schemes' default): the fixel reaches
   past the baseplate's top face, which lies ``fixel.length`` beyond the part's lowest point on the
   baseplate side (-``setup.up``, or ``access.baseplate_side``): the part rests on locators of
   that length; fixels standing on the plate (outward normal within
   ``access.standing_angle_deg`` of the side, contact on the part's lowest plane) are exempt;
6. machining (``BLOCKS_MACHINING``): the fixel meets the tool corridor of a face kept free, the
   union of that face's triangles extruded along their outward normals by ``access.tool_length``.

It also tabulates what a layout needs: the fixel-fixel distance of every candidate pair (FCL,
with a bounding-capsule broad phase; or, with ``pairs``, of only the pairs the given layouts
hold, so that checking a user's many layouts needs memory in proportion to their contacts, not
to their square) and, per candidate, bit-packed sets of the surface samples its fixel blocks and
covers. :func:`check_layouts` then costs only numpy gathers and bit operations over the ``(K, m)``
layouts.

Accessibility of a layout
-------------------------
``S = access.accessibility_samples`` points are drawn on the part's surface with probability
proportional to area (each stands for ``area / S``). A sample is *reachable* when the ray from it
(started ``contact_allowance`` off the surface) along its face's outward normal leaves the part
without meeting it: a tool coming straight down the normal can touch it. A fixel *covers* the
samples within its largest radius of its contact (the contact's footprint) and *blocks* a sample
when that sample's ray passes through the fixel's bounding cylinder (largest radius, from the
contact out to ``length``). For a layout L::

    accessibility(L) = |reachable - covered(L) - blocked(L)| / |reachable - covered(L)|

the area share of the reachable surface outside the contacts that the layout's fixels leave
reachable (NaN if nothing outside the contacts is reachable).
"""

from __future__ import annotations

import dataclasses
import functools
import logging
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import trimesh

from .._shared.validate import check_contacts
from ..config import FixelConfig, StudyConfig
from ..errors import ConfigError
from ..status import (
    BLOCKS_MACHINING,
    COLLIDES,
    CROSSES_BASEPLATE,
    NO_ACCESS,
    OK,
    STATUSES,
    TOO_CLOSE,
)
from . import collision
from .fixels import FixelSolids, _resolved, fixel_profile, fixel_solids, fixel_transforms
from .queries import (
    _covered_bits,
    _pack,
    _points_in_prisms,
    _rays_meet_cylinders,
    _segment_distances,
    _vertices_inside,
    tool_corridor,
)
from .verdicts import CandidateAccess, CandidateVerdicts, LayoutAccess

__all__ = ["CandidateAccess", "CandidateVerdicts", "FixelModels", "LayoutAccess", "candidate_verdicts",
           "check_candidates", "check_layouts", "fixel_models", "fixel_pair_distances", "layout_pairs", "pin_reach", "tool_corridor", "with_baseplate", "with_pins"]

logger = logging.getLogger(__name__)

#: contact points kept per corridor collision, enough to locate the blockage along the axis
_CORRIDOR_CONTACTS = 64
#: one fixed-width string type for every status array (wide enough for the longest status)
_STATUS_DTYPE = f"<U{max(len(code) for code in STATUSES)}"
#: fixel pairs per piece when the pair table's FCL distances are split (``starmap``)
_PAIR_PIECE = 512
#: layouts handled per block in check_layouts (bounds the memory of the gathers)
_LAYOUT_BLOCK = 8192


@dataclass(frozen=True)
class FixelModels:
    """A fixel's solids and their FCL collision models (built once per fixel configuration)."""

    solids: FixelSolids
    full: collision.Model
    tip: collision.Model
    body: collision.Model
    corridor: collision.Model


@functools.lru_cache(maxsize=16)
def fixel_models(fixel: FixelConfig) -> FixelModels:
    """The fixel's solids and collision models (the whole fixel, its tip zone, its body, its approach
    corridor), cached per configuration: what the access checks test against the part."""
    s = fixel_solids(fixel)
    return FixelModels(solids=s, full=collision.bvh_model(s.full), tip=collision.bvh_model(s.tip),
                        body=collision.bvh_model(s.body), corridor=collision.bvh_model(s.corridor))


def _check_config(config: StudyConfig) -> None:
    if not isinstance(config, StudyConfig):
        raise TypeError(f"config must be a StudyConfig, got {type(config).__name__}")
    _resolved(config.fixel)
    for name in ("access.part_clearance", "access.fixel_clearance", "access.tool_length",
                 "access.contact_allowance"):
        if config.get(name) is None:
            raise ConfigError(f"{name} is unresolved: pass the configuration through "
                              "resolve_lengths(config, diagonal) first")


def _fmt(value: float, units: str) -> str:
    return f"{value:.3g} {units}"



def layout_pairs(layouts: np.ndarray) -> np.ndarray:
    """(P, 2) int64: the distinct candidate pairs (i < j) within (K, m) layouts, for ``pairs``."""
    layouts = np.asarray(layouts, dtype=np.int64)
    if layouts.ndim != 2 or layouts.shape[1] < 2 or len(layouts) == 0:
        return np.zeros((0, 2), dtype=np.int64)
    iu, ju = np.triu_indices(layouts.shape[1], 1)
    a, b = layouts[:, iu].ravel(), layouts[:, ju].ravel()
    pairs = np.stack([np.minimum(a, b), np.maximum(a, b)], axis=1)
    pairs = pairs[pairs[:, 0] != pairs[:, 1]]
    return np.unique(pairs, axis=0)
def _crosses_baseplate(mesh, points: np.ndarray, poses: np.ndarray, config: StudyConfig):
    """(n,) whether each fixel reaches past the baseplate, and by how far (length).

    The part rests on locators standing on the plate: the plate's top face lies ``access.plate_gap``
    (default: the fixel's length) beyond the part's lowest point on the baseplate side. Fixels standing on the plate
    (outward normal within ``access.standing_angle_deg`` of the side, contact on the part's lowest
    plane) are exempt.
    """
    ac = config.access
    allowance = float(ac.contact_allowance)
    side = np.array(config.baseplate_normal())
    lowest = float(np.max(np.asarray(mesh.vertices) @ side))
    gap = config.fixel.length if ac.plate_gap is None else ac.plate_gap
    plane = lowest + float(gap)
    axis = poses[:, :3, 2]
    standing = ((axis @ side) >= np.cos(np.radians(ac.standing_angle_deg))) & (points @ side >= lowest - allowance)
    local_side = np.einsum("kji,j->ki", poses[:, :3, :3], side)
    full = fixel_models(config.fixel).solids.full
    reach = points @ side + np.max(np.asarray(full.vertices) @ local_side.T, axis=0) - plane
    return (reach > allowance) & ~standing, reach


def with_baseplate(access: CandidateAccess, mesh: trimesh.Trimesh, config: StudyConfig) -> CandidateAccess:
    """The verdicts of ``access`` (checked without a baseplate) with the baseplate check added.

    The baseplate is the only check that depends on the set-up pose, so a study checks its
    candidates once and adds each pose's baseplate here: candidates that were OK and reach past
    the plate become ``CROSSES_BASEPLATE``; every other verdict and table is kept.
    """
    if not config.on_baseplate() or len(access.points) == 0:
        return access
    crosses, reach = _crosses_baseplate(mesh, np.asarray(access.points), np.asarray(access.transforms), config)
    hit = crosses & (np.asarray(access.status) == OK)
    if not hit.any():
        return access
    status = np.asarray(access.status, dtype=object).copy()
    reason = np.asarray(access.reason, dtype=object).copy()
    status[hit] = CROSSES_BASEPLATE
    reason[hit] = [f"fixel crosses the baseplate under the part by {_fmt(r, config.units)}" for r in reach[hit]]
    return dataclasses.replace(access, status=status, reason=reason)


#: a pin's side is vertical: it touches contacts whose inward normal is this close to horizontal (degrees)
_PIN_LEVEL_DEG = 5.0


def pin_reach(mesh: trimesh.Trimesh, points: np.ndarray, normals: np.ndarray, config: StudyConfig) -> np.ndarray:
    """(n,) whether a locating pin standing up from the baseplate touches each contact with its side.

    A bolt hole's wall is out of reach of a fixel standing along its normal (the fixel crosses the
    hole into its other wall), but a shop locates a part by such a hole with a pin through it from
    below. The pin, of radius ``fixel.tip_radius``, stands on the axis ``tip_radius`` behind the
    contact (against its inward normal), from the baseplate's top face (``access.plate_gap``
    below the part's lowest point, as :func:`with_baseplate` puts it) up to the contact's height
    plus its radius; it reaches the contact when its inward normal is horizontal (within
    ``_PIN_LEVEL_DEG``) and the pin, thinned by ``access.contact_allowance``, meets the part
    nowhere (FCL). A hole open only upwards, or narrower than the pin, is not reached.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        The part, closed.
    points, normals : (n, 3) float
        Contacts and their unit inward normals, part units.
    config : StudyConfig
        Resolved (:func:`~fixturekit.config.resolve_lengths`); its set-up's up (``setup.up``).

    Returns
    -------
    (n,) bool
    """
    _check_mesh(mesh)
    _check_config(config)
    points, normals, _ = check_contacts(points, normals, unit=True, allow_empty=True)
    up = -np.asarray(config.baseplate_normal(), dtype=float)
    level = np.abs(normals @ up) <= np.sin(np.radians(_PIN_LEVEL_DEG))
    out = np.zeros(len(points), dtype=bool)
    if not level.any():
        return out
    radius = float(config.fixel.tip_radius)
    allowance = float(config.access.contact_allowance)
    gap = config.fixel.length if config.access.plate_gap is None else config.access.plate_gap
    plate = float(np.min(np.asarray(mesh.vertices) @ up)) - float(gap)
    idx = np.flatnonzero(level)
    flat = normals[idx] - (normals[idx] @ up)[:, None] * up
    flat /= np.linalg.norm(flat, axis=1)[:, None]
    axis = points[idx] - radius * flat                            # the pin's axis at the contact's height
    top = points[idx] @ up + radius
    # one pin as long as the longest, each standing with its top at its contact's: below the
    # plate's top face it meets nothing of the part, which lies above it
    length = float(top.max() - plate)
    solid = trimesh.creation.cylinder(radius=max(radius - allowance, 0.5 * radius), height=length, sections=24)
    pin, part = collision.bvh_model(solid), collision.bvh_model(mesh)
    frame = np.eye(3)
    frame[:, 2] = up
    frame[:, 0] = np.cross(up, [1.0, 0.0, 0.0] if abs(up[0]) < 0.9 else [0.0, 1.0, 0.0])
    frame[:, 0] /= np.linalg.norm(frame[:, 0])
    frame[:, 1] = np.cross(up, frame[:, 0])
    poses = np.tile(np.eye(4), (len(idx), 1, 1))
    poses[:, :3, :3] = frame
    poses[:, :3, 3] = axis + (top - points[idx] @ up - 0.5 * length)[:, None] * up
    hit, _ = collision.collide_many(pin, poses, part)
    out[idx] = ~hit
    return out


def with_pins(access: CandidateAccess, pins: np.ndarray) -> CandidateAccess:
    """The verdicts of ``access`` with the candidates ``pins`` (indices) reached by a pin
    (:func:`pin_reach`): their status becomes OK. The fixel-fixel table keeps their fixels'
    poses along the normal."""
    pins = np.asarray(pins, dtype=np.int64)
    if len(pins) == 0:
        return access
    status = np.asarray(access.status).copy()
    reason = np.asarray(access.reason, dtype=object).copy()
    status[pins], reason[pins] = OK, ""
    status.flags.writeable = reason.flags.writeable = False
    return dataclasses.replace(access, status=status, reason=reason)


def check_candidates(mesh: trimesh.Trimesh, points: np.ndarray, normals: np.ndarray, config: StudyConfig,
                     *, keep_free_triangles: np.ndarray | None = None,
                     pairs: np.ndarray | None = None,
                     verdicts: CandidateVerdicts | None = None,
                     starmap: Callable | None = None) -> CandidateAccess:
    """Check a fixel on every candidate contact, once, and tabulate what layouts need.

    The per-candidate checks are :func:`candidate_verdicts`; this adds the tables that need every
    candidate at once: the fixel-fixel distances of pairs and the samples a tool can reach.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        The part: closed, outward winding (not modified).
    points : (n, 3) float
        Candidate contact points on the surface, part units.
    normals : (n, 3) float
        Unit INWARD normals at the candidates.
    config : StudyConfig
        Passed through :func:`~fixturekit.config.resolve_lengths` (no length is None); uses
        ``config.fixel``, ``config.access``, ``config.units`` and ``config.seed`` (samples).
    keep_free_triangles : (t,) int, optional
        Triangles of the faces kept free for machining; their tool corridor must stay clear.
    pairs : (P, 2) int, optional
        Only these candidate pairs get a fixel-fixel distance (:func:`layout_pairs` of the layouts
        to check): memory in proportion to P instead of n^2, for many given layouts. Default:
        every pair (the search combines any candidates).
    verdicts : CandidateVerdicts, optional
        :func:`candidate_verdicts` of these candidates, computed elsewhere (for example in pieces
        on other processes, :meth:`CandidateVerdicts.concat`): the per-candidate checks are not
        run again.
    starmap : callable, optional
        ``starmap(fn, arguments) -> [fn(*a) for a in arguments]``, where the fixel-fixel FCL
        distances run in pieces (:func:`fixel_pair_distances`; the study's workers); here by
        default. Every pair is measured alone, so the table does not depend on it.

    Returns
    -------
    CandidateAccess
        Statuses, reasons, clearances, and the pair and sample tables for :func:`check_layouts`.
    """
    _check_mesh(mesh)
    _check_config(config)
    # copies: the result keeps them read-only, and the caller's arrays must stay as they were
    points, normals, _ = check_contacts(points, normals, unit=True, allow_empty=True)
    points, normals = points.copy(), normals.copy()
    if verdicts is None:
        verdicts = candidate_verdicts(mesh, points, normals, config, keep_free_triangles=keep_free_triangles)
    elif len(verdicts) != len(points):
        raise ValueError(f"verdicts must hold {len(points)} candidates, got {len(verdicts)}")
    models = fixel_models(config.fixel)
    poses = fixel_transforms(points, normals) if len(points) else np.zeros((0, 4, 4))
    clearance = np.array(verdicts.clearance, dtype=float)
    pair, exact_below, pair_keys, pair_values = _pair_table(models, poses, clearance,
                                                            float(config.access.fixel_clearance), pairs,
                                                            config.fixel, starmap)
    s_pts, s_nrm, origins = _surface_samples(mesh, config)
    reachable = _pack(~np.asarray(mesh.ray.intersects_any(origins, s_nrm), dtype=bool))
    covered, blocked = np.array(verdicts.covered), np.array(verdicts.blocked)
    status_arr = np.array(list(verdicts.status), dtype=_STATUS_DTYPE)
    reason = np.array(verdicts.reason, dtype=object)
    for arr in (status_arr, reason, clearance, points, normals, poses, pair, reachable, covered, blocked,
                pair_keys, pair_values):
        if arr is not None:
            arr.flags.writeable = False
    counts = {code: int(np.sum(status_arr == code)) for code in STATUSES if np.any(status_arr == code)}
    logger.debug("checked %d candidates: %s", len(points), counts)
    return CandidateAccess(status=status_arr, reason=reason, clearance=clearance, points=points,
                           normals=normals, transforms=poses, pair_clearance=pair,
                           pair_exact_below=exact_below, reachable=reachable, covered=covered,
                           blocked=blocked, sample_points=s_pts, sample_normals=s_nrm, units=config.units,
                           pair_keys=pair_keys, pair_values=pair_values)


def candidate_verdicts(mesh: trimesh.Trimesh, points: np.ndarray, normals: np.ndarray, config: StudyConfig,
                       *, keep_free_triangles: np.ndarray | None = None) -> CandidateVerdicts:
    """The per-candidate checks: each candidate's status, reason, clearance and sample bit sets.

    Why one long function: its six numbered checks run in order on shared per-candidate arrays
    (poses, axes, the status and reason being decided, the clearance that step 4 computes); a
    candidate keeps the first failure, so the order is the logic. Every candidate is checked
    alone, so the verdicts of a set are those of its pieces, concatenated.

    Parameters
    ----------
    mesh, points, normals, config, keep_free_triangles
        As :func:`check_candidates`.

    Returns
    -------
    CandidateVerdicts
    """
    _check_mesh(mesh)
    _check_config(config)
    points, normals, _ = check_contacts(points, normals, unit=True, allow_empty=True)
    keep = np.zeros(0, dtype=np.int64)
    if keep_free_triangles is not None:
        keep = np.unique(np.asarray(keep_free_triangles).ravel())
        if keep.size and (not np.issubdtype(keep.dtype, np.integer) or keep.min() < 0
                          or keep.max() >= len(mesh.faces)):
            raise ValueError(f"keep_free_triangles must be triangle indices in [0, {len(mesh.faces)})")
        keep = keep.astype(np.int64)

    fx, ac, units = config.fixel, config.access, config.units
    models = fixel_models(fx)
    sol = models.solids
    n = len(points)
    allowance = float(ac.contact_allowance)
    part = collision.bvh_model(mesh)
    poses = fixel_transforms(points, normals) if n else np.zeros((0, 4, 4))
    axis = poses[:, :3, 2]

    status = np.full(n, OK, dtype=object)
    reason = np.full(n, "", dtype=object)

    def decide(mask: np.ndarray, code: str, texts) -> None:
        todo = mask & (status == OK)
        for i in np.flatnonzero(todo):
            status[i] = code
            reason[i] = texts(i)

    # 1. buried: the fixel's axis above the tip zone inside the part
    z_axis = np.linspace(sol.tip_height, sol.length, ac.inside_samples)
    axis_points = points[:, None, :] + axis[:, None, :] * z_axis[None, :, None]
    inside = mesh.contains(axis_points.reshape(-1, 3)).reshape(n, -1) if n else np.zeros((0, 1), bool)
    first_inside = _first_inside(mesh, points, axis, inside, z_axis)
    decide(inside.any(axis=1), COLLIDES,
           lambda i: f"fixel body hits the part {_fmt(first_inside[i], units)} from its tip "
                     "(its axis runs inside the material)")

    # 2. the tip zone, lifted off its contact, must not meet the part
    lift = np.eye(4)
    lift[2, 3] = allowance
    tip_hit, _ = collision.collide_many(models.tip, poses @ lift, part)
    # the surfaces of a small separate body inside the tip zone do not cross it: test its volume
    inscribed = float(np.cos(np.pi / fx.segments))
    profile, i_tip = fixel_profile(fx)
    tip_profile = profile[: i_tip + 1]
    tip_volume = _vertices_inside(mesh, poses @ lift, tip_profile[:, 1], tip_profile[:, 0], 0.0, sol.tip_height,
                                  inscribed)
    decide(tip_hit | tip_volume, COLLIDES,
           lambda i: f"fixel tip digs into the part beside its contact (lifted by {_fmt(allowance, units)})"
           if tip_hit[i] else "part material lies inside the fixel's tip (a body or feature its surfaces "
                              "do not cross)")

    # 3. approach corridor
    corridor_hit, corridor_pts = collision.collide_many(models.corridor, poses, part,
                                                        max_contacts=_CORRIDOR_CONTACTS)
    upper = profile[i_tip:]
    top = float(fx.length + fx.stroke)
    env_z = np.r_[upper[:, 1], top]
    env_r = np.maximum.accumulate(np.r_[upper[:, 0], upper[-1, 0]])
    corridor_volume = _vertices_inside(mesh, poses, env_z, env_r, sol.tip_height, top, inscribed)

    def corridor_text(i: int) -> str:
        if not corridor_hit[i]:
            return ("no straight approach: part material lies inside the fixel's corridor "
                    "(a body or feature its surfaces do not cross)")
        if len(corridor_pts[i]):
            z = float(np.min((corridor_pts[i] - points[i]) @ axis[i]))
            where = f"{_fmt(max(z, 0.0), units)} out"
        else:
            where = "on its way in"
        return f"no straight approach: the part blocks the fixel's corridor {where} (pocket, wall or overhang)"

    decide(corridor_hit | corridor_volume, NO_ACCESS, corridor_text)

    # 4. body clearance
    clearance, nearest = collision.distance_many(models.body, poses, part)
    clearance[inside.any(axis=1)] = 0.0  # surfaces apart, but the body is (partly) in the material
    # surfaces apart, but (part of) the part is inside the body
    clearance[_vertices_inside(mesh, poses, upper[:, 1], upper[:, 0], sol.tip_height, sol.length, inscribed)] = 0.0
    z_near = np.einsum("ij,ij->i", nearest[:, 0] - points, axis) if n else np.zeros(0)
    decide(clearance < ac.part_clearance, COLLIDES,
           lambda i: (f"fixel body hits the part {_fmt(z_near[i], units)} from its tip" if clearance[i] == 0
                      else f"fixel body passes {_fmt(clearance[i], units)} from the part "
                           f"{_fmt(z_near[i], units)} from its tip (clearance {_fmt(ac.part_clearance, units)})"))

    # 5. baseplate
    if config.on_baseplate() and n:
        crosses, reach = _crosses_baseplate(mesh, points, poses, config)
        decide(crosses, CROSSES_BASEPLATE,
               lambda i: f"fixel crosses the baseplate under the part by {_fmt(reach[i], units)}")

    # 6. tool corridors of the faces kept free
    if keep.size and n:
        corridor_mesh = tool_corridor(mesh, keep, float(ac.tool_length), allowance)
        tool_hit, _ = collision.collide_many(models.full, poses, collision.bvh_model(corridor_mesh))
        # a fixel meeting no prism surface is inside one prism or outside all: test one point
        mid = points + axis * (0.5 * sol.length)
        tool_hit |= _points_in_prisms(mid, mesh, keep, allowance, float(ac.tool_length))
        decide(tool_hit, BLOCKS_MACHINING,
               lambda i: "fixel stands in the tool corridor of a face kept free for machining "
                         f"(tool length {_fmt(ac.tool_length, units)})")

    s_pts, s_nrm, origins = _surface_samples(mesh, config)
    covered = _covered_bits(s_pts, points, sol.max_radius)
    blocked = _rays_meet_cylinders(origins, s_nrm, poses, sol.max_radius, sol.length)
    return CandidateVerdicts(status=status, reason=reason, clearance=clearance, covered=covered, blocked=blocked)


def _check_mesh(mesh) -> None:
    if not isinstance(mesh, trimesh.Trimesh):
        raise TypeError(f"mesh must be a trimesh.Trimesh, got {type(mesh).__name__}")
    if len(mesh.faces) == 0:
        raise ValueError("mesh must have at least one triangle")


def _first_inside(mesh: trimesh.Trimesh, points: np.ndarray, axis: np.ndarray, inside: np.ndarray,
                  z_axis: np.ndarray, rounds: int = 12) -> np.ndarray:
    """(n,) height along each axis where it first enters the part: the sampled bracket, bisected."""
    n = len(points)
    first = np.argmax(inside, axis=1) if n else np.zeros(0, np.intp)
    hi = z_axis[first]
    lo = np.where(first > 0, z_axis[np.maximum(first - 1, 0)], hi)
    todo = np.flatnonzero(inside.any(axis=1) & (first > 0)) if n else np.zeros(0, np.intp)
    for _ in range(rounds if todo.size else 0):
        mid = 0.5 * (lo[todo] + hi[todo])
        now_inside = mesh.contains(points[todo] + axis[todo] * mid[:, None])
        hi[todo] = np.where(now_inside, mid, hi[todo])
        lo[todo] = np.where(now_inside, lo[todo], mid)
    return hi


def _pair_table(models: FixelModels, poses: np.ndarray, clearance: np.ndarray, fixel_clearance: float,
                pairs: np.ndarray | None, fixel: FixelConfig, starmap: Callable | None):
    """Dense (n, n) distances (``pairs`` None), or the sorted keys and distances of ``pairs``."""
    n = len(poses)
    threshold = max(fixel_clearance, float(clearance.max()) if n else 0.0)
    if pairs is not None:
        pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
        if pairs.size and (pairs.min() < 0 or pairs.max() >= n):
            raise ValueError(f"pairs must hold candidate indices in [0, {n})")
        i, j = np.minimum(pairs[:, 0], pairs[:, 1]), np.maximum(pairs[:, 0], pairs[:, 1])
        keys, first = np.unique(i * n + j, return_index=True)
        i, j = i[first], j[first]
        return None, threshold, keys, _pair_distances(models, poses, i, j, threshold, fixel, starmap)
    pair = np.zeros((n, n))
    if n < 2:
        return pair, threshold, None, None
    i, j = np.triu_indices(n, 1)
    d = _pair_distances(models, poses, i, j, threshold, fixel, starmap)
    pair[i, j] = d
    pair[j, i] = d
    return pair, threshold, None, None


def fixel_pair_distances(fixel: FixelConfig, poses: np.ndarray, pairs: np.ndarray) -> np.ndarray:
    """(P,) FCL distances between the fixels at ``poses`` (n, 4, 4) of candidate ``pairs`` (P, 2):
    a piece of the pair table, for another process (its models are built there, once)."""
    return collision.distance_pairs(fixel_models(fixel).full, poses, pairs)


def _pair_distances(models: FixelModels, poses: np.ndarray, i: np.ndarray, j: np.ndarray,
                    threshold: float, fixel: FixelConfig, starmap: Callable | None) -> np.ndarray:
    """(P,) fixel-fixel distances of pairs (i, j): FCL where the capsule bound is below ``threshold``."""
    if len(i) == 0:
        return np.zeros(0)
    base = poses[:, :3, 3]
    top = base + poses[:, :3, 2] * models.solids.length
    # broad phase: each fixel lies in the capsule of its axis segment and largest radius
    bound = np.maximum(_segment_distances(base[i], top[i], base[j], top[j]) - 2 * models.solids.max_radius, 0.0)
    near = bound < threshold
    d = bound.copy()
    near_pairs = np.stack([i[near], j[near]], axis=1)
    if starmap is None or len(near_pairs) < 2 * _PAIR_PIECE:
        d[near] = collision.distance_pairs(models.full, poses, near_pairs)
    else:
        pieces = np.array_split(near_pairs, len(near_pairs) // _PAIR_PIECE)
        d[near] = np.concatenate(starmap(fixel_pair_distances, [(fixel, poses, piece) for piece in pieces]))
    logger.debug("pair table: %d of %d pairs needed FCL", int(near.sum()), len(i))
    return d


def _surface_samples(mesh: trimesh.Trimesh, config: StudyConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The accessibility samples: points (S, 3), outward normals (S, 3), and their rays' origins
    (``contact_allowance`` off the surface); seeded, so every process draws the same ones."""
    s_pts, face = trimesh.sample.sample_surface(mesh, config.access.accessibility_samples, seed=config.seed)
    s_pts = np.asarray(s_pts, dtype=np.float64)
    s_nrm = np.asarray(mesh.face_normals, dtype=np.float64)[face]
    origins = s_pts + config.access.contact_allowance * s_nrm
    for arr in (s_pts, s_nrm):
        arr.flags.writeable = False
    return s_pts, s_nrm, origins


def check_layouts(access: CandidateAccess, layouts: np.ndarray, config: StudyConfig) -> LayoutAccess:
    """Verdicts for many layouts from the per-candidate tables (numpy only, no geometry).

    Parameters
    ----------
    access : CandidateAccess
        From :func:`check_candidates` on the same candidates.
    layouts : (K, m) int
        Candidate indices of each layout's contacts.
    config : StudyConfig
        Resolved; ``access.fixel_clearance`` is the least fixel-fixel distance.

    Returns
    -------
    LayoutAccess
        A layout with a rejected candidate takes that candidate's status and reason (the first
        in :data:`~fixturekit.status.STATUSES` order, then by contact position); otherwise it is
        ``TOO_CLOSE`` when its closest pair of fixels is nearer than ``fixel_clearance``.
    """
    if not isinstance(access, CandidateAccess):
        raise TypeError(f"access must be a CandidateAccess, got {type(access).__name__}")
    _check_config(config)
    layouts = np.asarray(layouts)
    if layouts.ndim != 2 or layouts.shape[1] < 1:
        raise ValueError(f"layouts must have shape (K, m) with m >= 1, got {layouts.shape}")
    if layouts.size and not np.issubdtype(layouts.dtype, np.integer):
        raise ValueError(f"layouts must hold integer candidate indices, got dtype {layouts.dtype}")
    n = len(access)
    if layouts.size and (layouts.min() < 0 or layouts.max() >= n):
        raise ValueError(f"layouts must hold candidate indices in [0, {n})")
    layouts = layouts.astype(np.intp, copy=False)
    k_count, m = layouts.shape
    if k_count == 0:
        empty = np.zeros(0)
        return LayoutAccess(status=np.zeros(0, _STATUS_DTYPE), reason=np.zeros(0, object),
                            min_clearance=empty, fixel_clearance=empty.copy(), accessibility=empty.copy())
    units = access.units
    rows = np.arange(k_count)

    # rejected candidates, first in STATUSES order
    order = {code: i for i, code in enumerate(STATUSES)}
    rank = np.array([order[s] if s != OK else len(STATUSES) for s in access.status], dtype=np.intp)
    cand_rank = rank[layouts]
    worst_pos = np.argmin(cand_rank, axis=1)
    worst = layouts[rows, worst_pos]
    failed = cand_rank[rows, worst_pos] < len(STATUSES)
    prefixed = np.array([f"candidate {i}: {r}" for i, r in enumerate(access.reason)] + [""], dtype=object)

    # closest pair
    if m > 1:
        iu, ju = np.triu_indices(m, 1)
        a, b = layouts[:, iu], layouts[:, ju]
        d = access.pair_distance(a, b)
        closest = np.argmin(d, axis=1)
        pair_min = d[rows, closest]
        pa, pb = a[rows, closest], b[rows, closest]
    else:
        pair_min = np.full(k_count, np.inf)
        pa = pb = np.zeros(k_count, np.intp)
    too_close = ~failed & (pair_min < config.access.fixel_clearance)

    status = np.where(failed, access.status[worst], OK).astype(_STATUS_DTYPE)
    status[too_close] = TOO_CLOSE
    reason = np.full(k_count, "", dtype=object)
    reason[failed] = prefixed[worst[failed]]
    if too_close.any():
        keys, inverse = np.unique(np.stack([pa[too_close], pb[too_close]], axis=1), axis=0, return_inverse=True)
        texts = np.array([f"fixels on candidates {p} and {q} are {_fmt(float(access.pair_distance(p, q)), units)} apart, "
                          f"less than the clearance {_fmt(config.access.fixel_clearance, units)}"
                          for p, q in keys], dtype=object)
        reason[too_close] = texts[inverse.ravel()]

    part_min = access.clearance[layouts].min(axis=1)
    min_clearance = np.minimum(part_min, pair_min)
    accessibility = _accessibility(access, layouts)
    return LayoutAccess(status=status, reason=reason, min_clearance=min_clearance, fixel_clearance=pair_min,
                        accessibility=accessibility)


def _accessibility(access: CandidateAccess, layouts: np.ndarray) -> np.ndarray:
    out = np.empty(len(layouts))
    reach = access.reachable
    for start in range(0, len(layouts), _LAYOUT_BLOCK):
        block = layouts[start:start + _LAYOUT_BLOCK]
        covered = np.bitwise_or.reduce(access.covered[block], axis=1)
        blocked = np.bitwise_or.reduce(access.blocked[block], axis=1)
        outside = reach & ~covered
        total = np.bitwise_count(outside).sum(axis=1, dtype=np.int64)
        free = np.bitwise_count(outside & ~blocked).sum(axis=1, dtype=np.int64)
        with np.errstate(divide="ignore", invalid="ignore"):
            out[start:start + _LAYOUT_BLOCK] = np.where(total > 0, free / np.maximum(total, 1), np.nan)
    return out
