"""Batch studies: many parts, one configuration, in parallel, resumable.

``fixturekit batch PART... --out DIR`` studies every part into ``DIR/<folder>/`` (the report
files of :func:`fixturekit.report.write_report`), then writes ``DIR/batch.csv`` (one row per part,
columns :data:`BATCH_COLUMNS`) and ``DIR/index.html`` linking every report. The reports share one
copy of the 3-D viewer's script in ``DIR/assets/`` (each report.html refers to
``../assets/...``): copy a report folder together with ``assets/`` to view it elsewhere.

- Tasks are coarse: :func:`study_task` runs one part with one configuration inside a worker and
  returns a plain record; workers build their own FCL and CVXPY objects.
- Results are committed to the :class:`~fixturekit.runs.store.ResultStore` of ``DIR`` by this (the
  parent) process only, so a rerun skips finished work, and a run killed at any moment is finished
  by the next one with nothing lost and nothing repeated (see :mod:`fixturekit.runs.store`).
- A bad part (missing, unreadable, malformed) is a failed row with its one-line error; the batch
  goes on. A worker that crashes fails its part ("internal error: ..."), not the batch.
- Folders are named from the file stem (``bracket.stl`` -> ``bracket/``); parts that share a stem
  get the first 8 hex digits of their content hash appended (``bracket-1f2e3d4c/``). Two paths
  with identical bytes are one task and share one folder.

This module raises and returns; the ``fixturekit batch`` command around it (bars, exit status)
is :mod:`fixturekit.cli.batch`. The pages are drawn by :mod:`fixturekit.report.batch_page`.
"""

from __future__ import annotations

import hashlib
import logging
import os
import re
import shutil
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from .. import __version__
from .._shared.files import atomic_write_text
from ..config import StudyConfig
from ..errors import ConfigError
from ..progress import Progress
from ..report.batch_page import index_html
from .engines import Engine, failed_record, make_engine
from .store import ASSETS, ResultStore, TaskKey, canonical_json, config_sha256, file_sha256
from .tasks import FIXTURE_FIELDS, _best_words, _write_files, portable_task, study_task

__all__ = ["BATCH_COLUMNS", "Job", "LogProgress", "check_paths", "is_url", "local_out", "make_job", "open_engine",
           "portable_task", "publish", "rows_frame", "run_batch", "run_jobs", "run_on_engine", "study_task"]

log = logging.getLogger(__name__)

#: columns of batch.csv, in order: then the rank-1 fixture's figures from the part's summary.json
#: (:func:`fixturekit.runs.tasks.fixture_figures`: locates, buildable, build_reason, elements,
#: clamp_force N, position_error and its length_unit)
BATCH_COLUMNS = ["part", "path", "status", "error", "faces", "candidates", "layouts", "force_closure",
                 "ranked", "best_p", "best_layout_id", "verdict", "seconds", "cached", "report", "thumbnail",
                 *FIXTURE_FIELDS]


#: names a study folder may not take (the batch's and sweep's own files)
_RESERVED = {"batch.csv", "index.html", "sweep.csv", "sweep.html", ".fixturekit", ASSETS}



# -- output folders that are fsspec URLs --------------------------------------------------------


def is_url(out_dir: str | os.PathLike) -> bool:
    """True for an fsspec URL (``s3://bucket/run``, ``memory://x``); False for a local path or file://."""
    text = os.fspath(out_dir)
    return isinstance(text, str) and "://" in text and not text.startswith("file://")


