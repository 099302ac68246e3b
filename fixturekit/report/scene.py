"""The report's 3-D scene: one GLB with the part's faces coloured and the top layouts' fixels.

The GLB holds
- the part (material ``part``), one colour per smooth face id (``COLOR_0`` vertex colours; the
  mesh's vertices are split where faces meet so each face keeps its own colour and smooth
  shading stops at face boundaries);
- per shown layout, its fixel bodies coloured by role as the FreeCAD workbench colours them
  (locators orange under the material ``layout-<id>``, clamps red under ``clamps-<id>``) and
  arrows along its contacts' inward normals, the contact forces, under ``normals-<id>``: blue,
  their length proportional to the contact's normal force (the largest force of the layout is
  :data:`ARROW_FRACTION` of the part's diagonal; an arrow is never shorter than
  :data:`MIN_ARROW_SCALE` of that, so a small force stays visible).

When the study built its rank-1 fixture from a catalogue (``result.shop``), that layout is drawn
as built instead of as fixels: the baseplate (material ``plate-<id>``) and one body per catalogue
element (geometry ``element_<contact>_<id>_<hole>``, under ``layout-<id>`` or ``clamps-<id>`` by
role), the same bodies as ``fixture-best.glb`` (:func:`built_fixture`).

Layout materials use alpha mode MASK, so the page hides a layout by setting its base colour's
alpha to 0. The scene is turned from the part's z-up frame to glTF's y-up frame for display; with a
built fixture it is first put in plate coordinates (setup.transform), so the part stands on the
plate as in the shop.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
import trimesh
from trimesh.visual import TextureVisuals
from trimesh.visual.material import PBRMaterial

from ..access import fixels
from ..config import UNITS
from ..hardware.assembly import hardware_scene

logger = logging.getLogger(__name__)

__all__ = ["ARROW_FRACTION", "ARROW_RGBA", "CLAMP_RGBA", "LOCATOR_RGBA", "MIN_ARROW_SCALE", "PLATE_RGBA",
           "BuiltFixture", "SceneInfo", "built_fixture", "face_palette", "scene_glb"]

#: the part mesh is simplified (vertex clustering) above this many triangles
MAX_PART_TRIANGLES = 200_000
#: fixels in the 3-D view for at most this many layouts (the tables show report_top)
MAX_SCENE_LAYOUTS = 60

#: fixel colours by role, as fixturekit_freecad.py's LOCATOR_COLOUR and CLAMP_COLOUR (RGB 0..1 there);
#: any role but "clamp" is a locator
LOCATOR_RGBA = (245, 148, 20, 255)
CLAMP_RGBA = (219, 41, 41, 255)
#: the baseplate of a built fixture
PLATE_RGBA = (150, 158, 168, 255)
#: the force arrows: a blue that neither role colour nor the face palette's soft tints resemble
ARROW_RGBA = (25, 80, 230, 255)
#: the longest arrow of a layout (its largest normal force), as a fraction of the part's diagonal
ARROW_FRACTION = 0.25
#: the shortest arrow, as a fraction of the longest (and the length of an arrow without a force)
MIN_ARROW_SCALE = 0.15
# z-up (CAD) to y-up (glTF): (x, y, z) -> (x, z, -y)
_Z_UP_TO_Y_UP = np.array([[1, 0, 0, 0], [0, 0, 1, 0], [0, -1, 0, 0], [0, 0, 0, 1]], dtype=float)


@dataclass(frozen=True)
class SceneInfo:
    """The GLB and what it holds."""

    #: the binary glTF
    glb: bytes
    #: layout ids whose fixels are in the scene (materials ``layout-<id>``, ``normals-<id>``)
    layout_ids: tuple[int, ...]
    #: triangles of the part as embedded / in the part's mesh
    part_triangles: int
    source_triangles: int
    #: the layout drawn as its built fixture (plate and catalogue elements), None if none
    built_layout: int | None = None
    #: (3,) centre and radius of what the view should frame (glTF y-up, the scene's unit): the part
    #: and the built fixture's elements (a whole baseplate would make the part a speck)
    frame_centre: tuple[float, float, float] = (0.0, 0.0, 0.0)
    frame_radius: float = 1.0

    @property
    def simplified(self) -> bool:
        return self.part_triangles < self.source_triangles


@dataclass(frozen=True)
class BuiltFixture:
    """A layout's catalogue hardware, in the part's frame and the result's unit."""

    #: the layout it realises
    layout_id: int
    #: the baseplate with its bores
    plate: trimesh.Trimesh
    #: (name, mesh, role) per contact, in contact order: ``element_<contact>_<id>_<hole>``
    elements: tuple[tuple[str, trimesh.Trimesh, str], ...]
    #: :func:`~fixturekit.hardware.assembly.hardware_scene`: the part, the plate and the elements,
    #: what fixture-best.glb and .stl hold
    assembly: trimesh.Scene
    #: (4, 4) rigid: the part's frame -> plate coordinates, both in the result's unit (setup.transform)
    to_plate: np.ndarray


