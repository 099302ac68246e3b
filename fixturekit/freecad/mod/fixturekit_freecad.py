"""fixturekit inside FreeCAD: study a solid, and bring the fixture's fixels into the document.

This module runs in FreeCAD's own Python (Debian's Python and numpy), which cannot import
fixturekit's numerical stack. It only exports the shape, runs the ``fixturekit`` command that
``fixturekit freecad install`` recorded (:mod:`fixturekit_freecad_command`) as a subprocess, reads
the files the study writes with the standard library's csv and json, and puts the solids that
:mod:`fixturekit_freecad_shapes` builds from them into the document: the rank-1 layout's fixels
(group "Fixture") and, when the study built it from catalogue hardware, the baseplate and its
elements (group "Fixture hardware", :func:`add_hardware`).

    import fixturekit_freecad as fk
    group = fk.study_object(doc.getObject("Body"), "/tmp/study", contacts=4, mu=0.3,
                            keep_free=["Face6"])
    group.p, group.SafetyFactor, group.Report
    fk.show_layout(group, 2)        # the rank-2 layout's fixels instead
    fk.check_fixels(group)          # after moving fixel solids: rescore them (fixturekit check)

Face names: FreeCAD's ``Face12`` is B-rep face index 11. The mesh handed to fixturekit carries
each triangle's B-rep index (MeshPart's segments follow the B-rep faces), so with ``--face-ids``
fixturekit face id 11 is ``Face12``. A fixturekit without ``--face-ids`` segments the mesh itself:
then a fixel's ``Face`` is the B-rep face nearest its contact, and a kept-free ``FaceN`` is sent
as the segmented faces matching it (planar faces only).

Errors: :class:`FixturekitError` carries the command's one-line message ("fixturekit: error: ...").
"""

from __future__ import annotations

import csv
import json
import math
import re
import struct
from pathlib import Path

import FreeCAD as App
import Part
from fixturekit_freecad_command import (
    MOD_DIR,
    SETTINGS_FILE,
    FixturekitError,
    command,
    command_flags,
    environment,
    run_fixturekit,
)
from fixturekit_freecad_shapes import (
    element_shape,
    fixel_pose,
    fixel_shape,
    nearest_face,
    onto_face,
    placement,
    plate_shape,
)

__all__ = ["MOD_DIR", "SETTINGS_FILE", "FixturekitError", "add_hardware", "check_fixels", "command", "environment",
           "export_part", "face_id", "face_name", "find_fixture", "finish_study", "fixel_shape", "open_report",
           "prepare_study", "show_layout", "study_object"]

#: what the study reads: "stl" (the mesh, with ``--face-ids`` when the command has it) or "step"
#: (the B-rep itself, once fixturekit reads STEP): the one switch between them
PART_FORMAT = "stl"
#: the group's name in the document, and its catalogue hardware's
GROUP_LABEL = "Fixture"
HARDWARE_LABEL = "Fixture hardware"
#: fixel colours by role (RGB 0..1); any other role gets LOCATOR_COLOUR
CLAMP_COLOUR = (0.86, 0.16, 0.16)
LOCATOR_COLOUR = (0.96, 0.58, 0.08)
#: catalogue hardware colours: the baseplate, locating elements, clamps
PLATE_COLOUR = (0.42, 0.47, 0.56)
ELEMENT_COLOURS = {"locator": (0.20, 0.42, 0.72), "clamp": (0.62, 0.12, 0.20)}
#: tessellation of the exported mesh: linear deflection relative to the bounding-box diagonal, and
#: angular deflection (radians; below fixturekit's 30-degree face-splitting angle)
LINEAR_RTOL = 5e-4
ANGULAR_DEFLECTION = 0.3
#: study options (keyword -> flag) that the study takes; any other keyword is sent as --its-name
_OPTION_FLAGS = {"contacts": "--contacts", "mu": "--mu", "scheme": "--scheme", "clamps": "--clamps",
                 "seed": "--seed", "cone_sides": "--cone-sides", "rank_by": "--rank-by",
                 "min_contacts": "--min-contacts", "baseplate": "--baseplate", "solver": "--solver",
                 "config": "--config"}