def local_out(out_dir: str | os.PathLike) -> tuple[Path, str | None]:
    """The local folder a run writes into, and the URL it is published to (None: the folder itself).

    For a URL, the folder is a cache on this machine (``$FIXTUREKIT_CACHE``, default
    ``~/.cache/fixturekit/runs``) named from the URL: the results store stays there, on the client,
    so a rerun to the same URL resumes.
    """
    text = os.fspath(out_dir)
    if not is_url(text):
        return Path(text.removeprefix("file://")), None
    try:
        import fsspec
    except ImportError:  # pragma: no cover - fsspec comes with dask
        raise ConfigError(f"--out {text}: a URL needs the fsspec package (pip install fsspec)") from None
    try:
        fsspec.core.url_to_fs(text)
    except (ImportError, ValueError) as exc:
        raise ConfigError(f"--out {text}: {exc}") from None
    cache = Path(os.environ.get("FIXTUREKIT_CACHE") or Path.home() / ".cache" / "fixturekit" / "runs")
    return cache / hashlib.sha256(text.encode()).hexdigest()[:16], text


def publish(folder: Path, url: str) -> int:
    """Copy a run's folder to ``url`` (fsspec), without the store and staging folders; returns files copied."""
    import fsspec

    fs, root = fsspec.core.url_to_fs(url)
    n = 0
    for path in sorted(folder.rglob("*")):
        rel = path.relative_to(folder)
        if not path.is_file() or rel.parts[0] == ".fixturekit" or rel.parts[0].startswith(".staging"):
            continue
        target = f"{root.rstrip('/')}/{rel.as_posix()}"
        fs.makedirs(target.rsplit("/", 1)[0], exist_ok=True)
        fs.pipe_file(target, path.read_bytes())
        n += 1
    log.info("published %d file(s) to %s", n, url)
    return n


# -- jobs and the runner shared by batch and sweep ----------------------------------------------


@dataclass
class Job:
    """One part x one configuration, as the parent sees it.

    ``stem`` is the preferred folder name; ``extra`` holds columns the caller adds to the row
    (a sweep's parameters). ``key`` is None when the part file cannot be read (``error`` says why).
    """

    path: str
    config_dict: dict
    stem: str
    extra: dict = field(default_factory=dict)
    key: TaskKey | None = None
    error: str = ""
    folder: str | None = None
    #: warm-start layouts for the study (contacts rows: layout_id, contact, x, y, z), or None
    seeds: list | None = None

    @property
    def part(self) -> str:
        return Path(self.path).name


def make_job(path: str | os.PathLike, config_dict: dict, *, stem: str | None = None,
             extra: dict | None = None, seeds: list | None = None) -> Job:
    """A :class:`Job` with its key (the part's content hash), or its read error.

    ``seeds`` (warm-start layouts, as contacts rows) are part of the key: a seeded study is
    another task than the same study without them; so is the content of a catalogue file the
    configuration names (``hardware.catalog``).
    """
    path = str(path)
    job = Job(path, config_dict, stem or Path(path).stem, dict(extra or {}), seeds=seeds or None)
    p = Path(path)
    try:
        if p.is_dir():
            raise IsADirectoryError
        part_sha = file_sha256(p)
    except FileNotFoundError:
        job.error = f"{path}: no such file"
    except IsADirectoryError:
        job.error = f"{path}: is a folder, not a part file"
    except OSError as exc:
        job.error = f"{path}: cannot read ({exc.strerror or exc})"
    else:
        identity = config_dict if not job.seeds else {"config": config_dict, "seed_layouts": job.seeds}
        catalog = _catalog_sha256(config_dict)
        if catalog:  # an edited catalogue is another task, though its path is the same
            identity = {"study": identity, "catalog_sha256": catalog}
        job.key = TaskKey(part_sha, config_sha256(identity), __version__)
    return job


def _catalog_sha256(config_dict: dict) -> str:
    """sha256 of the catalogue file a configuration names ("" for the shipped one or an unreadable
    file, whose task then fails with the catalogue's own error)."""
    path = (config_dict.get("hardware") or {}).get("catalog")
    if not path:
        return ""
    try:
        return file_sha256(path)
    except OSError:
        return ""


def _safe_name(stem: str) -> str:
    name = re.sub(r"[^A-Za-z0-9._=+,-]+", "_", stem).strip("._ ")[:80] or "part"
    return f"{name}-part" if name.lower() in _RESERVED else name


