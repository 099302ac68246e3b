"""Strict loading of workpiece meshes: :func:`load_part` and the :class:`Part` it returns.

trimesh parses the formats (binary STL, OBJ, PLY, OFF, 3MF) but is lenient by design: it returns
an empty scene for a truncated binary STL, triangulates quads without a word and lets many
malformed files through as partial meshes. This module checks the file's structure before and
after trimesh parses it (ASCII STL it scans and parses itself, strictly), so that a user gets
either a complete, repaired mesh or a :class:`~fixturekit.errors.PartError` that names the file
and the problem in one line.

What is refused
    empty files, missing files, folders, unknown extensions, files over ``max_bytes``, binary STL
    whose size is not ``84 + 50 * count``, facets with other than 3 vertices (quads in OBJ, OFF,
    PLY; ASCII STL facets with 2 or 4 vertices), non-finite or absurdly large coordinates, face
    indices outside the vertex list, files in which no triangle has a non-zero area, and anything
    the parser cannot read (garbage, text of another format under an ``.stl`` name, ...).

What is repaired (and recorded in :attr:`Part.repairs`)
    coincident vertices are merged, degenerate (zero-area) and duplicate triangles are dropped,
    stored facet normals are ignored and recomputed from the winding (zero normals are common in
    CAD exports), the winding is made consistent and outward for every body, and a closed body
    that lies inside another is oriented as an internal cavity (normals into the void).

What is a warning (:attr:`Part.warnings`, later in ``summary.json``)
    a mesh that is not watertight, several bodies (they are treated as ONE rigid workpiece: the
    fixture holds all of them together, as when a part and its inserts move as one), repaired
    winding, and a size that looks implausible for the declared units (a 0.2 "mm" part was most
    likely exported in inches or metres).
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from ..config import UNITS, CadConfig
from ..errors import ConfigError, PartError
from .cad import CAD_FORMATS, read_face_ids
from .formats import parse_mesh

__all__ = ["DEFAULT_MAX_BYTES", "FORMATS", "Part", "load_part", "part_from_mesh"]

log = logging.getLogger(__name__)

#: files larger than this many bytes are refused unless ``max_bytes`` says otherwise (512 MiB:
#: a 10-million-triangle binary STL)
DEFAULT_MAX_BYTES = 512 * 2**20

#: file extensions (lower case) and the trimesh format names they are parsed as
FORMATS = {".stl": "stl", ".obj": "obj", ".ply": "ply", ".off": "off", ".3mf": "3mf"}

#: mesh formats whose triangles are read in the file's order, so that face ids can follow them
FACE_ID_FORMATS = (".stl", ".ply", ".off")

#: a part whose bounding-box diagonal, converted to millimetres, lies outside this range gets a
#: "units look wrong" warning: smaller than a 5 mm chip or larger than a 5 m casting
PLAUSIBLE_DIAGONAL_MM = (5.0, 5000.0)

#: coordinates larger than this (in the file's units) are refused as corrupt: no machined part is
#: 1e12 units across, and such values overflow the geometry that follows
MAX_COORDINATE = 1e12

#: a triangle is degenerate when its area is below (DEGENERATE_RTOL * diagonal)^2
DEGENERATE_RTOL = 1e-10

#: several bodies are tested for nesting (a cavity inside a shell) only up to this many
MAX_NESTING_BODIES = 64



@dataclass(frozen=True, eq=False)
class Part:
    """A validated, repaired workpiece mesh. Immutable by convention: never modify ``mesh``.

    Attributes
    ----------
    mesh : trimesh.Trimesh
        Merged vertices, no degenerate or duplicate triangles, consistent winding with outward
        normals per body (cavities inward).
    name : str
        File name without folders (what reports show).
    path : str or None
        The file it was read from.
    units : str
        ``"mm"``, ``"m"`` or ``"in"``: the unit of every coordinate and of the study's lengths.
    sha256 : str
        Hash of the file's bytes (of the mesh's vertices and faces for :func:`part_from_mesh`).
    n_bodies : int
        Number of connected bodies (treated together as one rigid workpiece).
    warnings : tuple of str
        One sentence each, for the user ("mesh is not watertight: ...").
    diagonal : float
        Bounding-box diagonal, the part's characteristic length (units).
    repairs : tuple of str
        What the loader changed, one sentence each.
    n_triangles : int
        Triangles after repair.
    area : float
        Surface area (units^2).
    volume : float
        Enclosed volume (units^3); NaN when the mesh is not watertight.
    extents : (3,) float
        Bounding-box edge lengths (units).
    watertight : bool
        Every edge is shared by exactly two triangles.
    face_ids : (n_triangles,) int or None
        The CAD model's face of every triangle: the B-rep face index of a STEP/IGES part, or the
        ids given with ``face_ids`` for a mesh; None when the faces are to be segmented.
    surfaces : tuple of fixturekit.cad.Surface or None
        The analytic surface of every B-rep face (indexed by face id); None for meshes.
    file_units : str or None
        The length unit the file declares (STEP/IGES: "mm", "in", ...); its coordinates were
        converted to ``units``. None for meshes, whose files do not say.
    """

    mesh: trimesh.Trimesh
    name: str
    path: str | None
    units: str
    sha256: str
    n_bodies: int
    warnings: tuple[str, ...]
    diagonal: float
    repairs: tuple[str, ...] = ()
    n_triangles: int = 0
    area: float = 0.0
    volume: float = float("nan")
    extents: np.ndarray | None = None
    watertight: bool = False
    face_ids: np.ndarray | None = None
    surfaces: tuple | None = None
    file_units: str | None = None

    @functools.cached_property
    def revolution(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The axis (a point on it, a unit direction) about which the part is a body of revolution,
        or None (:func:`revolution_axis`)."""
        return revolution_axis(self.mesh)

    def summary(self) -> dict:
        """Plain values for ``summary.json``."""
        return {
            "name": self.name, "path": self.path, "units": self.units, "sha256": self.sha256,
            "n_triangles": self.n_triangles, "n_bodies": self.n_bodies, "watertight": self.watertight,
            "area": self.area, "volume": None if np.isnan(self.volume) else self.volume,
            "extents": [float(v) for v in self.extents], "diagonal": self.diagonal,
            "warnings": list(self.warnings), "repairs": list(self.repairs),
            "file_units": self.file_units,
            "faces_from": None if self.face_ids is None else ("brep" if self.surfaces is not None else "face_ids"),
        }


