"""Small picklable task functions for the batch machinery's tests (not collected by pytest).

They stand in for :func:`fixturekit.runs.batch.study_task` with the same signature and record shape,
so the engines, the store and the runner can be tested in seconds, independently of the study.
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from pathlib import Path


def digest_task(part_path: str, config_dict: dict, out_dir: str, assets: str = "inline") -> dict:
    """A deterministic 'study': counts and p derived from the file's bytes and mu.

    A file starting with ``bad`` fails as a malformed part; ``crash`` kills the worker process;
    ``slow`` sleeps 0.5 s. Writes report.html and summary.json into ``out_dir``.
    """
    t0 = time.perf_counter()
    data = Path(part_path).read_bytes()
    if data.startswith(b"bad"):
        return {"status": "failed", "error": f"{Path(part_path).name}: malformed part", "error_kind": "part",
                "part": Path(part_path).name, "seconds": time.perf_counter() - t0}
    if data.startswith(b"crash"):
        os._exit(3)
    if data.startswith(b"slow"):
        time.sleep(0.5)
    h = int(hashlib.sha256(data).hexdigest()[:8], 16)
    mu = float(config_dict["mu"])
    best_p = (h % 1000) / 1000.0 / (1.0 + mu)
    record = {"status": "ok", "error": "", "error_kind": None, "part": Path(part_path).name,
              "counts": {"faces": len(data), "ranked": h % 7}, "faces": len(data), "candidates": h % 50,
              "layouts": h % 300, "force_closure": h % 11, "n_force_closure": h % 11, "ranked": h % 7,
              "best_p": best_p, "best_layout_id": h % 97, "best_safety_factor": 1 / best_p if best_p else None,
              "report": str(Path(out_dir) / "report.html")}
    out = Path(out_dir)
    (out / "summary.json").write_text(json.dumps({"part": Path(part_path).name, "mu": mu, "pid": os.getpid()}))
    (out / "report.html").write_text("<!DOCTYPE html><title>r</title>")
    record["seconds"] = time.perf_counter() - t0
    return record


def raising_task(part_path: str, config_dict: dict, out_dir: str, assets: str = "inline") -> dict:
    """A task with a bug: always raises."""
    raise RuntimeError(f"boom on {Path(part_path).name}")


def pid_task(part_path: str, config_dict: dict, out_dir: str, assets: str = "inline") -> dict:
    """Which process ran the task (for the engines' tests)."""
    time.sleep(0.2)
    return {"status": "ok", "error": "", "pid": os.getpid(), "part": Path(part_path).name}


def sleep_task(part_path: str, config_dict: dict, out_dir: str, assets: str = "inline") -> dict:
    """Note this worker's pid in ``out_dir``, then work for a minute (for kill tests)."""
    (Path(out_dir) / f"{os.getpid()}.pid").write_text(part_path)
    time.sleep(60)
    return {"status": "ok", "error": "", "pid": os.getpid()}


def seeding_digest_task(part_path: str, config_dict: dict, out_dir: str, assets: str = "inline",
                        seed_layouts=None) -> dict:
    """:func:`digest_task` that also returns its best layout's contacts (so a sweep warm-starts)."""
    record = digest_task(part_path, config_dict, out_dir, assets)
    record["top_layouts"] = [{"layout_id": 1, "contact": k, "x": float(k), "y": 0.0, "z": 0.0} for k in range(4)]
    return record


def fixture_digest_task(part_path: str, config_dict: dict, out_dir: str, assets: str = "inline") -> dict:
    """:func:`digest_task` for a scheme study: its summary.json also holds the rank-1 fixture's
    figures ("best": locator rank, clamp force, position error; the catalogue build: every other
    part built, the others not, with a reason), and the record carries them as ``study_task``
    does, read back from that file."""
    from fixturekit.runs.tasks import fixture_figures

    record = digest_task(part_path, config_dict, out_dir, assets)
    if record["status"] != "ok":
        return record
    h = int(hashlib.sha256(Path(part_path).read_bytes()).hexdigest()[:8], 16)
    built = h % 2 == 0
    summary = {"part": Path(part_path).name, "units": "mm", "report_units": "mm", "counts": {"ranked": 3},
               "best": {"p": record["best_p"], "layout_id": record["best_layout_id"],
                        "locating_rank": 6.0 if (h >> 8) % 2 else 5.0, "position_error": (h % 997) / 1000 + 1e-4,
                        "min_clamp_force": 100 + h % 500 + 0.3125},
               "hardware": {"catalog": "c.toml", "transform": [[1.0, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
                            if built else None, "elements": 7 + h % 3 if built else None,
                            "rank_1": {"buildable": built, "reason": "" if built else
                                       "contact 2: no free grid hole within reach of an element that fits"}}}
    path = Path(out_dir) / "summary.json"
    path.write_text(json.dumps(summary))
    record.update(fixture_figures(json.loads(path.read_text())))
    return record