def _assign_folders(jobs: Sequence[Job], store: ResultStore) -> None:
    """Give every readable job a folder, stable across reruns (see the module notes).

    A folder owned by a store row of a key outside this run may be taken over (the same part
    studied before with other settings); a file or folder that no row owns (the user's own) is
    never touched.
    """
    owned = store.folders()
    taken = {p.name for p in store.out_dir.iterdir() if p.name not in owned}
    by_key: dict[TaskKey, str] = {}
    for job in jobs:  # a key that already owns a folder keeps it
        if job.key is not None and job.key not in by_key:
            row = store.get(job.key)
            if row is not None and row["folder"] is not None:
                by_key[job.key] = row["folder"]
                taken.add(row["folder"])
    for job in jobs:
        if job.key is None:
            continue
        if job.key not in by_key:
            base = _safe_name(job.stem)
            name, n = base, 1
            if name in taken:
                base = name = f"{base}-{job.key.part_sha256[:8]}"
            while name in taken:
                n += 1
                name = f"{base}-{n}"
            taken.add(name)
            by_key[job.key] = name
        job.folder = by_key[job.key]


def _row(job: Job, record: dict, cached: bool) -> dict[str, Any]:
    ok = record.get("status") == "ok"
    row = {"part": job.part, "path": job.path, "status": record.get("status", "failed"),
           "error": record.get("error") or ""}
    for name in ("faces", "candidates", "layouts", "force_closure", "ranked", "best_p", "best_layout_id"):
        row[name] = record.get(name) if ok else None
    # a record from before the fixture's figures were recorded has none (empty cells)
    for name in FIXTURE_FIELDS:
        row[name] = record.get(name) if ok else None
    # a record from before verdicts were recorded: the same words from its best p
    row["verdict"] = (record.get("verdict") or _best_words(record.get("best_p"), record.get("best_layout_id"),
                                                           record.get("layouts"))) if ok else ""
    row["seconds"] = record.get("seconds")
    row["cached"] = cached
    row["report"] = f"{job.folder}/report.html" if ok and job.folder else ""
    row["thumbnail"] = f"{job.folder}/thumbnail.png" if ok and job.folder else ""
    return {**job.extra, **row}


class LogProgress:
    """Plain log lines with counts and an ETA (for logs and pipes, where a bar would garble)."""

    def __init__(self) -> None:
        self.t0 = time.monotonic()
        self.computed = 0

    def __call__(self, done: int, total: int, row: dict) -> None:
        """One line per finished part (``row``: the progress ``info`` of a batch or sweep)."""
        if not row["cached"] and row["seconds"] is not None:  # a task ran (not a read error)
            self.computed += 1
        elapsed = time.monotonic() - self.t0
        eta = ""
        if self.computed and done < total:
            eta = f", ETA {_duration(elapsed / self.computed * (total - done))}"
        what = _progress_words(row)
        seconds = f", {row['seconds']:.1f} s" if row["seconds"] is not None else ""
        log.info("[%d/%d] %s: %s%s, %s%s%s", done, total, row.get("variant") or row["part"], row["status"],
                 " (cached)" if row["cached"] else "", what, seconds, eta)


def _progress_words(row: dict) -> str:
    """A finished part in a few words: a scheme study's fixture ("locates, clamps 304 N, buildable
    (9 elements)"), a grasp study's best p, or the error."""
    if row["status"] != "ok":
        return row["error"]
    if row.get("locates") or row.get("buildable") is not None:
        words = [row.get("locates") or "locating not analysed"]
        force = row.get("clamp_force")
        words.append(f"clamps {force:.0f} N" if force is not None else "does not hold")
        if row.get("buildable") is True:
            words.append(f"buildable ({row['elements']} elements)" if row.get("elements") else "buildable")
        elif row.get("buildable") is False:
            words.append("not buildable" + (f" ({row['build_reason']})" if row.get("build_reason") else ""))
        return ", ".join(words)
    if row["best_p"] is None:  # the verdict's first words say why ("No fixture found: no 3-2-1 layout")
        return ": ".join(str(row.get("verdict") or "no accessible force-closure layout").split(": ")[:2])
    return f"best p {row['best_p']:.4g}"