#: a body of revolution: its two equal principal moments of inertia agree within this share of
#: the largest, and its surface turned about the axis stays within this share of its radius
#: (a 48-gon's facets stand 0.2 % off their circle)
_REVOLUTION_RTOL = 0.01
#: the turns (radians) the surface is tested at: none a divisor of a full turn that a polygon
#: or a bolt circle of up to 24 would map onto itself
_REVOLUTION_TURNS = (0.377, 1.311, 2.903)
#: at most this many triangle centres are turned
_REVOLUTION_SAMPLES = 1500


def revolution_axis(mesh: trimesh.Trimesh) -> tuple[np.ndarray, np.ndarray] | None:
    """The axis about which ``mesh`` is a body of revolution (a turned shaft, a jar), or None.

    The axis is a principal axis of inertia through the centre of mass whose other two moments
    are equal (where all three are equal, the normal of one of its largest flat faces); the part is
    round about it when its triangle centres, turned about it by a few angles, stay within
    ``_REVOLUTION_RTOL`` of its radius of the surface. A sphere, round about every axis, has none.
    A part's spin about that axis moves no surface: the locating analysis does not ask locators
    to fix it.

    Returns
    -------
    (point (3,), direction (3,)) or None
    """
    if not mesh.is_watertight or len(mesh.faces) < 8:
        return None
    com = np.asarray(mesh.center_mass, dtype=float)
    moments, axes = np.linalg.eigh(np.asarray(mesh.moment_inertia, dtype=float))
    if not np.all(np.isfinite(moments)) or moments[-1] <= 0:
        return None
    centres = np.asarray(mesh.triangles_center, dtype=float)
    centres = centres[:: max(1, len(centres) // _REVOLUTION_SAMPLES)]
    axes_tried: list[np.ndarray] = []
    for i in range(3):
        j, k = (x for x in range(3) if x != i)
        if abs(moments[j] - moments[k]) <= _REVOLUTION_RTOL * moments[-1]:
            axes_tried.append(axes[:, i])
    if moments[-1] - moments[0] <= _REVOLUTION_RTOL * moments[-1] and len(mesh.facets):
        # three equal moments (a cylinder as tall as 1.73 radii, a sphere, a cube): any direction is
        # principal, so the axis is sought among the normals of the part's largest flat faces
        order = np.argsort(-np.asarray(mesh.facets_area))[:6]
        axes_tried = [np.asarray(mesh.facets_normal[f], dtype=float) for f in order] + axes_tried
    found: list[np.ndarray] = []
    for axis in axes_tried:
        axis = axis / np.linalg.norm(axis)
        if any(abs(float(axis @ f)) > 0.999 for f in found):
            continue
        if _turns_onto_itself(mesh, centres, com, axis):
            found.append(axis)
    if len(found) != 1:
        return None                 # none, or a sphere: no one axis to name
    axis = found[0]
    # + 0.0: no -0; the direction's largest component positive (a stable sign)
    axis = axis if axis[np.argmax(np.abs(axis))] > 0 else -axis
    return com + 0.0, axis + 0.0


def _turns_onto_itself(mesh: trimesh.Trimesh, centres: np.ndarray, com: np.ndarray, axis: np.ndarray) -> bool:
    """Whether the triangle centres, turned about the line through ``com`` along ``axis`` by each
    of ``_REVOLUTION_TURNS``, stay within ``_REVOLUTION_RTOL`` of the radius of the surface."""
    rel = centres - com
    along = rel @ axis
    radial = rel - along[:, None] * axis
    radius = float(np.max(np.linalg.norm(radial, axis=1)))
    if radius <= 0:
        return False
    ortho = np.cross(axis, radial)
    for turn in _REVOLUTION_TURNS:
        turned = com + along[:, None] * axis + np.cos(turn) * radial + np.sin(turn) * ortho
        _, dist, _ = trimesh.proximity.closest_point(mesh, turned)
        if float(np.max(dist)) > _REVOLUTION_RTOL * radius:
            return False
    return True


# -- public entry points ----------------------------------------------------------------------

def load_part(path: str | Path, *, units: str = "mm", max_bytes: int = DEFAULT_MAX_BYTES,
              face_ids=None, cad: CadConfig | None = None) -> Part:
    """Read, check and repair a workpiece mesh or CAD model.

    Parameters
    ----------
    path : str or Path
        An STL (ASCII or binary), OBJ, PLY, OFF or 3MF mesh, or a STEP (.step, .stp) or IGES
        (.iges, .igs) model, chosen by its extension.
    units : {"mm", "m", "in"}
        Unit of a mesh file's coordinates; recorded on the part and checked for plausibility.
        A STEP/IGES file declares its own unit (``Part.file_units``): it is converted to these.
    max_bytes : int
        Files larger than this are refused before they are read.
    face_ids : str, Path or (n,) int array, optional
        For an STL, PLY or OFF mesh: the CAD face of every triangle, in the file's triangle
        order (a text file with one integer per triangle, or the array). The part's faces are
        then these faces instead of a segmentation. Not allowed for STEP/IGES, which carry their
        own, nor for OBJ/3MF, whose triangle order the parser does not keep.
    cad : CadConfig, optional
        Tessellation of STEP/IGES files (defaults: ``CadConfig()``).

    Returns
    -------
    Part

    Raises
    ------
    PartError
        The file cannot be used; the one-line message names the file and the problem.
    ConfigError
        ``units`` or ``max_bytes`` is invalid.
    """
    _check_units(units)
    if not isinstance(max_bytes, int) or isinstance(max_bytes, bool) or max_bytes < 1:
        raise ConfigError(f"max_bytes must be a positive integer, got {max_bytes!r}")
    path = Path(path)
    label = str(path)
    if not path.exists():
        raise PartError(f"{label}: no such file")
    if path.is_dir():
        raise PartError(f"{label}: is a folder, not a part file")
    ext = path.suffix.lower()
    if ext not in FORMATS and ext not in CAD_FORMATS:
        known = ", ".join([*FORMATS, *CAD_FORMATS])
        raise PartError(f"{label}: unknown file extension {path.suffix or '(none)'!r} (known: {known})")
    try:
        size = path.stat().st_size
        if size > max_bytes:
            raise PartError(f"{label}: file is {size} bytes, over the limit of {max_bytes} bytes (max_bytes)")
        data = path.read_bytes()
    except OSError as exc:
        raise PartError(f"{label}: cannot read the file ({exc.strerror or exc})") from None
    if len(data) > max_bytes:  # the file grew between stat and read
        raise PartError(f"{label}: file is over the limit of {max_bytes} bytes (max_bytes)")
    if not data.strip():
        raise PartError(f"{label}: the file is empty")

    if ext in CAD_FORMATS:
        return _load_cad(data, CAD_FORMATS[ext], label, path, units, cad, face_ids)
    if face_ids is not None and ext not in FACE_ID_FORMATS:
        # trimesh splits OBJ and 3MF files by object and material, so their triangle order is lost
        raise ConfigError(f"{label}: face ids need a mesh format whose triangle order is kept "
                          f"({', '.join(FACE_ID_FORMATS)}), not {ext}")
    vertices, faces, stored_normals, notes = parse_mesh(data, FORMATS[ext], label)
    ids = None if face_ids is None else read_face_ids(face_ids, len(faces), label)
    part = _assemble(vertices, faces, stored_normals, label=label, name=path.name, path=str(path),
                     units=units, sha256=hashlib.sha256(data).hexdigest(), notes=notes, face_ids=ids)
    log.debug("loaded %s: %d triangles, %d bodies, %d warnings", path.name, part.n_triangles,
             part.n_bodies, len(part.warnings))
    return part


def part_from_mesh(mesh: trimesh.Trimesh, *, name: str = "mesh", units: str = "mm") -> Part:
    """Check and repair an in-memory mesh exactly as :func:`load_part` does a file.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        Not modified; the part holds a repaired copy.
    name : str
        What reports call the part.
    units : {"mm", "m", "in"}

    Returns
    -------
    Part
    """
    _check_units(units)
    if not isinstance(mesh, trimesh.Trimesh):
        raise ConfigError(f"mesh must be a trimesh.Trimesh, got {type(mesh).__name__}")
    vertices = np.array(mesh.vertices, dtype=np.float64)
    faces = np.array(mesh.faces, dtype=np.int64)
    digest = hashlib.sha256(vertices.tobytes() + faces.tobytes()).hexdigest()
    return _assemble(vertices, faces, None, label=name, name=name, path=None, units=units,
                     sha256=digest, notes=[])


def _load_cad(data: bytes, fmt: str, label: str, path: Path, units: str, cad: CadConfig | None,
              face_ids) -> Part:
    """A STEP/IGES part: tessellated by :mod:`fixturekit.cad`, then checked and welded as a mesh."""
    from .cad import read_cad

    if face_ids is not None:
        raise ConfigError(f"{label}: face_ids are for meshes; a {fmt.upper()} file carries its own B-rep faces")
    cad = CadConfig() if cad is None else cad
    if not isinstance(cad, CadConfig):
        raise ConfigError(f"cad must be a CadConfig, got {type(cad).__name__}")
    model = read_cad(data, fmt, label, units=units, linear_rtol=cad.linear_rtol, angular_deg=cad.angular_deg)
    notes = [f"read as {fmt.upper()} ({len(model.surfaces)} B-rep faces, file unit {model.file_units or 'not given'})"]
    part = _assemble(model.vertices, model.faces, None, label=label, name=path.name, path=str(path),
                     units=units, sha256=hashlib.sha256(data).hexdigest(), notes=notes, face_ids=model.face_ids,
                     quiet_merge=True)
    log.debug("loaded %s: %d triangles, %d B-rep faces, %d bodies", path.name, part.n_triangles,
              len(model.surfaces), part.n_bodies)
    return dataclasses.replace(part, surfaces=model.surfaces, file_units=model.file_units)


def _check_units(units: str) -> None:
    if units not in UNITS:
        raise ConfigError(f"units must be one of {', '.join(UNITS)}, got {units!r}")


# -- checks and repair -------------------------------------------------------------------------

def _assemble(vertices: np.ndarray, faces: np.ndarray, stored_normals: np.ndarray | None, *,
              label: str, name: str, path: str | None, units: str, sha256: str,
              notes: list[str], face_ids: np.ndarray | None = None, quiet_merge: bool = False) -> Part:
    """Check and repair; ``face_ids`` (one per input triangle) follow the triangles kept.

    ``quiet_merge``: welding is expected (a CAD tessellation has one vertex set per face), so it
    is not reported as a repair.

    Why one long function: each check and repair feeds the next one's mesh (merge, degenerate and
    duplicate triangles, orientation, bodies) and adds to the same warnings, in that order.
    """
    repairs: list[str] = []
    warns: list[str] = []
    if vertices.ndim != 2 or vertices.shape[1] != 3 or faces.ndim != 2 or faces.shape[1] != 3:
        raise PartError(f"{label}: the mesh does not consist of 3D triangles")
    if len(faces) == 0:
        raise PartError(f"{label}: the file holds no triangles")
    if faces.min() < 0 or faces.max() >= len(vertices):
        raise PartError(f"{label}: a triangle refers to a vertex that does not exist")
    finite = np.isfinite(vertices).all(axis=1)
    if not finite.all():
        raise PartError(f"{label}: {int((~finite).sum())} vertices have non-finite coordinates (NaN or inf)")
    biggest = float(np.abs(vertices).max())
    if biggest > MAX_COORDINATE:
        raise PartError(f"{label}: a coordinate of magnitude {biggest:.3g} exceeds {MAX_COORDINATE:.0e} "
                        "(corrupt file?)")
    if stored_normals is not None:
        zero = int(np.sum(np.abs(stored_normals).sum(axis=1) == 0))
        if zero:
            repairs.append(f"{zero} stored facet normals were zero: all normals are recomputed from the winding")

    with np.errstate(all="ignore"):
        mesh = trimesh.Trimesh(vertices=vertices, faces=faces, process=False, validate=False)
        n_v = len(mesh.vertices)
        mesh.merge_vertices()
        if len(mesh.vertices) < n_v and not quiet_merge:
            repairs.append(f"merged {n_v - len(mesh.vertices)} coincident vertices")

        diagonal0 = float(np.linalg.norm(mesh.extents))
        f = mesh.faces
        triangles = mesh.vertices[f]
        doubled = np.linalg.norm(np.cross(triangles[:, 1] - triangles[:, 0],
                                          triangles[:, 2] - triangles[:, 0]), axis=1)
        degenerate = ((f[:, 0] == f[:, 1]) | (f[:, 1] == f[:, 2]) | (f[:, 0] == f[:, 2])
                      | ~(doubled > 2 * (DEGENERATE_RTOL * diagonal0) ** 2))
        if degenerate.all():
            raise PartError(f"{label}: no triangle has a non-zero area")
        keep = ~degenerate
        unique = np.zeros(len(f), dtype=bool)
        unique[trimesh.grouping.unique_rows(np.sort(f, axis=1))[0]] = True
        duplicate = keep & ~unique
        keep &= unique
        if degenerate.any():
            repairs.append(f"dropped {int(degenerate.sum())} degenerate (zero-area) triangles")
        if duplicate.any():
            repairs.append(f"dropped {int(duplicate.sum())} duplicate triangles")
        if not keep.all():
            mesh.update_faces(keep)
            mesh.remove_unreferenced_vertices()
            if face_ids is not None:
                face_ids = face_ids[keep]

        n_bodies, body_warnings, flipped = _orient(mesh)
    repairs.extend(flipped)
    warns.extend(body_warnings)

    edge_counts = np.bincount(np.asarray(mesh.edges_unique_inverse).reshape(-1))
    open_edges = int(np.sum(edge_counts == 1))
    shared = int(np.sum(edge_counts > 2))
    watertight = open_edges == 0 and shared == 0 and bool(mesh.is_winding_consistent)
    if not watertight:
        warns.append(f"mesh is not watertight ({open_edges} open edges, {shared} edges shared by more "
                     "than two triangles): inside and outside, volume and contact normals are unreliable")
    if n_bodies > 1:
        warns.append(f"mesh has {n_bodies} separate bodies: they are treated as one rigid workpiece")

    extents = np.asarray(mesh.extents, dtype=np.float64)
    diagonal = float(np.linalg.norm(extents))
    size_mm = diagonal * UNITS[units]
    low, high = PLAUSIBLE_DIAGONAL_MM
    if not low <= size_mm <= high:
        hint = "larger" if size_mm < low else "smaller"
        warns.append(f"units look wrong: the part is {diagonal:.4g} {units} across (bounding-box diagonal); "
                     f"if it was exported in {hint} units, give them with --units")
    extents.flags.writeable = False
    log.debug("%s: %s", label, "; ".join(notes + repairs))
    return Part(mesh=mesh, name=name, path=path, units=units, sha256=sha256, n_bodies=n_bodies,
                warnings=tuple(warns), diagonal=diagonal, repairs=tuple(repairs),
                n_triangles=len(mesh.faces), area=float(mesh.area),
                volume=float(mesh.volume) if watertight else float("nan"), extents=extents,
                watertight=watertight, face_ids=_frozen(face_ids))


def _frozen(ids: np.ndarray | None) -> np.ndarray | None:
    if ids is None:
        return None
    ids = np.array(ids, dtype=np.int64)
    ids.flags.writeable = False
    return ids


def _orient(mesh: trimesh.Trimesh) -> tuple[int, list[str], list[str]]:
    """Make the winding consistent and outward per body (in place on the loader's own copy).

    Returns the number of bodies, warnings and repair notes.
    """
    before = mesh.face_normals.copy()
    consistent = bool(mesh.is_winding_consistent)
    labels = trimesh.graph.connected_component_labels(mesh.face_adjacency, node_count=len(mesh.faces))
    n_bodies = int(labels.max()) + 1
    trimesh.repair.fix_winding(mesh)
    trimesh.repair.fix_inversion(mesh, multibody=True)
    cavity = _nest_cavities(mesh, labels, n_bodies) if n_bodies > 1 else np.zeros(0, dtype=np.int64)
    # per body: the minority of flipped triangles were wound against their neighbours; a
    # majority flipped means the body was inside out
    flipped = np.einsum("ij,ij->i", before, mesh.face_normals) < 0
    k = np.bincount(labels, weights=flipped, minlength=n_bodies)
    size = np.bincount(labels, minlength=n_bodies)
    rewound = int(np.minimum(k, size - k).sum()) if not consistent else 0
    outward = np.ones(n_bodies, dtype=bool)
    outward[cavity] = False
    inverted = int(np.sum((k > size - k) & outward))
    warns: list[str] = []
    notes: list[str] = []
    if rewound:
        warns.append(f"repaired winding: {rewound} triangles were wound against their neighbours")
    if inverted:
        notes.append(f"turned {inverted} inside-out bodies outward")
    if len(cavity):
        notes.append(f"{len(cavity)} closed bodies lie inside another and are oriented as internal cavities")
    return n_bodies, warns, notes


def _nest_cavities(mesh: trimesh.Trimesh, labels: np.ndarray, n_bodies: int) -> np.ndarray:
    """Orient closed bodies nested an odd number of times as cavities; return their labels."""
    none = np.zeros(0, dtype=np.int64)
    if n_bodies > MAX_NESTING_BODIES:
        return none
    bodies = [np.flatnonzero(labels == b) for b in range(n_bodies)]
    shells = [mesh.submesh([idx], append=True, repair=False) for idx in bodies]
    if not all(s.is_watertight for s in shells):
        return none
    probes = np.array([s.vertices[0] for s in shells])
    depth = np.zeros(n_bodies, dtype=int)
    for j, shell in enumerate(shells):
        inside = shell.contains(probes)
        inside[j] = False
        depth += inside
    cavity = np.flatnonzero(depth % 2 == 1)
    if len(cavity):
        flip = np.zeros(len(mesh.faces), dtype=bool)
        flip[np.concatenate([bodies[b] for b in cavity])] = True
        faces = mesh.faces.copy()
        faces[flip] = faces[flip][:, ::-1]
        mesh.faces = faces
    return cavity
