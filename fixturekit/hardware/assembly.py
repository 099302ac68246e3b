"""The realised fixture as solids for CAD: the baseplate and each element, and where they stand.

:func:`fixture_solids` describes a :class:`~fixturekit.hardware.realise.Realisation` as plain data
(lists and numbers, ready for JSON) that a CAD tool turns into solids without fixturekit's stack:
the FreeCAD workbench reads it from ``fixture-solids.json``. Each element is the union of its
convex pieces, given as the primitives they are faceted from
(:func:`~fixturekit.hardware.bodies.element_primitives`: sphere, cylinder or box, and a rigid pose
in plate coordinates, mm), so that CAD builds them exactly; the plate is its box and its grid
holes. ``to_part`` is the rigid 4x4 map from plate coordinates to the part's own
frame in mm (the inverse of summary.json's ``setup.transform``, scaled to mm): a CAD document in
the part's frame places every solid with it.

:func:`hardware_scene` is the same fixture as meshes beside the part, for the report's
``fixture-best.glb`` and ``.stl``: the plate with its bores and each element's solid, placed in the
part's frame.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import trimesh

from .bodies import element_primitives, element_solid, plate_solid
from .realise import Realisation

__all__ = ["SOLIDS_VERSION", "fixture_solids", "hardware_scene"]

#: RGBA colours of the assembly: the part, the plate, locators and clamps
_PART_COLOR = (170, 178, 189, 255)
_PLATE_COLOR = (96, 104, 114, 255)
_ROLE_COLORS = {"locator": (41, 128, 185, 255), "clamp": (230, 126, 34, 255)}

#: the format of :func:`fixture_solids`'s result (a reader checks it)
SOLIDS_VERSION = 1



def _checked(realisation, matrix, name: str) -> np.ndarray:
    """``matrix`` as a (4, 4) float array, for a buildable ``realisation``; TypeError or ValueError otherwise."""
    if not isinstance(realisation, Realisation):
        raise TypeError(f"realisation must be a Realisation, got {type(realisation).__name__}")
    if not realisation.buildable:
        raise ValueError(f"realisation must be buildable: {realisation.reason}")
    matrix = np.asarray(matrix, dtype=np.float64)
    if matrix.shape != (4, 4):
        raise ValueError(f"{name} must have shape (4, 4), got {matrix.shape}")
    return matrix

def _to_part(transform: np.ndarray, mm_per_unit: float) -> np.ndarray:
    """(4, 4) plate (mm) -> part frame (mm), rigid: the inverse of ``transform`` scaled to mm."""
    back = np.linalg.inv(transform)
    back[:3, :] *= mm_per_unit
    rotation = back[:3, :3]
    if not np.allclose(rotation @ rotation.T, np.eye(3), atol=1e-9) or np.linalg.det(rotation) < 0:
        raise ValueError("transform must be a rigid motion of the part (in its units) into plate coordinates "
                         "(mm); its inverse scaled to mm is not a rotation")
    return back


def fixture_solids(realisation: Realisation, transform, *, mm_per_unit: float = 1.0) -> dict[str, Any]:
    """The plate and the realised elements as plain data for a CAD tool.

    Parameters
    ----------
    realisation : Realisation
        A buildable layout (elements in grid holes, plate coordinates, mm).
    transform : (4, 4) float
        Part coordinates -> plate coordinates (summary.json's ``setup.transform``).
    mm_per_unit : float
        Millimetres per unit of the part's coordinates (1 for a part in mm).

    Returns
    -------
    dict
        ``version`` (:data:`SOLIDS_VERSION`), ``units`` ("mm"), ``to_part`` ((4, 4) nested lists:
        plate coordinates -> the part's frame, mm, rigid), ``plate`` (``id``, ``lower`` and
        ``upper`` corners (3,), ``thickness``, ``hole_diameter``, ``holes`` (n, 2) centres: the top
        face is z = 0) and ``elements``: one dict per realised contact, in contact order, with
        ``contact``, ``element`` (catalogue id), ``hole`` ("C4"), ``role``, ``height``, ``reach``,
        ``angle``, ``tilt`` (a tilting side element's setting, degrees; 0 for others),
        ``contact_point`` (3,) and ``pieces``: each ``kind`` ("sphere" centred on its origin,
        "cylinder" along +z from z = 0, "box" from its corner), ``size`` (mm: radius;
        radius, height; x, y, z) and ``pose`` ((4, 4) nested lists, rigid: its frame -> plate
        coordinates), the tip first.

    Raises
    ------
    ValueError
        ``realisation`` is not buildable, or ``transform`` is not 4x4 and rigid.
    """
    transform = _checked(realisation, transform, "transform")
    r = realisation
    plate = r.catalog.plate
    lower, upper = plate.bounds
    _, holes = plate.holes()
    elements = []
    labels = r.labels
    for i, element in enumerate(r.elements()):
        pieces = element_primitives(element, r.hole_xy[i], r.height[i], r.reach[i], r.angle[i], normal=r.pad_normals[i],
                                    lift=r.lift[i], tilt=r.tilt[i])
        elements.append({
            "contact": i, "element": str(r.element[i]), "hole": str(labels[i]), "role": str(r.roles[i]),
            "height": float(r.height[i]), "reach": float(r.reach[i]), "angle": float(r.angle[i]),
            "tilt": float(r.tilt[i]),
            "contact_point": r.points[i].tolist(),
            "pieces": [{"kind": p.kind, "size": [float(v) for v in p.size], "pose": p.pose.tolist()}
                       for p in pieces],
        })
    return {
        "version": SOLIDS_VERSION, "units": "mm", "to_part": _to_part(transform, mm_per_unit).tolist(),
        "plate": {"id": plate.id, "lower": lower.tolist(), "upper": upper.tolist(), "thickness": plate.thickness,
                  "hole_diameter": plate.hole_diameter, "holes": holes.tolist()},
        "elements": elements,
    }


def hardware_scene(part_mesh: trimesh.Trimesh, realisation: Realisation, to_part) -> trimesh.Scene:
    """The part, the baseplate and the realised elements as one scene, in the part's frame.

    Parameters
    ----------
    part_mesh : trimesh.Trimesh
        The part in its own frame (not modified; a copy goes into the scene).
    realisation : Realisation
        A buildable layout (plate coordinates, mm).
    to_part : (4, 4) float
        Plate coordinates (mm) -> the frame and unit of ``part_mesh``: ``fixture_solids(...)["to_part"]``
        (the inverse of ``setup.transform``, mm) scaled to the mesh's unit.

    Returns
    -------
    trimesh.Scene
        Geometry ``part``, ``plate`` (:func:`~fixturekit.hardware.bodies.plate_solid`: its top
        face z = 0 in plate coordinates) and one ``element_{i}_{id}_{hole}`` per contact
        (:func:`~fixturekit.hardware.bodies.element_solid`), in contact order, each already placed
        (identity node transforms), as :func:`fixturekit.access.fixels.export_assembly` writes them.

    Raises
    ------
    ValueError
        ``realisation`` is not buildable or ``to_part`` is not 4x4.
    """
    to_part = _checked(realisation, to_part, "to_part")
    r = realisation
    scene = trimesh.Scene()
    part = part_mesh.copy()
    part.visual.face_colors = _PART_COLOR
    scene.add_geometry(part, geom_name="part", node_name="part")
    plate = plate_solid(r.catalog.plate).copy()
    plate.apply_transform(to_part)
    plate.visual.face_colors = _PLATE_COLOR
    scene.add_geometry(plate, geom_name="plate", node_name="plate")
    labels = r.labels
    for i, element in enumerate(r.elements()):
        body = element_solid(element, r.hole_xy[i], r.height[i], r.reach[i], r.angle[i], normal=r.pad_normals[i],
                             lift=r.lift[i], tilt=r.tilt[i])
        body.apply_transform(to_part)
        body.visual.face_colors = _ROLE_COLORS[str(r.roles[i])]
        name = f"element_{i}_{r.element[i]}_{labels[i]}"
        scene.add_geometry(body, geom_name=name, node_name=name)
    return scene