def _duration(seconds: float) -> str:
    seconds = round(seconds)
    return f"{seconds // 60} min {seconds % 60:02d} s" if seconds >= 60 else f"{seconds} s"


def run_jobs(jobs: Sequence[Job], store: ResultStore, engine: Engine, *,
             task: Callable[..., dict] = study_task,
             progress: Progress | None = None, stage: str = "batch") -> list[dict[str, Any]]:
    """Run the unfinished jobs on ``engine``, committing each result to ``store``.

    Parameters
    ----------
    jobs : sequence of Job
    store : ResultStore
        The output folder's store; finished jobs are served from it (``cached`` True).
    engine : Engine
    task : callable
        ``task(part_path, config_dict, out_dir, assets) -> record``, module-level (it is pickled);
        ``assets`` is the output folder's shared ``assets`` folder.
    progress : callable, optional
        ``progress(done, total, info)`` after every job (:mod:`fixturekit.progress`): ``info`` is
        the job's row plus ``"stage"``.
    stage : str
        The progress stage's name (``"batch"``, ``"sweep"``).

    Returns
    -------
    list of dict
        One row per job, in the order of ``jobs`` (columns :data:`BATCH_COLUMNS` plus ``extra``).
    """
    _assign_folders(jobs, store)
    rows: list[dict | None] = [None] * len(jobs)
    total, done = len(jobs), 0
    waiting: dict[TaskKey, list[int]] = {}

    def report(i: int, row: dict) -> None:
        nonlocal done
        rows[i] = row
        done += 1
        if progress is not None:
            progress(done, total, {**row, "stage": stage})

    for i, job in enumerate(jobs):
        if job.key is None:
            report(i, _row(job, failed_record(job.error, "part"), cached=False))
            continue
        row = store.finished(job.key)
        if row is not None:
            if row["path"] != job.path:
                store.touch_path(job.key, job.path)
            report(i, _row(job, row["record"], cached=True))
        else:
            waiting.setdefault(job.key, []).append(i)
    staging: dict[TaskKey, Path] = {key: store.new_staging() for key in waiting}
    portable = getattr(engine, "portable", False)
    tasks = _portable_tasks(jobs, waiting, task) if portable else _tasks(jobs, waiting, staging, store)
    if tasks:
        log.info("%d task(s) to run on %d worker(s), %d done before", len(tasks), engine.workers, done)
    results = engine.map_unordered(portable_task if portable else task, tasks)
    while waiting:
        try:
            key, record = next(results)
        except StopIteration:
            break
        except Exception as exc:  # the engine itself broke (a lost cluster): fail what is left
            log.error("the %s engine failed: %s: %s", type(engine).__name__, type(exc).__name__, exc)
            lost = failed_record(f"internal error: engine failed: {type(exc).__name__}: {exc}")
            for key in list(waiting):
                for i in waiting.pop(key):
                    report(i, _row(jobs[i], lost, cached=False))
            break
        if portable:
            record = _unpack(record, staging[key], store.out_dir / ASSETS)
        _commit(store, key, jobs[waiting[key][0]], record, staging[key])
        for i in waiting.pop(key):
            report(i, _row(jobs[i], record, cached=False))
    store.recover()  # nothing in flight now: any staging entry left is an orphan
    return [r for r in rows if r is not None]