def built_fixture(result) -> BuiltFixture | None:
    """The rank-1 fixture as built (``result.shop``), or None when the study built none.

    The bodies are :func:`fixturekit.hardware.assembly.hardware_scene`'s, which ``fixture-best.glb``
    holds: the plate and one solid per element, placed in the frame and unit of ``result.part``.
    """
    shop = getattr(result, "shop", None) or {}
    ranked = result.layouts[result.layouts["rank"] == 1]
    if shop.get("realisation") is None or shop.get("solids") is None or ranked.empty:
        return None
    # plate mm -> the part's frame in mm -> the unit of the (report-unit) mesh
    unit = np.diag([1 / UNITS[result.part.units]] * 3 + [1.0])
    to_part = unit @ np.array(shop["solids"]["to_part"])
    to_plate = unit @ np.linalg.inv(np.array(shop["solids"]["to_part"])) @ np.linalg.inv(unit)
    scene = hardware_scene(result.part.mesh, shop["realisation"], to_part)
    roles = [str(role) for role in shop["realisation"].roles]
    names = sorted((n for n in scene.geometry if n.startswith("element_")), key=lambda n: int(n.split("_")[1]))
    return BuiltFixture(layout_id=int(ranked["layout_id"].iloc[0]), plate=scene.geometry["plate"],
                        elements=tuple((n, scene.geometry[n], roles[int(n.split("_")[1])]) for n in names),
                        assembly=scene, to_plate=to_plate)


def face_palette(n_faces: int) -> np.ndarray:
    """Distinct soft colours, one per face id (golden-ratio hue steps).

    Returns
    -------
    (n_faces, 4) uint8
        RGBA.
    """
    hue = (np.arange(n_faces) * 0.61803398875 + 0.08) % 1.0
    sat = np.where(np.arange(n_faces) % 2 == 0, 0.62, 0.45)
    val = np.where(np.arange(n_faces) % 3 == 0, 0.95, 0.85)
    h6 = hue * 6.0
    i = np.floor(h6).astype(int) % 6
    f = h6 - np.floor(h6)
    p, q, t = val * (1 - sat), val * (1 - sat * f), val * (1 - sat * (1 - f))
    table = np.stack([np.stack(c, axis=-1) for c in (
        (val, t, p), (q, val, p), (p, val, t), (p, q, val), (t, p, val), (val, p, q))])
    rgb = table[i, np.arange(n_faces)]
    rgba = np.concatenate([rgb, np.ones((n_faces, 1))], axis=1)
    return np.round(rgba * 255).astype(np.uint8)