#: options that fix a layout's size: not for ``fixturekit check``
_STUDY_ONLY = ("contacts", "min_contacts", "rank_by", "scheme", "clamps")
#: the outputs of a study that this module reads
CONTACTS, LAYOUTS, SUMMARY, REPORT = "contacts.csv", "layouts.csv", "summary.json", "report.html"
#: the built rank-1 fixture's plate and elements (``fixturekit.hardware.assembly``), and its format
SOLIDS, SOLIDS_VERSION = "fixture-solids.json", 1


# -- face names ----------------------------------------------------------------------------------

def face_id(name) -> int:
    """fixturekit's face id of FreeCAD's face ``name``: ``"Face12"`` -> 11 (B-rep index)."""
    match = re.fullmatch(r"Face([1-9][0-9]*)", str(name).strip())
    if not match:
        raise FixturekitError(f"fixturekit: error: {name!r} is not a FreeCAD face name such as 'Face12'")
    return int(match.group(1)) - 1


def face_name(index: int) -> str:
    """FreeCAD's name of B-rep face ``index``: 11 -> ``"Face12"``."""
    return f"Face{int(index) + 1}"


# -- export --------------------------------------------------------------------------------------

def export_part(shape, folder) -> dict:
    """Write the shape as STEP, as a binary STL and its face ids (one B-rep index per triangle).

    Parameters
    ----------
    shape : Part.Shape
        In millimetres (FreeCAD's units), with at least one solid.
    folder : str or Path
        Created if needed.

    Returns
    -------
    dict
        ``step``, ``stl``, ``face_ids`` (paths) and ``triangles`` (count).
    """
    import MeshPart

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    paths = {"step": folder / "part.step", "stl": folder / "part.stl", "face_ids": folder / "part.face-ids.txt"}
    shape.exportStep(str(paths["step"]))
    diagonal = shape.BoundBox.DiagonalLength
    mesh = MeshPart.meshFromShape(Shape=shape, LinearDeflection=LINEAR_RTOL * diagonal,
                                  AngularDeflection=ANGULAR_DEFLECTION, Relative=False, Segments=True)
    points, facets = mesh.Topology
    ids = [-1] * len(facets)
    n_segments = mesh.countSegments()
    if n_segments != len(shape.Faces):
        raise FixturekitError(f"fixturekit: error: the mesh has {n_segments} segments for the shape's "
                              f"{len(shape.Faces)} faces")
    for face in range(n_segments):
        for facet in mesh.getSegment(face):
            ids[facet] = face
    if -1 in ids:
        raise FixturekitError("fixturekit: error: some triangles of the mesh belong to no B-rep face")
    with open(paths["stl"], "wb") as out:
        out.write(b"fixturekit_freecad".ljust(80, b" "))
        out.write(struct.pack("<I", len(facets)))
        for a, b, c in facets:
            out.write(struct.pack("<12fH", 0.0, 0.0, 0.0, *points[a], *points[b], *points[c], 0))
    paths["face_ids"].write_text("\n".join(map(str, ids)) + "\n", encoding="utf-8")
    return {**{k: str(v) for k, v in paths.items()}, "triangles": len(facets)}


def _part_args(paths: dict, part_format: str) -> tuple[list[str], bool]:
    """The part arguments of a study or check, and whether fixturekit's face ids are B-rep indices."""
    if part_format not in ("stl", "step"):
        raise FixturekitError(f"fixturekit: error: part_format must be 'stl' or 'step', got {part_format!r}")
    if part_format == "step":
        return [paths["step"]], True
    if "--face-ids" in command_flags("study"):
        return [paths["stl"], "--face-ids", paths["face_ids"]], True
    return [paths["stl"]], False


# -- options -------------------------------------------------------------------------------------

def _mm_outputs(command_name: str) -> list[str]:
    """Files in mm, FreeCAD's unit, whatever a configuration says (for a fixturekit that has the options)."""
    flags = command_flags(command_name)
    out = ["--report-units", "mm"] if "--report-units" in flags else []
    return out + (["--layouts-units", "mm"] if "--layouts-units" in flags else [])


