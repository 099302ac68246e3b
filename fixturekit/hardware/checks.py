"""Checks of a realised fixture: element bodies against the part, the plate and each other, and loading.

Both checks take the part in plate coordinates (mm) and a
:class:`~fixturekit.hardware.realise.Realisation`, and return a status with reasons in words; a
collision or a blocked loading path is data, not an exception.

The loading check is exact, not sampled: the part is lowered along -z from ``loading_lift``
above its seat with the clamps open (clamp elements absent). The part ``t`` above its seat meets
an element ``E`` exactly when the part at its seat meets ``E`` moved down by ``t``; every
element is a union of convex pieces, and a convex piece translated along a segment sweeps out the
convex hull of its two end positions. So one static test per piece (FCL surfaces plus an inside
test) decides the whole path, with no step size that could jump over a thin feature (FCL's
continuous collision would do the same for a translation, at more cost and with its own
tolerance). The height at which the part first meets a blocking element is then found by
bisection on the swept length. A side locator in the way of the straight descent (a stop on a
face sloping up, which a tilted head pushes down onto) is tried on the path a setup sheet's "push
against" gives: the part lowered ``s`` back from it along its push, then slid onto it (both sweeps
exact; each locator with its own slide, as the datums' directions are apart).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from ..access import collision, solids
from ..config import HardwareConfig
from .bodies import PartModel, part_model, piece_hits_part, plate_solid
from .realise import Realisation

__all__ = ["BLOCKED", "COLLIDES", "OK", "BuildCheck", "LoadingCheck", "check_realised", "loading_check"]

OK = "OK"
#: an element's body meets the part, the plate or another element
COLLIDES = "COLLIDES"
#: an element is in the way of the part as it is lowered onto its locators
BLOCKED = "BLOCKED"

#: bisection steps for the height at which the part first meets a blocking element (2^-20 of the lift)
_BISECT_STEPS = 20
#: an element's base is raised this much (mm) off the plate when tested against it (at least)
_STANDING = 1e-6
#: how far back from a side locator (mm) the part may be lowered before it is slid onto it
_SLIDES = (2.0, 4.0, 8.0, 16.0, 32.0)


@dataclass(frozen=True)
class BuildCheck:
    """The realised elements' bodies checked against the part, the plate and each other.

    Attributes
    ----------
    status : str
        ``OK``, ``COLLIDES`` or, for a realisation that is not buildable, its status.
    reason : str
        "" or the reasons joined by "; ".
    contact_status : (m,) object
        Per contact: ``OK`` or ``COLLIDES`` ("" where the contact has no element).
    contact_reason : (m,) object
    part_clearance : (m,) float
        Least distance from each element (backed off its contact by ``backoff``) to the part, mm;
        0 where they meet, NaN where there is no element.
    """

    status: str
    reason: str
    contact_status: np.ndarray
    contact_reason: np.ndarray
    part_clearance: np.ndarray


@dataclass(frozen=True)
class LoadingCheck:
    """Whether the part can be lowered onto its locators along -z with the clamps open (beside a side
    locator, then slid onto it, where the straight descent meets it).

    Attributes
    ----------
    status : str
        ``OK`` or ``BLOCKED``.
    reason : str
        "" or one sentence per blocking element ("element FK-SL-25-40 in C2 (contact 3) blocks
        loading: the part meets it 23.0 mm above its seat").
    blocking : (k,) int
        The contacts whose elements block the path.
    blocked_at : (k,) float
        How far above its seat the part first meets each of them, mm.
    lift : float
        The height the part is lowered from, mm.
    slide : (m,) float
        Per contact: how far back from a side locator the part is lowered before it is slid onto
        it along the locator's push, mm (0 where it goes straight down).
    """

    status: str
    reason: str
    blocking: np.ndarray
    blocked_at: np.ndarray
    lift: float
    slide: np.ndarray | None = None


def _config(config: HardwareConfig | None) -> HardwareConfig:
    if config is None:
        return HardwareConfig()
    if not isinstance(config, HardwareConfig):
        raise TypeError(f"config must be a HardwareConfig (StudyConfig.hardware), got {type(config).__name__}")
    return config


def _check_inputs(part_mesh, realisation) -> PartModel:
    if not isinstance(realisation, Realisation):
        raise TypeError(f"realisation must be a Realisation, got {type(realisation).__name__}")
    return part_model(part_mesh)


def _where(realisation: Realisation, i: int) -> str:
    return f"element {realisation.element[i]} in {realisation.labels[i]} (contact {i})"


def check_realised(part_mesh: trimesh.Trimesh, realisation: Realisation,
                   config: HardwareConfig | None = None) -> BuildCheck:
    """Test every element's body against the part, the plate and the other elements (FCL).

    Parameters
    ----------
    part_mesh : trimesh.Trimesh
        The part in plate coordinates (closed mesh, mm).
    realisation : Realisation
    config : HardwareConfig, optional
        ``backoff`` (each element backed off its contact, so a tip that touches is no collision)
        and ``element_clearance`` (least distance between two elements).

    Returns
    -------
    BuildCheck
    """
    cfg = _config(config)
    part = _check_inputs(part_mesh, realisation)
    m = len(realisation)
    status = np.full(m, "", dtype=object)
    reason = np.full(m, "", dtype=object)
    clearance = np.full(m, np.nan)
    placed = [i for i in range(m) if realisation.element[i]]
    plate = collision.bvh_model(plate_solid(realisation.catalog.plate))
    lift = np.eye(4)
    # elements stand on the plate's top face: standing on it is not a collision
    lift[2, 3] = max(cfg.backoff, _STANDING)
    models = {}
    for i in placed:
        pieces = realisation.pieces(i, backoff=cfg.backoff)
        body = trimesh.util.concatenate(list(pieces))
        models[i] = collision.bvh_model(body)
        clearance[i] = 0.0 if piece_hits_part(pieces, part) else \
            float(collision.distance_many(models[i], np.eye(4)[None], part.model)[0][0])
        problems = []
        if clearance[i] == 0.0:
            problems.append("its body meets the part away from its contact")
        seated = collision.bvh_model(trimesh.util.concatenate(list(realisation.pieces(i))))
        if collision.collide_many(seated, lift[None], plate)[0][0]:
            problems.append("it cuts into the plate")
        status[i] = COLLIDES if problems else OK
        reason[i] = f"{_where(realisation, i)}: {' and '.join(problems)}" if problems else ""
    for a, i in enumerate(placed):
        for j in placed[a + 1:]:
            d = float(collision.distance_many(models[i], np.eye(4)[None], models[j])[0][0])
            if d < cfg.element_clearance:
                status[i] = status[j] = COLLIDES
                text = (f"{_where(realisation, i)} and {_where(realisation, j)} are {d:.1f} mm apart "
                        f"(less than {cfg.element_clearance:g} mm)")
                reason[j] = f"{reason[j]}; {text}" if reason[j] else text
    below = float(part.mesh.bounds[0, 2])
    texts = [r for r in reason if r]
    if below < -cfg.backoff:
        texts.append(f"the part goes {-below:.1f} mm into the plate")
    if not realisation.buildable:
        overall, texts = realisation.status, [realisation.reason, *texts]
    else:
        overall = COLLIDES if texts else OK
    for arr in (status, reason, clearance):
        arr.flags.writeable = False
    return BuildCheck(status=overall, reason="; ".join(texts), contact_status=status, contact_reason=reason,
                      part_clearance=clearance)


def _swept_down(pieces: tuple[trimesh.Trimesh, ...], t0: float, t1: float) -> tuple[trimesh.Trimesh, ...]:
    """Each convex piece moved down from ``t0`` to ``t1`` (mm): the hull of its two end positions."""
    return _swept(pieces, np.array([0.0, 0.0, -t0]), np.array([0.0, 0.0, -t1]))


def _swept(pieces: tuple[trimesh.Trimesh, ...], a: np.ndarray, b: np.ndarray) -> tuple[trimesh.Trimesh, ...]:
    """Each convex piece moved from ``a`` to ``b`` (3,) mm: the hull of its two end positions."""
    out = []
    for p in pieces:
        ends = np.vstack([p.vertices + a, p.vertices + b])
        out.append(solids.to_trimesh(solids.convex_hull(ends)))
    return tuple(out)


def _slide(pieces, part: PartModel, realisation: Realisation, i: int, lift: float, under: list) -> float:
    """The least of :data:`_SLIDES` (mm) such that the part, lowered that far back from side locator
    ``i`` along its push and then slid onto it, meets neither it nor the up locators' pieces
    ``under`` (which it is lowered onto and slides over); 0 where none does. (The part offset by o
    meets an element exactly when the part in place meets the element moved by -o.)"""
    a = np.radians(realisation.angle[i])
    back = -np.array([np.cos(a), np.sin(a), 0.0])
    down = np.array([0.0, 0.0, -lift])
    for s in _SLIDES:
        if not any(piece_hits_part(_swept(p, s * back, s * back + down), part)
                   or piece_hits_part(_swept(p, s * back, np.zeros(3)), part) for p in [pieces, *under]):
            return s
    return 0.0


def loading_check(part_mesh: trimesh.Trimesh, realisation: Realisation,
                  config: HardwareConfig | None = None) -> LoadingCheck:
    """Can the part be lowered onto its locators along -z, the clamps open, without meeting an element?

    A side locator that the straight descent meets is tried with the part lowered up to 32 mm back
    from it along its push and then slid onto it (``slide``).

    Parameters
    ----------
    part_mesh : trimesh.Trimesh
        The part at its seat, plate coordinates (closed mesh, mm).
    realisation : Realisation
        Its locators are tested (backed off their contacts by ``backoff``, so the part may slide
        past a side locator's tip); its clamps are open, that is absent.
    config : HardwareConfig, optional
        ``loading_lift`` (None: the part's height plus the tallest element's top), ``backoff``.

    Returns
    -------
    LoadingCheck
    """
    cfg = _config(config)
    part = _check_inputs(part_mesh, realisation)
    locators = [i for i in range(len(realisation)) if realisation.element[i] and realisation.roles[i] == "locator"]
    pieces = {i: realisation.pieces(i, backoff=cfg.backoff) for i in locators}
    if cfg.loading_lift is not None:
        lift = float(cfg.loading_lift)
    else:
        tops = [max(float(p.bounds[1, 2]) for p in ps) for ps in pieces.values()] or [0.0]
        lo, hi = part.mesh.bounds
        lift = float(hi[2] - lo[2]) + max(max(tops), 0.0)
    blocking, heights, texts = [], [], []
    slide = np.zeros(len(realisation))
    for i in locators:
        if not piece_hits_part(_swept_down(pieces[i], 0.0, lift), part):
            continue
        if realisation.catalog.element(realisation.element[i]).direction == "side":
            under = [pieces[j] for j in locators if realisation.catalog.element(realisation.element[j]).direction == "up"]
            slide[i] = _slide(pieces[i], part, realisation, i, lift, under)
            if slide[i] > 0:
                continue
        # the largest t at which lowering still meets the element: the sweep over [t, lift] hits
        low, high = 0.0, lift
        for _ in range(_BISECT_STEPS):
            mid = 0.5 * (low + high)
            if piece_hits_part(_swept_down(pieces[i], mid, lift), part):
                low = mid
            else:
                high = mid
        blocking.append(i)
        heights.append(low)
        texts.append(f"{_where(realisation, i)} blocks loading: the part meets it {low:.1f} mm above its seat "
                     "as it is lowered")
    slide.flags.writeable = False
    return LoadingCheck(status=BLOCKED if blocking else OK, reason="; ".join(texts),
                        blocking=np.array(blocking, dtype=np.int64), blocked_at=np.array(heights), lift=lift,
                        slide=slide)
