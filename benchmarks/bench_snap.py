"""Benchmark of the default study's snapping stage: the fast paths against the code they replaced.

Snapping (:func:`fixturekit.study.snapping.snap_fixtures`) places the best fixtures on the
baseplate grid and refines each snapped one towards a lighter clamping: thousands of
:func:`fixturekit.hardware.placing.snap_points` calls and clamp-force LPs. Two paths are timed on
the same inputs, in the same process, one after the other (``--repeat`` times each, alternating,
the least CPU time kept):

- **reference**: ``snap_points`` one element at a time (``tests/placing_reference.py``, the code
  before it was vectorised over elements) and the clamp LPs through ``scipy.optimize.linprog``
  (:func:`fixturekit.closure.lp.linprog_reference`);
- **fast**: the package as it is (every element that fits a contact at once; SciPy's HiGHS called
  on the LP's arrays).

The inputs are a default study's own: the study runs once with ``snap_fixtures`` wrapped, which
keeps its arguments (each catalogue's call), and both paths then snap those again. The snapped
layouts of both paths must be the same: the placements (each snapped layout's key and plate
transform), the contacts and every array of the scored records, bit for bit. The stage's CPU
seconds per path and their ratio are printed per part; so are the calls the stage makes.

Usage::

    python benchmarks/bench_snap.py [--part parts/block_pocket_holes.stl ...] [--repeat 2] [--out FILE.json]

Writes ``benchmarks/results/snap.json``.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import platform
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

from placing_reference import snap_points_reference  # noqa: E402

import fixturekit  # noqa: E402
from fixturekit.closure import lp  # noqa: E402
from fixturekit.config import StudyConfig  # noqa: E402
from fixturekit.hardware import placing  # noqa: E402
from fixturekit.study import pipeline, snapping  # noqa: E402

PARTS = ("parts/block_pocket_holes.stl", "parts/l_bracket.stl", "parts/ingot.stl", "parts/jar.stl")


@contextlib.contextmanager
def reference_paths():
    """The code the fast paths replaced, for the ``with`` block."""
    saved = placing.snap_points, snapping.snap_points, lp.HighsSolver.solve_arrays
    placing.snap_points = snapping.snap_points = snap_points_reference
    lp.HighsSolver.solve_arrays = lambda self, *args: lp.linprog_reference(*args)
    try:
        yield
    finally:
        placing.snap_points, snapping.snap_points, lp.HighsSolver.solve_arrays = saved


@contextlib.contextmanager
def counting():
    """Counts of snap_points calls and clamp LPs in the ``with`` block: a dict filled on exit."""
    counts = {"snap_points": 0, "clamp_lps": 0}
    saved = placing.snap_points, snapping.snap_points, lp.HighsSolver.solve_arrays
    snap, solve = saved[0], saved[2]

    def snap_counted(*args, **kwargs):
        counts["snap_points"] += 1
        return snap(*args, **kwargs)

    def solve_counted(self, *args):
        counts["clamp_lps"] += 1
        return solve(self, *args)

    placing.snap_points = snapping.snap_points = snap_counted
    lp.HighsSolver.solve_arrays = solve_counted
    try:
        yield counts
    finally:
        placing.snap_points, snapping.snap_points, lp.HighsSolver.solve_arrays = saved


def snap_inputs(path: str, config: StudyConfig) -> list[tuple]:
    """A default study's snap_fixtures arguments, one tuple per call (one per catalogue)."""
    calls = []
    original = pipeline.snap_fixtures

    def kept(*args):
        calls.append(args)
        return original(*args)

    pipeline.snap_fixtures = kept
    try:
        fixturekit.run_study(path, config)
    finally:
        pipeline.snap_fixtures = original
    return calls


def _arrays(obj) -> dict:
    """The numpy arrays of a dataclass (nested one level), by field name."""
    out = {}
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if isinstance(value, np.ndarray):
            out[f.name] = value
        elif dataclasses.is_dataclass(value):
            out.update({f"{f.name}.{k}": v for k, v in _arrays(value).items()})
    return out