def _tasks(jobs: Sequence[Job], waiting: dict[TaskKey, list[int]], staging: dict[TaskKey, Path],
           store: ResultStore) -> list[tuple[TaskKey, tuple]]:
    """One engine task per unfinished key: ``(key, (part, config_dict, staging folder, assets))``."""
    # absolute paths: a worker may run in another folder (or on another machine, same file system)
    assets = str((store.out_dir / ASSETS).resolve())
    tasks = [(key, (os.path.abspath(jobs[idx[0]].path), jobs[idx[0]].config_dict, str(staging[key].resolve()),
                    assets) + ((jobs[idx[0]].seeds,) if jobs[idx[0]].seeds else ()))
             for key, idx in waiting.items()]
    # biggest files first: a long study started last would leave the other workers idle at the end
    tasks.sort(key=lambda task: -_size(task[1][0]))
    return tasks


def _portable_tasks(jobs: Sequence[Job], waiting: dict[TaskKey, list[int]],
                    task: Callable[..., dict]) -> list[tuple[TaskKey, tuple]]:
    """One :func:`portable_task` per unfinished key: the part's name and bytes, no path."""
    tasks = []
    for key, idx in waiting.items():
        job = jobs[idx[0]]
        data = Path(job.path).read_bytes()
        tasks.append((key, (task, job.part, data, job.config_dict) + ((job.seeds,) if job.seeds else ())))
    tasks.sort(key=lambda t: -len(t[1][2]))
    return tasks


def _unpack(record: dict, staging: Path, assets: Path) -> dict:
    """Write a portable task's files into its staging folder and ``assets/``; the record without them."""
    record = dict(record)
    files, asset_files = record.pop("files", {}) or {}, record.pop("asset_files", {}) or {}
    try:
        _write_files(staging, files)
        _write_files(assets, asset_files, keep_same=True)
    except (OSError, ValueError) as exc:
        return failed_record(f"internal error: cannot write the task's files: {exc}")
    if record.get("status") == "ok":
        record["report"] = str(staging / "report.html")
    return record


def _commit(store: ResultStore, key: TaskKey, job: Job, record: dict, staging: Path) -> None:
    """Record a finished task; an ok one's staged report folder becomes the job's folder."""
    ok = record.get("status") == "ok"
    if not ok:
        _discard(staging)
    store.commit(key, part=job.part, path=job.path, folder=job.folder if ok else None,
                 config_json=canonical_json(job.config_dict), record=record, staging=staging if ok else None)
    if ok:
        store.promote(key)


def _size(path: str) -> int:
    try:
        return os.path.getsize(path)
    except OSError:
        return 0


def _discard(path: Path) -> None:
    shutil.rmtree(path, ignore_errors=True)


# -- batch --------------------------------------------------------------------------------------


def rows_frame(rows: list[dict], columns: Sequence[str]):
    """Rows as a DataFrame with batch.csv's dtypes (nullable Int64 counts, float p and seconds)."""

    table = pd.DataFrame(rows, columns=list(columns))
    for name in ("faces", "candidates", "layouts", "force_closure", "ranked", "best_layout_id"):
        table[name] = pd.array(table[name], dtype="Int64")
    table["best_p"] = pd.to_numeric(table["best_p"], errors="coerce").astype("float64")
    table["seconds"] = pd.to_numeric(table["seconds"], errors="coerce").astype("float64")
    table["cached"] = table["cached"].astype(bool)
    for name in ("elements",):
        if name in table:
            table[name] = pd.array(table[name], dtype="Int64")
    for name in ("clamp_force", "position_error"):
        if name in table:
            table[name] = pd.to_numeric(table[name], errors="coerce").astype("float64")
    if "buildable" in table:
        table["buildable"] = pd.array(table["buildable"], dtype="boolean")
    for name in ("part", "path", "status", "error", "report", "verdict", "thumbnail", "locates", "build_reason",
                 "length_unit"):
        if name in table:
            table[name] = table[name].fillna("").astype(str)
    return table


