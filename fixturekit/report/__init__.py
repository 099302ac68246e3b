"""Reports: a study's files and page, a batch's index page, a sweep's page.

A study's report is layouts.csv, contacts.csv, faces.csv, summary.json and report.html
(:func:`write_report`; the page is :mod:`.html`). A batch's index.html is :mod:`.batch_page`, a
sweep's sweep.html :mod:`.sweep_page`; the three pages share :mod:`.style`.

Writers only write: :func:`write_report` takes a finished study result and puts its tables on
disk, each file by the one atomic writer (:mod:`fixturekit._shared.files`: temporary file, fsync,
rename, one file mode), so an interrupted run leaves the previous file or the new one, never a
half-written one.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

from .._shared.files import atomic_write_bytes, atomic_write_text
from ..access.fixels import export_assembly, fixture_assembly
from .html import VIEWER_FILE, asset_relative, render_report, viewer_asset_bytes
from .scene import BuiltFixture, built_fixture
from .thumbnail import thumbnail_png
from .units import report_view
from .writers import (
    CONTACT_COLUMNS,
    FACE_COLUMNS,
    LAYOUT_COLUMNS,
    faces_for_csv,
    read_contacts,
    read_faces,
    read_layouts,
    write_json,
    write_table,
    written_layouts,
)

logger = logging.getLogger(__name__)

__all__ = [
    "CONTACT_COLUMNS",
    "FACE_COLUMNS",
    "FIXTURE_FILES",
    "LAYOUT_COLUMNS",
    "REPORT_FILES",
    "SOLIDS_FILE",
    "read_contacts",
    "read_faces",
    "read_layouts",
    "write_report",
]

#: the fixture assembly of the rank-1 layout (part plus fixel bodies), written when one exists
FIXTURE_FILES = {"fixture_glb": "fixture-best.glb", "fixture_stl": "fixture-best.stl"}

#: the rank-1 fixture's baseplate and elements as CAD primitives (hardware.assembly), when it was built
SOLIDS_FILE = "fixture-solids.json"

#: the files a report folder always holds, by key of :func:`write_report`'s result
REPORT_FILES = {
    "layouts": "layouts.csv",
    "contacts": "contacts.csv",
    "faces": "faces.csv",
    "summary": "summary.json",
    "report": "report.html",
    "thumbnail": "thumbnail.png",
}

_NEEDED = ("part", "faces", "config", "layouts", "contacts", "faces_table", "summary")


def _write_best_fixture(result, out: Path, built: BuiltFixture | None) -> dict[str, Path]:
    """The rank-1 fixture as one assembly, GLB and STL (nothing if no rank 1): the part with the
    plate and the catalogue elements where the study built it (``built``), else the part and its fixels."""
    ranked = result.layouts[result.layouts["rank"] == 1]
    if ranked.empty:
        for name in FIXTURE_FILES.values():  # a rerun must not leave an old layout's assembly
            (out / name).unlink(missing_ok=True)
        return {}
    if built is not None:
        scene = built.assembly
    else:
        contacts = result.contacts[result.contacts["layout_id"] == int(ranked["layout_id"].iloc[0])]
        scene = fixture_assembly(result.part.mesh, contacts[["x", "y", "z"]].to_numpy(float),
                                 contacts[["nx", "ny", "nz"]].to_numpy(float), result.config)
    return {key: export_assembly(scene, out / name) for key, name in FIXTURE_FILES.items()}


def write_report(result, out_dir: str | Path, *, assets: str | Path = "inline",
                 all_layouts: bool | None = None) -> dict[str, Path]:
    """Write a study's report files into ``out_dir``, every length in ``config.report.units``.

    Why one long function: the files are written in one order (tables, summary, shop files, page),
    each removing what a rerun must not leave behind, and the page refers to them all.

    Parameters
    ----------
    result : StudyResult
        A finished study (``part``, ``faces``, ``config``, ``layouts``, ``contacts``,
        ``faces_table``, ``summary``).
    out_dir : str or Path
        Created if missing. Existing report files are replaced atomically.
    assets : "inline" or path
        ``"inline"`` (default) puts the 3-D viewer's script inside report.html. A folder (for a
        batch whose reports share it) receives ``model-viewer-umd.min.js`` once, and the page
        refers to it by a relative URL; the page then works offline as long as the folder stays
        beside it.
    all_layouts : bool, optional
        Write every evaluated layout to layouts.csv and contacts.csv (default:
        ``config.report.all_layouts``); otherwise they hold the layouts the report lists, and
        summary.json's "written" says how many of how many (:mod:`fixturekit.tables`).

    Returns
    -------
    dict of str to Path
        ``{"layouts", "contacts", "faces", "summary", "report", "thumbnail"}`` to the files written
        (thumbnail.png: a small picture of the rank-1 fixture, or of the part alone), plus
        ``"fixture_glb"`` and ``"fixture_stl"`` (for CAD: the part with the rank-1 layout's fixels,
        or, where the study built it, with the baseplate and the catalogue elements, in the part's
        frame) when an accessible force-closure layout exists, and ``"fixture"``, ``"bom"``, ``"setup"``
        (fixture.csv, bom.csv, setup.html: the rank-1 fixture in catalogue hardware) and ``"solids"``
        (fixture-solids.json: its plate and elements for CAD, :mod:`fixturekit.hardware.assembly`)
        when it was built.

    Raises
    ------
    ValueError
        ``result`` lacks a table or a table lacks a documented column, or ``assets`` is neither
        "inline" nor a folder path.
    """
    missing = [name for name in _NEEDED if not hasattr(result, name)]
    if missing:
        raise ValueError(f"result must be a StudyResult; it lacks {', '.join(missing)}")
    if not (assets == "inline" or isinstance(assets, Path) or (isinstance(assets, str) and assets)):
        raise ValueError(f"assets must be 'inline' or a folder path, got {assets!r}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {key: out / name for key, name in REPORT_FILES.items()}

    viewer_src = None
    if assets != "inline":
        assets_dir = Path(assets)
        assets_dir.mkdir(parents=True, exist_ok=True)
        bundle = viewer_asset_bytes()
        target = assets_dir / VIEWER_FILE
        if not target.is_file() or target.read_bytes() != bundle:
            atomic_write_bytes(target, bundle)
        viewer_src = asset_relative(out.resolve(), assets_dir.resolve())

    # one conversion at the boundary: every length the files and the page hold in the report's unit
    view = report_view(result)
    every = view.config.report.all_layouts if all_layouts is None else bool(all_layouts)
    keep = written_layouts(view.layouts, int(view.config.ranking.report_top), all_layouts=every)
    layouts = view.layouts[keep]
    contacts = view.contacts[view.contacts["layout_id"].isin(layouts["layout_id"])]
    summary = {**view.summary, "written": {"layouts": int(keep.sum()), "layouts_evaluated": len(keep),
                                           "all_layouts": every}}
    write_table(layouts, paths["layouts"], LAYOUT_COLUMNS, name="layouts")
    write_table(contacts, paths["contacts"], CONTACT_COLUMNS, name="contacts")
    write_table(faces_for_csv(view.faces_table), paths["faces"], FACE_COLUMNS, name="faces_table")
    write_json(summary, paths["summary"])
    # the rank-1 fixture as built: fixture-best.glb and the report's 3-D view show the same bodies
    built = built_fixture(view)
    paths.update(_write_best_fixture(view, out, built))
    # the batch index's picture of the rank-1 fixture (made here, in the worker, without a browser)
    atomic_write_bytes(paths["thumbnail"], thumbnail_png(view, built=built))
    # plate coordinates and catalogue sizes are mm by definition (hardware/): not converted
    shop = getattr(result, "shop", None)
    if shop is not None:
        # the rank-1 fixture in catalogue hardware: what the shop builds from
        for key, name in (("fixture", "fixture.csv"), ("bom", "bom.csv")):
            paths[key] = out / name
            atomic_write_text(paths[key], shop[key].to_csv(index=False, float_format="%.6g"))
        paths["setup"] = out / "setup.html"
        atomic_write_text(paths["setup"], shop["setup_html"])
    # the plate and elements as CAD primitives (the FreeCAD workbench's "Fixture hardware"); a rerun
    # that built nothing must not leave an old fixture's
    solids = out / SOLIDS_FILE
    if shop is not None and shop.get("solids") is not None:
        paths["solids"] = solids
        atomic_write_text(solids, json.dumps(shop["solids"]) + "\n")
    else:
        solids.unlink(missing_ok=True)
    # the page last: a folder whose report.html is new has new tables too
    atomic_write_text(paths["report"], render_report(view, viewer_src=viewer_src, built=built))
    logger.debug("report written to %s", out)
    return paths