def same_snap(a, b) -> bool:
    """Whether two snap_fixtures results are the same, bit for bit."""
    (rec_a, placed_a), (rec_b, placed_b) = a, b
    if (rec_a is None) != (rec_b is None) or list(placed_a) != list(placed_b):
        return False
    if not all(np.array_equal(placed_a[k], placed_b[k]) for k in placed_a):
        return False
    if rec_a is None:
        return True
    arrays_a = {**_arrays(rec_a[0]), **{f"contacts.{k}": v for k, v in _arrays(rec_a[1]).items()}}
    arrays_b = {**_arrays(rec_b[0]), **{f"contacts.{k}": v for k, v in _arrays(rec_b[1]).items()}}
    return arrays_a.keys() == arrays_b.keys() and all(
        np.array_equal(arrays_a[k], arrays_b[k], equal_nan=arrays_a[k].dtype.kind == "f") for k in arrays_a)


def timed(calls: list[tuple]):
    """The snap_fixtures results of ``calls`` and their CPU and wall seconds."""
    cpu, wall = time.process_time(), time.perf_counter()
    out = [snapping.snap_fixtures(*args) for args in calls]
    return out, time.process_time() - cpu, time.perf_counter() - wall


def bench_part(path: str, repeat: int) -> dict:
    config = StudyConfig(units="mm")
    calls = snap_inputs(str(ROOT / path), config)
    best = {"reference": (np.inf, np.inf), "fast": (np.inf, np.inf)}
    results = {}
    for _ in range(repeat):
        for mode in ("reference", "fast"):
            with reference_paths() if mode == "reference" else contextlib.nullcontext():
                results[mode], cpu, wall = timed(calls)
            best[mode] = min(best[mode], (cpu, wall))
    with counting() as counts:
        timed(calls)
    same = all(same_snap(a, b) for a, b in zip(results["reference"], results["fast"], strict=True))
    return {
        "part": path,
        "snap_calls": len(calls),
        "snapped_layouts": sum(0 if r[0] is None else len(r[0][0]) for r in results["fast"]),
        **counts,
        "reference_cpu_s": best["reference"][0], "fast_cpu_s": best["fast"][0],
        "reference_wall_s": best["reference"][1], "fast_wall_s": best["fast"][1],
        "speedup_cpu": best["reference"][0] / best["fast"][0],
        "same_result": same,
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--part", action="append", help="a part file relative to the repository, mm (repeatable; "
                        "default: the four example parts)")
    parser.add_argument("--repeat", type=int, default=2, help="timed runs of each path (the least CPU time is kept)")
    parser.add_argument("--out", type=Path, default=HERE / "results" / "snap.json")
    args = parser.parse_args(argv)
    rows = []
    print(f"{'part':34s} {'snaps':>6s} {'LPs':>6s} {'ref CPU s':>10s} {'fast CPU s':>10s} {'ratio':>6s}  same")
    for path in args.part or PARTS:
        row = bench_part(path, args.repeat)
        rows.append(row)
        print(f"{row['part']:34s} {row['snap_points']:6d} {row['clamp_lps']:6d} {row['reference_cpu_s']:10.2f} "
              f"{row['fast_cpu_s']:10.2f} {row['speedup_cpu']:6.2f}  {row['same_result']}")
    total_ref = sum(r["reference_cpu_s"] for r in rows)
    total_fast = sum(r["fast_cpu_s"] for r in rows)
    print(f"{'all':34s} {'':6s} {'':6s} {total_ref:10.2f} {total_fast:10.2f} {total_ref / total_fast:6.2f}  "
          f"{all(r['same_result'] for r in rows)}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"python": platform.python_version(), "machine": platform.machine(),
                                    "fixturekit": fixturekit.__version__, "repeat": args.repeat,
                                    "speedup_cpu": total_ref / total_fast, "runs": rows}, indent=2) + "\n")
    return 0 if all(r["same_result"] for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
