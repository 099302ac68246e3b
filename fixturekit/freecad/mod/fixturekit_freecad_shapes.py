"""Part solids from fixturekit's figures: fixels, catalogue elements, the baseplate.

The geometry half of the workbench (:mod:`fixturekit_freecad` is the study and document half): each
function turns numbers fixturekit wrote (summary.json's fixel configuration, fixture-solids.json's
primitives, plate coordinates in mm) into a Part shape or a placement, with FreeCAD calls only.
Like the rest of the workbench it runs in FreeCAD's own Python and imports neither fixturekit nor
numpy.
"""

from __future__ import annotations

import itertools
import math

import FreeCAD as App
import Part

__all__ = ["element_shape", "fixel_pose", "fixel_shape", "nearest_face", "onto_face", "piece_shape", "placement",
           "plate_shape"]


# -- fixels --------------------------------------------------------------------------------------

def fixel_shape(fixel: dict):
    """The fixel as a Part solid in its own frame: tip touching the origin, body along +z.

    ``fixel`` is summary.json's resolved ``config.fixel`` (kind, tip, tip_radius, body_radius,
    length, pad_radius, pad_thickness, in the part's units). The profile is fixturekit's
    (``fixturekit.fixels.fixel_profile``), with the spherical tip exact and revolved smoothly.
    """
    V = App.Vector
    length, body = float(fixel["length"]), float(fixel["body_radius"])
    edges = []
    if fixel["kind"] == "pin" and fixel.get("tip", "sphere") == "sphere":
        tip = float(fixel["tip_radius"])
        s = math.sqrt(0.5)
        edges.append(Part.Arc(V(0, 0, 0), V(tip * s, 0, tip * (1 - s)), V(tip, 0, tip)).toShape())
        points = [V(tip, 0, tip)]
    elif fixel["kind"] == "pin":
        tip = float(fixel["tip_radius"])
        points = [V(0, 0, 0), V(tip, 0, 0), V(tip, 0, tip)]
    else:
        pad, thick = float(fixel["pad_radius"]), float(fixel["pad_thickness"])
        points = [V(0, 0, 0), V(pad, 0, 0), V(pad, 0, thick)]
    r0, h = points[-1].x, points[-1].z
    z_body = h + max(body - r0, 0.0)
    if body > r0:
        points.append(V(body, 0, z_body))
    elif body < r0:
        points.append(V(body, 0, h))
    if fixel["kind"] == "clamp":
        z_mid = max(z_body, length / 2)
        points += [V(body, 0, z_mid), V(2 * body, 0, z_mid)]
        body *= 2
    points += [V(body, 0, length), V(0, 0, length)]
    if edges:
        points.append(V(0, 0, 0))
    else:
        points.append(points[0])
    edges += [Part.makeLine(a, b) for a, b in itertools.pairwise(points) if (a - b).Length > 0]
    face = Part.Face(Part.Wire(Part.__sortEdges__(edges)))
    return face.revolve(V(0, 0, 0), V(0, 0, 1), 360)


def fixel_pose(point, inward):
    """The placement standing a fixel on ``point`` along the outward normal ``-inward``."""
    outward = App.Vector(-inward[0], -inward[1], -inward[2])
    outward.normalize()
    return App.Placement(App.Vector(*point), App.Rotation(App.Vector(0, 0, 1), outward))


def nearest_face(shape, point) -> int:
    """The index of the B-rep face nearest ``point``."""
    vertex = Part.Vertex(App.Vector(*point))
    distances = [face.distToShape(vertex)[0] for face in shape.Faces]
    return distances.index(min(distances))


def onto_face(face, point, tolerance: float) -> tuple:
    """``point`` (on the mesh fixturekit studied) moved onto the B-rep face itself.

    The mesh's chords lie up to the tessellation's deflection inside a convex face and outside a
    concave one; on the B-rep, a fixel touches the CAD part instead of entering it or floating.
    """
    distance, pairs, _ = face.distToShape(Part.Vertex(App.Vector(*point)))
    if distance > tolerance:
        return point  # not this face's point after all: leave it where fixturekit put it
    p = pairs[0][0]
    return (p.x, p.y, p.z)


# -- catalogue hardware (fixture-solids.json) ----------------------------------------------------

def placement(matrix) -> App.Placement:
    """The placement of a rigid (4, 4) matrix given as nested lists (rows)."""
    return App.Placement(App.Matrix(*(float(v) for row in matrix for v in row)))


def piece_shape(piece: dict):
    """One convex piece of an element as an exact Part solid in plate coordinates (mm).

    ``piece`` is fixture-solids.json's: ``kind`` "sphere" (centred on its origin), "cylinder"
    (axis +z from z = 0) or "box" (from its corner), ``size`` (radius; radius, height; x, y, z)
    and ``pose`` (its frame -> plate coordinates, rigid), as fixturekit's
    ``hardware.bodies.element_primitives`` gives them.
    """
    kind, size = piece["kind"], [float(v) for v in piece["size"]]
    if kind == "sphere":
        shape = Part.makeSphere(size[0])
    elif kind == "cylinder":
        shape = Part.makeCylinder(size[0], size[1])
    elif kind == "box":
        shape = Part.makeBox(*size)
    else:
        raise ValueError(f"unknown piece kind {kind!r}")
    shape.Placement = placement(piece["pose"])
    return shape


def element_shape(pieces: list):
    """An element as one Part solid: the union of its pieces (plate coordinates, mm)."""
    shapes = [piece_shape(p) for p in pieces]
    if len(shapes) == 1:
        return shapes[0]
    fused = shapes[0].fuse(shapes[1:]).removeSplitter()
    return fused.Solids[0] if len(fused.Solids) == 1 else fused


def plate_shape(plate: dict):
    """The baseplate with its through holes (plate coordinates, mm: the top face at z = 0).

    ``plate`` is fixture-solids.json's: ``lower`` and ``upper`` corners, ``hole_diameter``,
    ``holes`` (the centres, one per grid hole).
    """
    lower, upper = [float(v) for v in plate["lower"]], [float(v) for v in plate["upper"]]
    box = Part.makeBox(*(b - a for a, b in zip(lower, upper, strict=True)), App.Vector(*lower))
    holes = [Part.makeCylinder(float(plate["hole_diameter"]) / 2, upper[2] - lower[2], App.Vector(x, y, lower[2]))
             for x, y in plate["holes"]]
    return box.cut(Part.makeCompound(holes)) if holes else box