def _flag_args(options: dict, command_name: str, *, optional: tuple = ()) -> list[str]:
    """``--flag value`` pairs for keyword options; a flag the command lacks is a FixturekitError,
    except for the ``optional`` keywords, which are left out then."""
    flags = command_flags(command_name)
    out: list[str] = []
    for key, value in options.items():
        if value is None:
            continue
        flag = _OPTION_FLAGS.get(key, "--" + key.replace("_", "-"))
        if key in optional and flag not in flags:
            continue
        if isinstance(value, bool):
            flag = flag if value else "--no-" + flag[2:]
            if flag not in flags:
                raise FixturekitError(f"fixturekit: error: fixturekit {command_name} has no {flag} option")
            out.append(flag)
            continue
        if flag not in flags:
            raise FixturekitError(f"fixturekit: error: fixturekit {command_name} has no {flag} option "
                                  f"(for {key}=); upgrade fixturekit or leave it out")
        for item in value if isinstance(value, (list, tuple)) else [value]:
            out += [flag, str(item)]
    return out


def _keep_free_args(keep_free, shape, paths: dict, brep_ids: bool) -> list[str]:
    """``--keep-free`` arguments: FreeCAD face names as fixturekit face ids, selectors and ids as given."""
    out: list[str] = []
    for item in [keep_free] if isinstance(keep_free, (str, int)) else list(keep_free or ()):
        if isinstance(item, str) and item.strip().startswith("Face"):
            index = face_id(item)
            if index >= len(shape.Faces):
                raise FixturekitError(f"fixturekit: error: keep-free {item}: the part has "
                                      f"{len(shape.Faces)} faces")
            ids = [index] if brep_ids else _segmented_faces_of(shape.Faces[index], item, paths)
            for i in ids:
                out += ["--keep-free", str(i)]
        else:
            out += ["--keep-free", str(item)]
    return out


def _segmented_faces_of(face, name: str, paths: dict) -> list[int]:
    """The faces fixturekit's own segmentation finds on B-rep ``face`` (without --face-ids)."""
    surface = face.Surface
    if not isinstance(surface, Part.Plane):
        raise FixturekitError(f"fixturekit: error: keep-free {name}: this fixturekit has no --face-ids, "
                              "so only planar faces can be kept free by name")
    folder = Path(paths["stl"]).parent / "segmented"
    run_fixturekit(["faces", paths["stl"], "--units", "mm", "--out", str(folder), "-q"])
    outward = face.normalAt(*_mid_parameters(face))
    origin = face.Vertexes[0].Point
    tol = 1e-4 * face.BoundBox.DiagonalLength + 1e-6
    found = []
    # the segmented planar faces in the face's plane, facing the same way (a face's centroid may lie
    # in one of its holes, so the plane decides; a second face in the same plane is kept free too)
    for row in _read_csv(folder / "faces.csv"):
        if row["kind"] != "planar" or not row["normal"].strip():
            continue
        n = App.Vector(*map(float, row["normal"].split()))
        c = App.Vector(*map(float, row["centroid"].split()))
        if n.dot(outward) > 0.999 and abs(outward.dot(c - origin)) <= tol:
            found.append(int(row["face_id"]))
    if not found:
        raise FixturekitError(f"fixturekit: error: keep-free {name}: fixturekit's faces do not match it")
    return found


def _mid_parameters(face):
    u0, u1, v0, v1 = face.ParameterRange
    return (u0 + u1) / 2, (v0 + v1) / 2


# -- reading a study's files ---------------------------------------------------------------------

