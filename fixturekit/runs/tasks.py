"""What a worker runs: :func:`study_task` (one part, one configuration, its report files, a plain
record), :func:`portable_task` (the same with the part's bytes in and the files out, for an engine
whose workers share no filesystem with the client) and the record's verdict line.

:mod:`fixturekit.runs.batch` re-exports these; the runner there commits what they return."""

from __future__ import annotations

import json
import logging
import math
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pandas as pd

from .._shared.files import atomic_write_bytes
from ..config import StudyConfig
from ..errors import ConfigError, PartError, SolverFailed
from .engines import failed_record
from .store import ASSETS

__all__ = ["FIXTURE_FIELDS", "TOP_LAYOUTS", "fixture_figures", "portable_task", "study_task", "verdict_line"]

log = logging.getLogger(__name__)

#: record fields copied from a study's ``summary["counts"]`` (record name: counts name)
_COUNT_FIELDS = {"faces": "faces", "candidates": "candidates", "layouts": "layouts_evaluated",
                 "force_closure": "force_closure", "ranked": "ranked"}


def study_task(part_path: str, config_dict: dict, out_dir: str, assets: str = "inline",
               seed_layouts: list | None = None) -> dict[str, Any]:
    """Study one part and write its report; the one function every engine runs.

    Parameters
    ----------
    part_path : str
        The part file.
    config_dict : dict
        ``StudyConfig.to_dict()`` of the configuration (plain data: it crosses processes).
    out_dir : str
        Existing folder the report files are written into.
    assets : str
        ``"inline"`` (report.html holds its viewer script) or a folder shared by the reports of
        a batch (see :func:`fixturekit.report.write_report`).
    seed_layouts : list of dict, optional
        Warm-start layouts (contacts rows with ``layout_id, contact, x, y, z``), see
        :func:`fixturekit.run_study`.

    Returns
    -------
    dict
        A plain record: ``status`` ("ok" | "failed"), ``error`` (one line, "" when ok),
        ``error_kind`` ("part" | "config" | "internal" | None), ``part``, ``counts`` (the
        summary's counts), ``faces``, ``candidates``, ``layouts``, ``force_closure``,
        ``n_force_closure``, ``ranked``, ``best_p``, ``best_layout_id``, ``best_safety_factor``
        (None when no layout is ranked), the rank-1 fixture's :data:`FIXTURE_FIELDS`
        (:func:`fixture_figures` of the summary.json written), ``seconds`` (wall clock of the study
        and the report) and ``report`` (path of report.html). Never raises for a bad part or
        configuration.
    """
    try:
        # imported here, in the worker: the parent never needs cvxpy or fcl. The first task of a
        # worker pays for the imports; they are not part of its ``seconds``
        from ..report import write_report
        from ..study.pipeline import run_study
    except Exception as exc:  # a broken installation fails every task with the same line
        return {**failed_record(f"internal error: cannot import the study: {type(exc).__name__}: {exc}"),
                "part": Path(part_path).name, "seconds": 0.0}
    t0 = time.perf_counter()
    try:
        config = StudyConfig.from_dict(config_dict)
        seeds = pd.DataFrame(seed_layouts) if seed_layouts else None
        result = run_study(part_path, config, seed_layouts=seeds)
        paths = write_report(result, out_dir, assets=assets)
    except PartError as exc:
        record = failed_record(str(exc), "part")
    except ConfigError as exc:
        record = failed_record(str(exc), "config")
    except SolverFailed as exc:  # a broken solver: its own one line, like any tool failure
        record = failed_record(str(exc))
    except Exception as exc:  # a bug must fail this part, not the batch
        log.debug("study of %s failed", part_path, exc_info=True)
        record = failed_record(f"internal error: {type(exc).__name__}: {exc}")
    else:
        summary = result.summary
        # the fixture's figures as the part's summary.json holds them (in the report's unit)
        written = json.loads(Path(paths["summary"]).read_text(encoding="utf-8"))
        counts = dict(summary.get("counts", {}))
        best = summary.get("best") or {}
        record = {"status": "ok", "error": "", "error_kind": None, "counts": counts,
                  **{name: counts.get(src) for name, src in _COUNT_FIELDS.items()},
                  "n_force_closure": counts.get("force_closure"),
                  "best_p": best.get("p"), "best_layout_id": best.get("layout_id"),
                  "best_safety_factor": best.get("safety_factor"),
                  "top_layouts": _top_layouts(result), "verdict": verdict_line(summary), **fixture_figures(written),
                  "report": str(paths.get("report", Path(out_dir) / "report.html"))}
    record["part"] = Path(part_path).name
    record["seconds"] = time.perf_counter() - t0
    return record


#: the rank-1 fixture's figures a record carries (:func:`fixture_figures`), in batch.csv's order
FIXTURE_FIELDS = ("locates", "buildable", "build_reason", "elements", "clamp_force", "position_error", "length_unit")


