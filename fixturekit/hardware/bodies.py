"""Element and baseplate solids in plate coordinates, and the part-against-body tests on them.

Every element is a union of *convex pieces* (a post standing in its hole, an arm carrying the
contact away from the post, a plunger, a tip): each a primitive (sphere, cylinder or box, with a
rigid pose: :func:`element_primitives`, what a CAD tool builds exactly), faceted with
:mod:`fixturekit.access.solids` (manifold3d) and placed in plate coordinates (mm; a hole at the origin, z = 0 on the plate's top
face, +z up). Convex pieces keep the tests exact and cheap: a convex piece lies inside another
body when the other's surface does not cross it and one of its points is inside, and a convex
piece translated along a segment sweeps out the convex hull of its two end positions (the loading
check, :mod:`fixturekit.hardware.checks`).

Shapes (``D`` the body diameter, ``r`` the tip radius, ``t`` the arm thickness, ``w`` its width):

- ``up`` (rest button, pin, support): a post of diameter D from the plate up to the tip, a tip
  of radius r whose top is the contact (a sphere, or a flat pad r high); with a reach, the post
  stops t below the tip and an arm of w x t runs out to the tip;
- ``down`` (clamp): a pad of radius r standing on the contact (r high), an arm of w x t above it
  back to the hole, and a post of diameter D from the plate up to the arm's top; with a lift, the
  arm is that far higher and a spindle (of diameter min(r, w / 2)) joins it to the pad;
- ``side``: a post of diameter D from the plate to ``max(D / 2, r)`` above the contact height, a
  horizontal plunger from the post's axis to the tip, whose far end is the contact; a tilting
  head (``Element.tilt``, set to ``tilt`` degrees above horizontal) has its pivot on the post's
  axis ``reach tan(tilt)`` below the contact, the post rising ``max(D / 2, r)`` above the pivot,
  and its plunger and pad along the push direction ``cos(tilt) u + sin(tilt) z`` from the pivot
  to the contact;
- a pin (``Element.pin``, a side locator): the pin, a cylinder of radius r whose side is the
  contact, standing on its axis r behind the contact (against the contact's inward normal: it
  pushes along the normal, not from its hole) from the arm's top up to r above the contact; an
  arm of w x t on the plate from the hole to the pin, and the holder's base of diameter D, t high,
  in the hole.

A swivel pad (``Element.swivel``) is a flat pad turned onto the face: its axis lies along the
contact's inward normal, and a side element's plunger stops r short of the contact (the pad's
height), so that its rim clears a face the push meets at an angle.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
import trimesh

from ..access import collision, solids
from .catalog import Element, Plate

__all__ = ["PartModel", "Primitive", "element_pieces", "element_primitives", "element_solid", "part_model",
           "piece_hits_part", "plate_solid", "push_direction"]

#: facets around a round piece (the model's resolution; the tests are exact for the facets)
_SEGMENTS = 32
#: a piece thinner than this (mm) is left out: it has no volume to meet anything with
_THINNEST = 1e-6


def push_direction(element: Element, angle_deg: float, tilt_deg: float = 0.0, normal=None) -> np.ndarray:
    """(3,) unit vector along which the element pushes on the part.

    ``up`` is +z, ``down`` is -z, ``side`` the horizontal direction ``angle_deg`` from +x (from
    the hole's centre towards the contact), raised ``tilt_deg`` above horizontal for a tilting
    head (negative: pushing down); a pin pushes along ``normal`` (the contact's inward normal)
    made horizontal, where given.
    """
    if element.pin and normal is not None and np.hypot(normal[0], normal[1]) > 0:
        n = np.array([normal[0], normal[1], 0.0], dtype=float)
        return n / np.linalg.norm(n)
    if element.direction == "up":
        return np.array([0.0, 0.0, 1.0])
    if element.direction == "down":
        return np.array([0.0, 0.0, -1.0])
    a = np.radians(angle_deg)
    if tilt_deg == 0:
        return np.array([np.cos(a), np.sin(a), 0.0])
    t = np.radians(tilt_deg)
    return np.array([np.cos(t) * np.cos(a), np.cos(t) * np.sin(a), np.sin(t)])


def _frame(z_axis: np.ndarray, origin: np.ndarray) -> np.ndarray:
    """A rigid (4, 4) transform taking +z to ``z_axis`` and the origin to ``origin``."""
    z = z_axis / np.linalg.norm(z_axis)
    helper = np.eye(3)[np.argmin(np.abs(z))]
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    out = np.eye(4)
    out[:3, 0], out[:3, 1], out[:3, 2], out[:3, 3] = x, np.cross(z, x), z, origin
    return out


@dataclass(frozen=True, eq=False)
class Primitive:
    """One convex piece as a primitive solid in its own frame, and its pose in plate coordinates.

    Attributes
    ----------
    kind : str
        "sphere" (centred on the origin), "cylinder" (axis +z from z = 0, centred on the axis) or
        "box" (a corner at the origin, along +x, +y, +z).
    size : tuple of float
        mm: ``(radius,)``, ``(radius, height)`` or ``(x, y, z)`` edge lengths.
    pose : (4, 4) float
        Rigid: the primitive's frame -> plate coordinates.
    """

    kind: str
    size: tuple[float, ...]
    pose: np.ndarray


def _translation(offset) -> np.ndarray:
    out = np.eye(4)
    out[:3, 3] = offset
    return out


def _rotation_z(degrees: float) -> np.ndarray:
    """(4, 4) rotation about +z; exact at multiples of 90 degrees (as manifold's own rotate)."""
    quarter = degrees / 90.0
    if quarter == round(quarter):
        c, s = ((1.0, 0.0), (0.0, 1.0), (-1.0, 0.0), (0.0, -1.0))[round(quarter) % 4]
    else:
        a = np.radians(degrees)
        c, s = float(np.cos(a)), float(np.sin(a))
    out = np.eye(4)
    out[:2, :2] = [[c, -s], [s, c]]
    return out


def _cylinder(radius: float, z0: float, z1: float, xy: np.ndarray) -> Primitive | None:
    if z1 - z0 <= _THINNEST:
        return None
    return Primitive("cylinder", (radius, z1 - z0), _translation((xy[0], xy[1], z0)))


def _bar(start: np.ndarray, end: np.ndarray, width: float, z0: float, z1: float) -> Primitive | None:
    """A horizontal box from ``start`` to ``end`` (x, y), ``width`` wide, between z0 and z1."""
    v = end - start
    length = float(np.hypot(*v))
    if length <= _THINNEST or z1 - z0 <= _THINNEST:
        return None
    pose = (_translation((start[0], start[1], 0.0)) @ _rotation_z(float(np.degrees(np.arctan2(v[1], v[0]))))
            @ _translation((0.0, -width / 2, z0)))
    return Primitive("box", (length, width, z1 - z0), pose)


def _tip(element: Element, contact: np.ndarray, push: np.ndarray, normal=None) -> Primitive:
    """The tip whose extreme point along ``push`` is the contact (a sphere: along ``normal``, the
    contact's inward normal, where given: a ball touches a face where the face's normal runs
    through its centre, whichever way the element pushes; a swivel pad: turned onto the face, its
    axis along ``normal``)."""
    r = element.tip_radius
    if element.tip == "sphere":
        return Primitive("sphere", (r,), _translation(contact - r * (push if normal is None else np.asarray(normal))))
    axis = push if normal is None or element.swivel <= 0 else np.asarray(normal, dtype=float)
    return Primitive("cylinder", (r, r), _frame(axis, contact - r * axis))  # a pad r high, r wide


@functools.lru_cache(maxsize=4096)
def _primitives_cached(element: Element, hx: float, hy: float, height: float, reach: float,
                       angle_deg: float, normal: tuple[float, float, float] | None = None,
                       lift: float = 0.0, tilt: float = 0.0) -> tuple[Primitive, ...]:
    hole = np.array([hx, hy])
    a = np.radians(angle_deg)
    u = np.array([np.cos(a), np.sin(a)])
    contact_xy = hole + reach * u
    contact = np.array([*contact_xy, height])
    push = push_direction(element, angle_deg, tilt, normal)
    D, r = element.diameter, element.tip_radius
    w, t = element.arm_width, element.arm_thickness
    if element.pin:
        axis_xy = contact_xy - r * push[:2]
        out: list[Primitive | None] = [_cylinder(r, t, height + r, axis_xy), _bar(hole, axis_xy, w, 0.0, t),
                                       _cylinder(D / 2, 0.0, t, hole)]
        pieces = tuple(p for p in out if p is not None)
        for p in pieces:
            p.pose.flags.writeable = False
        return pieces
    out = [_tip(element, contact, push, normal)]
    if element.direction == "up":
        base = height - r
        if reach > 0:
            arm_low = max(base - t, 0.0)
            out += [_bar(hole, contact_xy, w, arm_low, base), _cylinder(D / 2, 0.0, arm_low, hole)]
        else:
            out.append(_cylinder(D / 2, 0.0, base, hole))
    elif element.direction == "down":
        top = height + r
        if lift > 0:                       # the pad on a spindle hanging ``lift`` below the arm
            out.append(_cylinder(min(r, w / 2) / 2, top, top + lift, contact_xy))
            top += lift
        out += [_bar(hole, contact_xy, w, top, top + t) if reach > 0 else None,
                _cylinder(D / 2, 0.0, top + t, hole)]
    else:
        # the head's pivot on the post's axis: at the contact's height, or below it for a tilted push
        pivot = height - reach * np.tan(np.radians(tilt)) if tilt else height
        out.append(_cylinder(D / 2, 0.0, pivot + max(D / 2, r), hole))
        # a ball, or a swivel pad (turned onto the face), sits r beyond the plunger's end
        length = reach / np.cos(np.radians(tilt)) if tilt else reach
        end = length - (r if element.tip == "sphere" or element.swivel > 0 else 0.0)
        plunger_r = 0.6 * r if element.tip == "sphere" else r
        if end > _THINNEST:
            out.append(Primitive("cylinder", (plunger_r, end), _frame(push, np.array([hx, hy, pivot]))))
    pieces = tuple(p for p in out if p is not None)
    for p in pieces:
        p.pose.flags.writeable = False
    return pieces


def _key(normal) -> tuple[float, float, float] | None:
    if normal is None:
        return None
    n = np.asarray(normal, dtype=float)
    n = n / np.linalg.norm(n)
    return (float(n[0]), float(n[1]), float(n[2]))


def element_primitives(element: Element, hole_xy: np.ndarray, height: float, reach: float,
                       angle_deg: float, *, normal=None, lift: float = 0.0, tilt: float = 0.0) -> tuple[Primitive, ...]:
    """The element's convex pieces as primitive solids placed in plate coordinates (the tip first).

    Arguments as :func:`element_pieces`, whose meshes are these primitives faceted: a CAD tool
    builds the exact solids from them (sphere, cylinder, box and a rigid pose each).
    """
    return _primitives_cached(element, float(hole_xy[0]), float(hole_xy[1]), float(height), float(reach),
                              float(angle_deg), _key(normal), float(lift), float(tilt))


def _mesh(piece: Primitive) -> trimesh.Trimesh:
    if piece.kind == "sphere":
        solid = solids.sphere(piece.size[0], segments=_SEGMENTS)
    elif piece.kind == "cylinder":
        solid = solids.cylinder(piece.size[1], piece.size[0], segments=_SEGMENTS)
    else:
        solid = solids.box(piece.size)
    mesh = solids.to_trimesh(solids.transform(solid, piece.pose))
    mesh.vertices.flags.writeable = False
    mesh.faces.flags.writeable = False
    return mesh


@functools.lru_cache(maxsize=4096)
def _pieces_cached(element: Element, hx: float, hy: float, height: float, reach: float,
                   angle_deg: float, normal=None, lift: float = 0.0, tilt: float = 0.0) -> tuple[trimesh.Trimesh, ...]:
    return tuple(_mesh(p) for p in _primitives_cached(element, hx, hy, height, reach, angle_deg, normal, lift,
                                                      tilt))


def element_pieces(element: Element, hole_xy: np.ndarray, height: float, reach: float, angle_deg: float,
                   *, backoff: float = 0.0, normal=None, lift: float = 0.0,
                   tilt: float = 0.0) -> tuple[trimesh.Trimesh, ...]:
    """The element's convex pieces, placed in plate coordinates.

    Parameters
    ----------
    element : Element
    hole_xy : (2,) float
        Centre of its hole, mm.
    height : float
        The contact's height above the plate's top face (the element's setting), mm.
    reach : float
        The contact's horizontal distance from the hole's centre, mm.
    angle_deg : float
        Direction from the hole's centre to the contact, degrees from +x (a side element pushes
        along it).
    backoff : float
        Move the element this far against its push direction (mm): the collision checks' way of
        letting a tip touch its contact.
    normal : (3,) float, optional
        The contact's unit inward normal: a spherical tip is centred on it (a side element may
        push up to ``hardware.angle_tol_deg`` off the normal; its ball still touches the face at
        the contact, not beside it).
    lift : float
        A down clamp's arm raised this far above its pad, the pad on a spindle (mm, at most the
        element's ``spindle``): the arm passes over a wall between the hole and the contact.
    tilt : float
        A tilting side element's setting, degrees above horizontal (negative: pushing down;
        :attr:`Realisation.tilt <fixturekit.hardware.realise.Realisation>`): its pivot lies
        ``reach tan(tilt)`` below the contact and its plunger and pad point along the push.

    Returns
    -------
    tuple of trimesh.Trimesh
        Closed convex meshes (read-only; cached), the tip first.
    """
    pieces = _pieces_cached(element, float(hole_xy[0]), float(hole_xy[1]), float(height), float(reach),
                            float(angle_deg), _key(normal), float(lift), float(tilt))
    if backoff == 0:
        return pieces
    shift = -backoff * push_direction(element, angle_deg, tilt, normal)
    return tuple(trimesh.Trimesh(p.vertices + shift, p.faces, process=False) for p in pieces)


def element_solid(element: Element, hole_xy: np.ndarray, height: float, reach: float,
                  angle_deg: float, *, normal=None, lift: float = 0.0, tilt: float = 0.0) -> trimesh.Trimesh:
    """The element as one closed solid (the union of its pieces), plate coordinates, mm.

    Arguments as :func:`element_pieces` (``normal``: the contact's inward normal, on which a
    spherical tip is centred).
    """
    pieces = [solids.from_trimesh(p) for p in element_pieces(element, hole_xy, height, reach, angle_deg,
                                                             normal=normal, lift=lift, tilt=tilt)]
    return solids.to_trimesh(solids.union(*pieces))


def plate_solid(plate: Plate, *, segments: int = 24) -> trimesh.Trimesh:
    """The baseplate with its through holes, plate coordinates (top face z = 0), mm.

    Read-only and cached: a plate's ~100 bores are one boolean, made once per plate (copy the
    mesh to move it).
    """
    return _plate_cached(plate, int(segments))


@functools.lru_cache(maxsize=8)
def _plate_cached(plate: Plate, segments: int) -> trimesh.Trimesh:
    lower, upper = plate.bounds
    block = solids.translate(solids.box(upper - lower), tuple(lower))
    _, xy = plate.holes()
    bores = [solids.translate(solids.cylinder(plate.thickness + 2.0, plate.hole_diameter / 2, segments=segments),
                              (x, y, -plate.thickness - 1.0)) for x, y in xy]
    mesh = solids.to_trimesh(solids.difference(block, solids.union(*bores)))
    mesh.vertices.flags.writeable = False
    mesh.faces.flags.writeable = False
    return mesh


@dataclass(frozen=True, eq=False)
class PartModel:
    """The part in plate coordinates, prepared once for the body tests.

    Attributes
    ----------
    mesh : trimesh.Trimesh
        Closed, outward winding, plate coordinates (mm).
    model : collision.Model
        Its BVH model.
    """

    mesh: trimesh.Trimesh
    model: collision.Model


def part_model(mesh: trimesh.Trimesh) -> PartModel:
    """Prepare the part (plate coordinates, mm) for :func:`piece_hits_part` (one BVH build)."""
    if not isinstance(mesh, trimesh.Trimesh):
        raise TypeError(f"part_mesh must be a trimesh.Trimesh, got {type(mesh).__name__}")
    return PartModel(mesh=mesh, model=collision.bvh_model(mesh))


def _points_in_convex(points: np.ndarray, piece: trimesh.Trimesh) -> np.ndarray:
    """(n,) bool: which points lie strictly inside the closed convex mesh ``piece``."""
    normals = piece.face_normals
    offsets = np.einsum("ij,ij->i", normals, piece.triangles[:, 0])
    return np.all(points @ normals.T < offsets - 1e-9 * max(piece.scale, 1.0), axis=1)


def piece_hits_part(pieces: tuple[trimesh.Trimesh, ...], part: PartModel) -> bool:
    """Whether any convex piece meets the part (surfaces crossing, or one wholly inside the other).

    FCL sees surfaces only; a piece buried in the part or a part inside a piece is found with a
    point test (a piece's centroid inside the part, a part vertex inside a piece).
    """
    lo, hi = part.mesh.bounds
    for piece in pieces:
        plo, phi = piece.bounds
        if np.any(plo > hi) or np.any(phi < lo):
            continue
        hit, _ = collision.collide_many(collision.bvh_model(piece), np.eye(4)[None], part.model)
        if hit[0]:
            return True
        if part.mesh.contains(piece.vertices.mean(axis=0)[None])[0]:
            return True
        if _points_in_convex(part.mesh.vertices[:1], piece).any():
            return True
    return False