def _read_csv(path) -> list[dict]:
    with open(path, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def _float(text, default=math.nan) -> float:
    try:
        return float(text)
    except (TypeError, ValueError):
        return default


def _ranked(out: Path) -> list[dict]:
    """layouts.csv's ranked rows, best first."""
    rows = [r for r in _read_csv(out / LAYOUTS) if r.get("rank", "").strip()]
    return sorted(rows, key=lambda r: _float(r["rank"]))


def _add_property(obj, kind: str, name: str, value, doc: str) -> None:
    if name not in obj.PropertiesList:
        obj.addProperty(kind, name, "Fixture", doc)
    setattr(obj, name, value)


def _colour(obj, colour: tuple) -> None:
    view = getattr(obj, "ViewObject", None)
    if view is not None:
        view.ShapeColor = colour


# -- the Fixture group ---------------------------------------------------------------------------

def find_fixture(doc=None, part=None):
    """The Fixture group of ``part`` (or the last one) in ``doc``; None when there is none."""
    doc = doc or App.ActiveDocument
    groups = [o for o in (doc.Objects if doc else []) if "StudyFolder" in o.PropertiesList]
    if part is not None:
        groups = [g for g in groups if g.Part == part]
    return groups[-1] if groups else None


def fixels_of(group) -> list:
    """The group's fixel solids, in contact order."""
    return sorted((o for o in group.Group if "Role" in o.PropertiesList), key=lambda o: o.Contact)


def study_object(obj, out_dir, *, keep_free=(), timeout=None, part_format=None, **options):
    """Study a solid with fixturekit and add its rank-1 fixture to the document as group "Fixture".

    Parameters
    ----------
    obj : App.DocumentObject
        An object with a solid ``Shape`` (a Part feature, a PartDesign body, an imported STEP).
    out_dir : str or Path
        The study's folder: the exported part (part.step, part.stl, part.face-ids.txt) and
        fixturekit's report (report.html, layouts.csv, contacts.csv, faces.csv, summary.json).
    keep_free : sequence of str or int
        Faces kept free for machining: FreeCAD names ("Face12"), fixturekit face ids, or
        selectors such as "+z".
    timeout : float, optional
        Seconds the study may take.
    part_format : {"stl", "step"}, optional
        What fixturekit reads (default :data:`PART_FORMAT`): "stl", the mesh with each
        triangle's B-rep face (``--face-ids``: the ids are FreeCAD's by construction), or "step",
        the B-rep itself (exact surfaces; fixturekit's face i is the i-th face OpenCASCADE reads
        back, FreeCAD's order too).
    **options
        ``contacts``, ``mu``, ``scheme``, ``clamps``, ``seed``, ``cone_sides``, ``rank_by``,
        ``min_contacts``, ``baseplate`` (bool), ``solver``, ``config``, and any other option of
        ``fixturekit study`` by its name (``--min-contacts`` is ``min_contacts``). An option the
        installed fixturekit lacks is a FixturekitError.

    Returns
    -------
    App.DocumentObjectGroup
        "Fixture": one Part solid per fixel of the rank-1 layout (properties Role, FaceId, Face,
        NormalForce, Contact), and on the group p, SafetyFactor, Report, Rank, Ranked, Status.
        A study without an accessible force-closure layout gives a group without fixels whose
        Status says so. When the study built its rank-1 fixture from catalogue elements (a
        scheme study), the group's Hardware is the "Fixture hardware" group of
        :func:`add_hardware`; else None.

    Raises
    ------
    FixturekitError
        A failed study, with the command's one-line error.
    """
    plan = prepare_study(obj, out_dir, keep_free=keep_free, part_format=part_format, **options)
    run_fixturekit([*plan["args"], "-q"], timeout=timeout)
    return finish_study(obj, plan)


def prepare_study(obj, out_dir, *, keep_free=(), part_format=None, **options) -> dict:
    """Everything before the study runs: the part exported, the command's arguments.

    Returns a plan for :func:`finish_study`: ``args`` (``fixturekit`` arguments of the study,
    without ``-q``, so that its progress lines come on stderr), ``out``, ``paths``, ``part_args``,
    ``brep_ids``, ``free_args`` and ``options``. The workbench runs ``command() + args`` in a
    QProcess (the GUI stays responsive and can cancel it); :func:`study_object` runs it here.
    Arguments and errors as :func:`study_object`.
    """
    shape = getattr(obj, "Shape", None)
    if shape is None or not shape.Solids:
        raise FixturekitError(f"fixturekit: error: {getattr(obj, 'Label', obj)} is not a solid")
    out = Path(out_dir).resolve()
    paths = export_part(shape, out)
    part_args, brep_ids = _part_args(paths, PART_FORMAT if part_format is None else part_format)
    option_args = _flag_args(options, "study")
    free_args = _keep_free_args(keep_free, shape, paths, brep_ids)
    part_args = [str(a) for a in part_args]
    args = [str(a) for a in ["study", *part_args, "--out", str(out), "--units", "mm", *_mm_outputs("study"),
                             *option_args, *free_args]]
    return {"args": args, "out": str(out), "paths": {k: str(v) for k, v in paths.items()}, "part_args": part_args,
            "brep_ids": brep_ids, "free_args": free_args, "options": options}


def finish_study(obj, plan: dict):
    """After the study of :func:`prepare_study` succeeded: the document's "Fixture" group (see
    :func:`study_object`)."""
    out, paths = Path(plan["out"]), plan["paths"]
    part_args, brep_ids, free_args, options = plan["part_args"], plan["brep_ids"], plan["free_args"], plan["options"]
    doc = obj.Document
    old = find_fixture(doc, obj)
    if old is not None:
        _remove(old)
    group = doc.addObject("App::DocumentObjectGroup", "Fixture")
    group.Label = GROUP_LABEL
    _add_property(group, "App::PropertyLink", "Part", obj, "the studied solid")
    _add_property(group, "App::PropertyString", "StudyFolder", str(out), "the study's folder")
    _add_property(group, "App::PropertyString", "StudyPart", paths["stl"], "the part file fixturekit read")
    _add_property(group, "App::PropertyStringList", "PartArgs", part_args, "how fixturekit reads the part")
    _add_property(group, "App::PropertyBool", "BrepFaceIds", brep_ids,
                  "fixturekit's face ids are B-rep indices (FaceId 11 is Face12)")
    _add_property(group, "App::PropertyString", "Options", json.dumps({**options, "keep_free": free_args}),
                  "the study's options (JSON)")
    _add_property(group, "App::PropertyString", "Report", str(out / REPORT), "the study's report")
    show_layout(group, 1)
    _add_property(group, "App::PropertyLink", "Hardware", add_hardware(doc, out),
                  "the rank-1 fixture in catalogue hardware (the Fixture hardware group), when it was built")
    doc.recompute()
    return group


def _remove(group) -> None:
    doc = group.Document
    hardware = group.Hardware if "Hardware" in group.PropertiesList else None
    for child in [*group.Group, *([*hardware.Group, hardware] if hardware is not None else [])]:
        doc.removeObject(child.Name)
    doc.removeObject(group.Name)


def add_hardware(doc, folder):
    """The study's built rank-1 fixture as group "Fixture hardware": the baseplate and its elements.

    Reads ``fixture-solids.json``, which a study writes when its rank-1 layout was realised with
    catalogue elements (a 3-2-1 or N-2-1 scheme). Every solid is built in plate coordinates (mm,
    the plate's top face at z = 0) and placed in the part's frame, the document's, by the inverse
    of summary.json's ``setup.transform``.

    Parameters
    ----------
    doc : App.Document
    folder : str or Path
        The study's folder.

    Returns
    -------
    App.DocumentObjectGroup or None
        None when the study built no fixture. Otherwise one Part solid for the plate (Label its
        catalogue id) and one per element, in contact order, Label'd with its catalogue id and
        grid hole ("FK-RB-25-15 C4"), with properties CatalogId, Hole, Role, Contact, Height and
        Reach (mm), Angle and Tilt (degrees).
    """
    path = Path(folder) / SOLIDS
    if not path.is_file():
        return None
    data = json.loads(path.read_text(encoding="utf-8"))
    if data.get("version") != SOLIDS_VERSION or data.get("units") != "mm":
        raise FixturekitError(f"fixturekit: error: {path}: format {data.get('version')!r} is not this workbench's "
                              f"({SOLIDS_VERSION}): install the workbench of the fixturekit that wrote it")
    where = placement(data["to_part"])
    group = doc.addObject("App::DocumentObjectGroup", "FixtureHardware")
    group.Label = HARDWARE_LABEL
    plate = doc.addObject("Part::Feature", "Baseplate")
    plate.Label = data["plate"]["id"]
    plate.Shape = plate_shape(data["plate"])
    plate.Placement = where
    _add_property(plate, "App::PropertyString", "CatalogId", data["plate"]["id"], "the catalogue id")
    _colour(plate, PLATE_COLOUR)
    group.addObject(plate)
    for item in data["elements"]:
        obj = doc.addObject("Part::Feature", "Element")
        obj.Label = f"{item['element']} {item['hole']}"
        obj.Shape = element_shape(item["pieces"])
        obj.Placement = where
        _add_property(obj, "App::PropertyString", "CatalogId", item["element"], "the catalogue id")
        _add_property(obj, "App::PropertyString", "Hole", item["hole"], "the grid hole it stands in")
        _add_property(obj, "App::PropertyString", "Role", item["role"], "locator or clamp")
        _add_property(obj, "App::PropertyInteger", "Contact", int(item["contact"]), "contact index in the layout")
        for name, doc_text in (("Height", "the contact's height above the plate (the setting), mm"),
                               ("Reach", "the contact's distance from the hole's centre, mm"),
                               ("Angle", "direction from the hole to the contact, degrees from the plate's +x")):
            _add_property(obj, "App::PropertyFloat", name, float(item[name.lower()]), doc_text)
        _add_property(obj, "App::PropertyFloat", "Tilt", float(item.get("tilt", 0.0)),
                      "a tilting head's push above horizontal, degrees (negative: down; 0: not tilted)")
        _colour(obj, ELEMENT_COLOURS.get(item["role"], ELEMENT_COLOURS["locator"]))
        group.addObject(obj)
    return group


def show_layout(group, rank: int = 1):
    """Replace the group's fixels with those of the layout ranked ``rank`` (1 is the best).

    Returns the group. A rank beyond the ranked layouts is a FixturekitError.
    """
    out = Path(group.StudyFolder)
    summary = json.loads((out / SUMMARY).read_text(encoding="utf-8"))
    ranked = _ranked(out)
    doc = group.Document
    for child in list(group.Group):
        doc.removeObject(child.Name)
    _add_property(group, "App::PropertyInteger", "Ranked", len(ranked), "accessible force-closure layouts")
    if not ranked:
        _add_property(group, "App::PropertyInteger", "Rank", 0, "rank of the layout shown")
        _add_property(group, "App::PropertyInteger", "LayoutId", -1, "layout_id of the layout shown")
        _add_property(group, "App::PropertyFloat", "p", math.nan, "stability index p (smaller is better)")
        _add_property(group, "App::PropertyFloat", "SafetyFactor", math.nan, "safety factor 1/p")
        _add_property(group, "App::PropertyString", "Status",
                      summary.get("note") or "no accessible force-closure layout", "the study's outcome")
        return group
    rank = int(rank)
    if not 1 <= rank <= len(ranked):
        raise FixturekitError(f"fixturekit: error: layout rank {rank} does not exist: the study ranked "
                              f"{len(ranked)} layouts")
    row = ranked[rank - 1]
    layout = int(row["layout_id"])
    _add_property(group, "App::PropertyInteger", "Rank", rank, "rank of the layout shown")
    _add_property(group, "App::PropertyInteger", "LayoutId", layout, "layout_id of the layout shown")
    _add_property(group, "App::PropertyFloat", "p", _float(row["p"]), "stability index p (smaller is better)")
    _add_property(group, "App::PropertyFloat", "SafetyFactor", _float(row["safety_factor"]),
                  "safety factor of force closure, 1/p")
    _add_property(group, "App::PropertyString", "Status", row.get("reason", "") or "OK", "the layout's verdict")
    contacts = [c for c in _read_csv(out / CONTACTS) if int(c["layout_id"]) == layout]
    tip = fixel_shape(summary["config"]["fixel"])
    shape = group.Part.Shape
    tolerance = 4 * LINEAR_RTOL * shape.BoundBox.DiagonalLength
    for c in sorted(contacts, key=lambda c: int(c["contact"])):
        point = tuple(float(c[k]) for k in ("x", "y", "z"))
        inward = tuple(float(c[k]) for k in ("nx", "ny", "nz"))
        role = c.get("role", "") or "locator"
        fid = int(c["face_id"])
        index = fid if group.BrepFaceIds and fid < len(shape.Faces) else nearest_face(shape, point)
        fixel = doc.addObject("Part::Feature", "Fixel")
        fixel.Label = f"Fixel{int(c['contact']) + 1} {role}"
        fixel.Shape = tip.copy()
        fixel.Placement = fixel_pose(onto_face(shape.Faces[index], point, tolerance), inward)
        _add_property(fixel, "App::PropertyString", "Role", role, "locator or clamp")
        _add_property(fixel, "App::PropertyInteger", "FaceId", fid, "fixturekit's face id of the contact")
        _add_property(fixel, "App::PropertyString", "Face", face_name(index), "FreeCAD's name of the contact face")
        _add_property(fixel, "App::PropertyFloat", "NormalForce", _float(c.get("normal_force")),
                      "normal force at the contact (per unit of total force, from the LP's dual)")
        _add_property(fixel, "App::PropertyInteger", "Contact", int(c["contact"]), "contact index in the layout")
        _colour(fixel, CLAMP_COLOUR if role.strip().lower() == "clamp" else LOCATOR_COLOUR)
        group.addObject(fixel)
    return group


def check_fixels(group, *, timeout=None) -> dict:
    """Rescore the group's fixels where they stand now, through ``fixturekit check``.

    Each fixel's contact is its placement's origin and its inward normal the placement's -z axis
    (moving or turning a fixel solid moves its contact). Writes ``check/`` in the study folder.

    Returns
    -------
    dict
        layouts.csv's row of the checked layout (status, category, p, safety_factor,
        min_clearance, reason, ...); also set on the group as CheckStatus, CheckP, CheckReason,
        CheckReport.
    """
    fixels = fixels_of(group)
    if not fixels:
        raise FixturekitError("fixturekit: error: the Fixture group has no fixels to check")
    folder = Path(group.StudyFolder) / "check"
    folder.mkdir(parents=True, exist_ok=True)
    given = folder / "given.csv"
    with open(given, "w", newline="", encoding="utf-8") as f:
        writer = csv.writer(f)
        writer.writerow(["layout_id", "contact", "x", "y", "z", "nx", "ny", "nz"])
        for i, fixel in enumerate(fixels):
            p = fixel.Placement.Base
            n = fixel.Placement.Rotation.multVec(App.Vector(0, 0, -1))
            writer.writerow([0, i, *(repr(v) for v in (p.x, p.y, p.z, n.x, n.y, n.z))])
    options = {k: v for k, v in json.loads(group.Options).items() if k not in _STUDY_ONLY}
    free_args = options.pop("keep_free", [])
    run_fixturekit(["check", *group.PartArgs, "--layouts", str(given), "--out", str(folder), "--units", "mm",
                    *_mm_outputs("check"), "-q", *_flag_args(options, "check", optional=("seed",)), *free_args],
                   timeout=timeout)
    row = _read_csv(folder / LAYOUTS)[0]
    forces = {int(c["contact"]): _float(c.get("normal_force")) for c in _read_csv(folder / CONTACTS)}
    for i, fixel in enumerate(fixels):
        fixel.NormalForce = forces.get(i, math.nan)
    _add_property(group, "App::PropertyString", "CheckStatus", row.get("status", ""), "status of the fixels as they stand")
    _add_property(group, "App::PropertyFloat", "CheckP", _float(row.get("p")), "p of the fixels as they stand")
    _add_property(group, "App::PropertyString", "CheckReason", row.get("reason", ""), "the check's verdict")
    _add_property(group, "App::PropertyString", "CheckReport", str(folder / REPORT), "the check's report")
    return row


def open_report(group, *, check: bool = False) -> str:
    """Open the study's report (or the last check's) in FreeCAD's web view; returns its URL."""
    path = Path(group.CheckReport if check else group.Report)
    if not path.is_file():
        raise FixturekitError(f"fixturekit: error: {path} does not exist")
    url = path.as_uri()
    import WebGui

    WebGui.openBrowser(url)
    return url