def _cluster_vertices(vertices: np.ndarray, triangles: np.ndarray, tri_face: np.ndarray,
                      target: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Vertex-clustering simplification to at most ``target`` triangles (each keeps its face id)."""
    extent = float(np.ptp(vertices, axis=0).max()) or 1.0
    cell = extent / np.sqrt(target / 4.0)
    while True:
        key = np.floor((vertices - vertices.min(axis=0)) / cell).astype(np.int64)
        _, vmap = np.unique(key, axis=0, return_inverse=True)
        vmap = vmap.ravel()
        tri = vmap[triangles]
        keep = (tri[:, 0] != tri[:, 1]) & (tri[:, 1] != tri[:, 2]) & (tri[:, 0] != tri[:, 2])
        if keep.sum() <= target:
            break
        cell *= 1.3
    n_new = int(vmap.max()) + 1
    sums = np.zeros((n_new, 3))
    np.add.at(sums, vmap, vertices)
    counts = np.bincount(vmap, minlength=n_new)[:, None]
    return sums / counts, tri[keep], tri_face[keep]


def _part_mesh(mesh: trimesh.Trimesh, tri_face: np.ndarray, max_triangles: int
               ) -> trimesh.Trimesh:
    vertices = np.asarray(mesh.vertices, dtype=float)
    triangles = np.asarray(mesh.faces, dtype=np.int64)
    tri_face = np.asarray(tri_face, dtype=np.int64)
    if len(triangles) > max_triangles:
        vertices, triangles, tri_face = _cluster_vertices(vertices, triangles, tri_face, max_triangles)
        logger.info("part mesh simplified for the report: %d -> %d triangles", len(mesh.faces),
                    len(triangles))
    n_faces = int(tri_face.max()) + 1 if len(tri_face) else 1
    # split vertices where faces meet: one vertex per (mesh vertex, face id)
    key = triangles.ravel() * n_faces + np.repeat(tri_face, 3)
    uniq, inverse = np.unique(key, return_inverse=True)
    split = trimesh.Trimesh(vertices[uniq // n_faces], inverse.reshape(-1, 3), process=False)
    material = PBRMaterial(name="part", baseColorFactor=[255, 255, 255, 255], metallicFactor=0.0,
                           roughnessFactor=0.75, doubleSided=True)
    split.visual = TextureVisuals(material=material)
    split.visual.vertex_attributes["color"] = face_palette(n_faces)[uniq % n_faces]
    return split


def _normal_arrows(points: np.ndarray, normals: np.ndarray, forces: np.ndarray,
                   length: float) -> tuple[trimesh.Trimesh, np.ndarray]:
    """The arrow and its poses (:func:`~fixturekit.fixels.contact_normal_arrows`) for one layout.

    An arrow's length is ``length`` times force / largest force of the layout (proportional to
    the force), at least :data:`MIN_ARROW_SCALE` times ``length``, and that where the normal
    force is undefined.
    """
    forces = np.asarray(forces, dtype=float)
    finite = np.isfinite(forces)
    top = forces[finite].max() if finite.any() else np.nan
    ratio = np.divide(forces, top, where=finite & (top > 0), out=np.zeros_like(forces))
    scale = np.where(finite & (top > 0), np.maximum(ratio, MIN_ARROW_SCALE), MIN_ARROW_SCALE)
    return fixels.contact_normal_arrows(points, normals, length, scale)


def _material(name: str, rgba: tuple[int, int, int, int], visible: bool) -> PBRMaterial:
    r, g, b, _ = rgba
    return PBRMaterial(name=name, baseColorFactor=[r, g, b, 255 if visible else 0],
                       metallicFactor=0.3, roughnessFactor=0.5, alphaMode="MASK", alphaCutoff=0.5)


def scene_glb(result, layout_ids, *, selected: int | None = None,
              max_triangles: int = MAX_PART_TRIANGLES, built: BuiltFixture | None = None) -> SceneInfo:
    """Build the report's GLB.

    Parameters
    ----------
    result : StudyResult
        Uses ``part.mesh``, ``part.diagonal``, ``faces.triangle_face``, ``config.fixel`` and
        the ``contacts`` table.
    layout_ids : (k,) int
        Layouts whose fixels to include (at most :data:`MAX_SCENE_LAYOUTS` are kept).
    selected : int, optional
        The layout visible when the file opens (the others start hidden).
    max_triangles : int
        The part mesh is simplified above this many triangles.
    built : BuiltFixture, optional
        A layout's catalogue hardware (:func:`built_fixture`): that layout is drawn as its plate and
        elements, not as fixels (its force arrows stay).

    Returns
    -------
    SceneInfo
    """
    mesh = result.part.mesh
    tri_face = np.asarray(result.faces.triangle_face)
    if len(tri_face) != len(mesh.faces):
        raise ValueError(f"faces.triangle_face must have one entry per triangle ({len(mesh.faces)}), "
                         f"got {len(tri_face)}")
    scene = trimesh.Scene()
    part = _part_mesh(mesh, tri_face, max_triangles)
    # with a built fixture everything stands as on the plate (its +z up), else the part's +z is up
    root = _Z_UP_TO_Y_UP @ built.to_plate if built is not None else _Z_UP_TO_Y_UP
    scene.add_geometry(part, geom_name="part", node_name="part", transform=root)

    ids = tuple(int(i) for i in list(layout_ids)[:MAX_SCENE_LAYOUTS])
    contacts = result.contacts
    contacts = contacts[contacts["layout_id"].isin(ids)].sort_values(["layout_id", "contact"])
    arrow_length = float(result.part.diagonal) * ARROW_FRACTION
    for layout_id, rows in contacts.groupby("layout_id", sort=False):
        layout_id = int(layout_id)
        points = rows[["x", "y", "z"]].to_numpy(dtype=float)
        normals = rows[["nx", "ny", "nz"]].to_numpy(dtype=float)
        visible = layout_id == selected
        forces = rows["normal_force"].to_numpy(dtype=float)
        clamp = (rows["role"].astype(str).str.strip().str.lower() == "clamp").to_numpy() \
            if "role" in rows else np.zeros(len(rows), bool)
        arrows = ("normals", _normal_arrows(points, normals, forces, arrow_length), ARROW_RGBA)
        if built is not None and layout_id == built.layout_id:
            _add_built(scene, built, visible, root)
            parts = [arrows]
        else:
            body = fixels.fixel_solids(result.config.fixel).full
            poses = fixels.fixel_transforms(points, normals)
            parts = [("layout", (body, poses[~clamp]), LOCATOR_RGBA), ("clamps", (body, poses[clamp]), CLAMP_RGBA),
                     arrows]
        for kind, (mesh_k, poses), rgba in parts:
            if not len(poses):
                continue
            # one mesh per layout and role (its own material), instanced by one node per contact
            name = f"{kind}-{layout_id}"
            mesh_k = mesh_k.copy()
            mesh_k.visual = TextureVisuals(material=_material(name, rgba, visible))
            scene.add_geometry(mesh_k, geom_name=name, node_name=f"{name}-0",
                               transform=root @ poses[0])
            for i in range(1, len(poses)):
                scene.graph.update(frame_to=f"{name}-{i}", frame_from=scene.graph.base_frame,
                                   matrix=root @ poses[i], geometry=name)
    glb = scene.export(file_type="glb", include_normals=True)
    shown = built is not None and built.layout_id in contacts["layout_id"].to_numpy()
    # frame the part and the elements (glTF y-up): the plate is context, not the subject
    framed = [np.asarray(mesh.bounds)] + ([m.bounds for _, m, _ in built.elements] if shown else [])
    corners = trimesh.transform_points(np.vstack([trimesh.bounds.corners(b) for b in framed]), root)
    lo, hi = corners.min(axis=0), corners.max(axis=0)
    return SceneInfo(glb=glb, layout_ids=ids, part_triangles=len(part.faces),
                     source_triangles=len(mesh.faces), built_layout=built.layout_id if shown else None,
                     frame_centre=tuple(float(c) for c in (lo + hi) / 2),
                     frame_radius=float(np.linalg.norm(hi - lo) / 2) or 1.0)


def _add_built(scene: trimesh.Scene, built: BuiltFixture, visible: bool, root: np.ndarray) -> None:
    """The plate and each element of a built layout, each its own mesh (placed in the part's frame;
    the nodes hold ``root``), under the layout's materials."""
    lid = built.layout_id
    # split at its sharp edges: normals averaged across them streak over the bored top face
    plate = built.plate.smooth_shaded
    plate.visual = TextureVisuals(material=_material(f"plate-{lid}", PLATE_RGBA, visible))
    scene.add_geometry(plate, geom_name=f"plate-{lid}", node_name=f"plate-{lid}", transform=root)
    for name, body, role in built.elements:
        kind, rgba = ("clamps", CLAMP_RGBA) if role == "clamp" else ("layout", LOCATOR_RGBA)
        body = body.copy()
        body.visual = TextureVisuals(material=_material(f"{kind}-{lid}", rgba, visible))
        scene.add_geometry(body, geom_name=name, node_name=name, transform=root)