def check_paths(paths: Sequence[str | os.PathLike], name: str = "paths") -> list[str]:
    """The part paths as strings, each file once (ConfigError for none or a non-path, naming ``name``)."""
    if isinstance(paths, (str, os.PathLike)):
        paths = [paths]
    paths = list(paths)
    if not paths:
        raise ConfigError(f"{name} must list at least one part file")
    out, seen = [], set()
    for p in paths:
        if not isinstance(p, (str, os.PathLike)):
            raise ConfigError(f"{name} must be file paths, got {type(p).__name__}")
        real = os.path.realpath(p)
        if real not in seen:  # the same file named twice is one part
            seen.add(real)
            out.append(str(p))
    return out


def open_engine(engine: str | Engine, workers: int | None, scheduler: str | None) -> tuple[Engine, bool]:
    """The engine to run on, and whether the caller owns it (must close it)."""
    if isinstance(engine, Engine):
        return engine, False
    return make_engine(engine, workers=workers, scheduler=scheduler), True


def run_on_engine(jobs: Sequence[Job], store: ResultStore, engine: str | Engine, workers: int | None,
                  scheduler: str | None, *, task: Callable[..., dict], progress: Progress | None,
                  stage: str = "batch") -> list[dict]:
    """Run the jobs on the named engine (opened and closed here) or on a given one (left open)."""
    eng, own = open_engine(engine, workers, scheduler)
    try:
        return run_jobs(jobs, store, eng, task=task, progress=progress or LogProgress(), stage=stage)
    finally:
        if own:
            eng.close()


def run_batch(paths: Sequence[str | os.PathLike], out_dir: str | os.PathLike, config=None, *,
              workers: int | None = None, engine: str | Engine = "local", scheduler: str | None = None,
              progress: Progress | None = None, task: Callable[..., dict] = study_task):
    """Study every part into ``out_dir``; resumable (finished parts are not run again).

    Parameters
    ----------
    paths : sequence of path
        Part files. A file named twice is studied once.
    out_dir : path
        Output folder (created): one study folder per part, ``batch.csv``, ``index.html``.
    config : StudyConfig, optional
        The configuration of every study (default ``StudyConfig()``).
    workers : int, optional
        Worker processes (default: one per core).
    engine : "local" or "dask" or Engine
        Where the tasks run (see :mod:`fixturekit.runs.engines`).
    scheduler : str, optional
        Dask scheduler address or scheduler file; None with ``engine="dask"`` starts a local cluster.
    progress : callable, optional
        ``progress(done, total, info)`` after every part (:mod:`fixturekit.progress`; ``info`` is
        the part's row with ``stage="batch"``); default: one log line per part (INFO).
    task : callable
        The per-task function (default :func:`study_task`); tests inject small ones.

    Returns
    -------
    pandas.DataFrame
        The rows of ``batch.csv``, one per part in the order given (columns :data:`BATCH_COLUMNS`).

    Raises
    ------
    ConfigError
        Bad arguments, an unusable output folder, another run in the same folder, an unreachable
        scheduler.
    """
    config = StudyConfig() if config is None else config
    if not isinstance(config, StudyConfig):
        raise ConfigError(f"config must be a StudyConfig, got {type(config).__name__}")
    paths = check_paths(paths)
    out, url = local_out(out_dir)
    config_dict = config.to_dict()
    jobs = [make_job(p, config_dict) for p in paths]
    with ResultStore(out) as store:
        rows = run_on_engine(jobs, store, engine, workers, scheduler, task=task, progress=progress)
        table = rows_frame(rows, BATCH_COLUMNS)
        atomic_write_text(out / "batch.csv", table.to_csv(index=False), tmp_dir=store.tmp_dir)
        atomic_write_text(out / "index.html", index_html(table, config_dict, version=__version__),
                          tmp_dir=store.tmp_dir)
    if url is not None:
        publish(out, url)
    n_failed = int((table["status"] != "ok").sum())
    log.info("batch: %d part(s), %d ok, %d failed, %d cached; %s", len(table), len(table) - n_failed,
             n_failed, int(table["cached"].sum()), f"{url}/index.html" if url else out / "index.html")
    return table