def fixture_figures(summary: dict) -> dict[str, Any]:
    """What a fixture engineer reads first about a part, from its summary.json.

    The figures are rank 1's, as ``summary["best"]`` (its row of layouts.csv) and
    ``summary["hardware"]["rank_1"]`` hold them.

    Returns
    -------
    dict
        ``locates``: "locates" or "does not locate" (locator rank 6 or less), "" without a ranked
        layout or a locating analysis; ``buildable``: True or False (``hardware.rank_1``), None
        without a catalogue; ``build_reason``: why not, short ("contact 2: no free grid hole within
        reach of an element that fits"), "" when built; ``elements``: the built fixture's catalogue
        elements (None if not built); ``clamp_force``: the least total clamp preload that holds
        every load case, N (None if none holds); ``position_error``: the worst position error for
        the locator tolerance, in ``length_unit`` (the summary's report unit).
    """
    best = summary.get("best") or {}
    hardware = summary.get("hardware") or None
    built = (hardware or {}).get("rank_1")
    if hardware and built is None and best:
        # a summary from before rank_1 was recorded: built iff the plate transform is given
        built = {"buildable": hardware.get("transform") is not None, "reason": ""}

    def number(value):
        return float(value) if isinstance(value, (int, float)) and math.isfinite(value) else None

    rank = number(best.get("locating_rank"))
    return {
        "locates": "" if rank is None else ("locates" if rank == 6 else "does not locate"),
        "buildable": None if built is None else bool(built["buildable"]),
        "build_reason": "" if built is None else str(built.get("reason") or ""),
        "elements": int(hardware["elements"]) if built and built["buildable"] and hardware.get("elements") else None,
        "clamp_force": number(best.get("min_clamp_force")),
        "position_error": number(best.get("position_error")),
        "length_unit": str(summary.get("report_units") or summary.get("units") or ""),
    }


def verdict_line(summary: dict) -> str:
    """The first line of a study's verdict: ``summary["verdict"]``, or, without one, the best p in
    words ("best p = 0.0772, safety factor 13 (layout 4)") or why there is none."""
    verdict = summary.get("verdict")
    if isinstance(verdict, str) and verdict.strip():
        return verdict.strip().splitlines()[0]
    best = summary.get("best") or {}
    return _best_words(best.get("p"), best.get("layout_id"), (summary.get("counts") or {}).get("layouts_evaluated"))


def _best_words(p, layout_id, evaluated) -> str:
    if p is None or not math.isfinite(float(p)):
        among = f" among {int(evaluated)} evaluated" if evaluated is not None else ""
        return f"no accessible force-closure layout{among}"
    safety = f", safety factor {1 / float(p):.3g}" if float(p) > 0 else ""
    layout = f" (layout {int(layout_id)})" if layout_id is not None else ""
    return f"best p = {float(p):.3g}{safety}{layout}"


#: ranked layouts a record carries (their contacts), the warm starts a sweep passes on
TOP_LAYOUTS = 3


def _top_layouts(result) -> list[dict]:
    """The contacts (layout_id, contact, x, y, z) of a study's best ranked layouts, as plain rows."""
    ranked = result.ranked.head(TOP_LAYOUTS)
    rows = result.contacts[result.contacts["layout_id"].isin(ranked["layout_id"])]
    return [{"layout_id": int(r.layout_id), "contact": int(r.contact), "x": float(r.x), "y": float(r.y),
             "z": float(r.z)} for r in rows.itertuples()]


def portable_task(task: Callable[..., dict], name: str, data: bytes, config_dict: dict,
                  seeds: list | None = None) -> dict[str, Any]:
    """``task`` on a worker that shares no filesystem with the client: bytes in, files out.

    The part's bytes are written under its own name into a temporary folder of the worker,
    ``task`` writes its report files into another, and the record comes back with them:
    ``files`` (path relative to the study folder -> bytes) and ``asset_files`` (the shared
    ``assets/`` folder's files). The temporary folders are removed; the client writes the files
    (:func:`fixturekit.runs.batch.run_jobs`). Nothing here names a path of the client.
    """
    with tempfile.TemporaryDirectory(prefix="fixturekit-task-") as tmp:
        root = Path(tmp)
        part = root / "part" / Path(name).name
        part.parent.mkdir()
        part.write_bytes(data)
        out, assets = root / ".staging", root / ASSETS       # siblings, as in the client's folder
        out.mkdir()
        args = (str(part), config_dict, str(out), str(assets)) + ((seeds,) if seeds else ())
        try:
            record = dict(task(*args))
        except Exception as exc:  # a task's own failure is data
            record = failed_record(f"internal error: {type(exc).__name__}: {exc}")
        record["files"] = _read_tree(out) if record.get("status") == "ok" else {}
        record["asset_files"] = _read_tree(assets) if record.get("status") == "ok" else {}
        if "report" in record:
            record["report"] = "report.html"
    return record


def _read_tree(folder: Path) -> dict[str, bytes]:
    if not folder.is_dir():
        return {}
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def _write_files(folder: Path, files: dict[str, bytes], *, keep_same: bool = False) -> None:
    """Write a task's returned files under ``folder`` (``keep_same``: skip files already identical)."""
    for rel, data in files.items():
        target = folder / rel
        if Path(rel).is_absolute() or ".." in Path(rel).parts:
            raise ValueError(f"task returned a file outside its folder: {rel!r}")
        if keep_same and target.is_file() and target.read_bytes() == data:
            continue
        target.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_bytes(target, data)
