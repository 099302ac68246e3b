"""Benchmark of the whole study: its time on every valid part, and the quality of its best layout.

Runs :func:`fixturekit.run_study` on every valid solid in ``tests/data/realparts`` (in the units it
was drawn in; ``soup.stl`` is an open surface that a study refuses) and on ``parts/*.stl``, in five
sections, each against a baseline measured in the same run:

1. **Time** at default settings: one row per part (triangles, faces, candidates, layouts
   evaluated, ranked layouts, best p, seconds per stage, total); the median and the slowest
   against the target of 30 s per part.
2. **Convergence** (budget and seed): the default study's best p against the best over seeds
   {0, 1, 2} with ``--scale`` (8) times the budget: ``search.max_layouts``, ``search.starts`` and
   ``search.refine_top`` all multiplied. Within when ``p_default <= p_ref + max(2% p_ref, 1e-3)``.
3. **Invariance**: each part rotated (0.7 rad about (1, 2, 3)) and moved (by (0.37, -0.21, 0.53)
   diagonals), written to a temporary binary STL in the same units; original and copy are
   studied with ``cone_sides = 16``. Equal when ``|p - p'| <= max(2% max(p, p'), 1e-3)``.
4. **Random baseline**: a seeded uniform sample of distinct m-subsets of the study's USABLE
   candidates (those whose per-candidate access is OK), as many as the default search
   evaluated, scored by the study's own evaluation (exact pruning, ray-shooting LP, per-layout
   access, ranking with the p_tie rule). Compared with the default study's best before the
   continuous refinement (its ``origin == "search"`` rows: the same discrete candidates) and after.
5. **Workers**: ``run_study(..., workers=2)`` against ``workers=1``, same run, each in a fresh
   process as ``fixturekit study`` runs (its imports before the clock, a 2-worker study's
   forkserver and workers inside it), on the ``--workers-parts`` (4) slowest parts of section 1
   (or, with ``--workers-only``, on every part selected, skipping sections 1-4), for the default
   study (the 3-2-1 fixture that ``fixturekit study`` runs; ``--workers-scheme free`` for the
   grasp search). It prints the speed-up per stage (the keys of summary.json's ``timings``) and in
   total, with the reason where a stage cannot gain (serial by nature, too small to hand off);
   the CPU seconds of every process of each study (what splitting costs in work, whatever the
   machine's load); the machine's own ceiling before and after (two busy loops one after the
   other and side by side on a study's workers: a shared machine, or a scheduler that gives each
   session a fixed share, gives less than 2x to anyone); and whether the two studies' layouts and
   contacts tables are the same: every non-float column identical, and the largest relative
   difference of the float columns (pieces run in other processes may change the last bits).

In every comparison of p, differences below 1e-3 (``ranking.p_tie``) count as equal: p saturates
at 0 and the ranking ties p <= p_tie, breaking ties by the Ferrari-Canny ``margin`` (larger
first). When both p are <= p_tie the margins of the two rank-1 layouts are also compared (within
2%): a secondary line, not a pass/fail on p.

Sections 2-5 raise ``search.max_seconds`` (to 10,000 s) on BOTH sides of each comparison, so only
the layout budget binds and the machine's load cannot cut a search short; section 1 is at the
true defaults (a default study whose search stopped on time is re-run with the raised limit for
sections 2 and 4, and says so). A small warm-up study first pays the one-time costs.

Usage::

    python benchmarks/bench_study.py [--part NAME ...] [--quick] [--no-convergence]
        [--no-invariance] [--no-random] [--no-workers] [--seeds 0,1,2] [--scale 8]
        [--workers-parts 4] [--workers-only] [--workers-scheme 3-2-1|free] [--max-layouts N]
        [--set NAME=VALUE ...] [--ceiling-loops N] [--out FILE.json]

Writes ``benchmarks/results/study.json``.
"""

from __future__ import annotations

import argparse
import csv
import itertools
import json
import math
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import trimesh

import fixturekit
from fixturekit import StudyConfig, run_study, score_layouts
from fixturekit.config import apply_sets, parse_sets
from fixturekit.errors import FixturekitError

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
REALPARTS = ROOT / "tests" / "data" / "realparts"
#: the valid solids among the real parts and the units they were drawn in (realparts/README.md)
with open(REALPARTS / "units.csv", newline="") as _f:
    REAL_UNITS = {row["file"]: row["units"] for row in csv.DictReader(_f)}
#: --quick: a representative subset (small and large, planar and curved, real and example)
QUICK = ("7_8ths_cube.stl", "featuretype.STL", "plate_holes.STL", "round.stl", "parts/flange.stl",
         "parts/l_bracket.stl")
TARGET_SECONDS = 30.0
STAGES = ("load", "segment", "candidates", "access", "search", "prune", "closure", "layout_access",
          "refine", "rank")
#: p differences below this count as equal (ranking.p_tie)
P_ABS = 1e-3
#: relative tolerance of p and margin comparisons
REL = 0.02
#: search.max_seconds of every quality comparison: only the layout budget binds
NO_TIME_LIMIT = 1e4
ROTATION_ANGLE, ROTATION_AXIS = 0.7, (1.0, 2.0, 3.0)
SHIFT_DIAGONALS = (0.37, -0.21, 0.53)


def parts() -> list[tuple[str, Path, str]]:
    """(label, path, units) of every part the benchmark runs on."""
    out = [(name, REALPARTS / name, units) for name, units in REAL_UNITS.items()
           if (REALPARTS / name).is_file()]
    out += [(f"parts/{p.name}", p, "mm") for p in sorted((ROOT / "parts").glob("*.stl"))]
    return out


# -- one study, its figures ----------------------------------------------------------------------

def _rank1(table) -> dict | None:
    """p, margin, layout id and origin of the rank-1 row of a ranked layouts table (None: none)."""
    ranked = table[table["rank"].notna()].sort_values("rank")
    if ranked.empty:
        return None
    row = ranked.iloc[0]
    margin = float(row["margin"]) if "margin" in row and np.isfinite(row["margin"]) else None
    return {"p": float(row["p"]), "margin": margin, "layout_id": int(row["layout_id"]),
            "origin": str(row["origin"]), "faces": str(row["faces"])}


def figures(result, wall: float) -> dict:
    """What the benchmark keeps of a study."""
    s = result.summary
    layouts = result.layouts
    search_rows = layouts[layouts["origin"] == "search"]
    return {
        "wall_s": wall,
        "triangles": s["counts"]["triangles"],
        "faces": s["counts"]["faces"],
        "candidates": s["counts"]["candidates"],
        "candidates_usable": s["counts"]["candidates_usable"],
        "combinations": s["counts"]["combinations"],
        "layouts_evaluated": s["counts"]["layouts_evaluated"],
        "search_layouts": len(search_rows),
        "layouts_scored": s["counts"]["layouts_scored"],
        "ranked": s["counts"]["ranked"],
        "best": _rank1(layouts),
        # the best of the discrete search alone (before the continuous refinement)
        "best_search": _rank1(search_rows),
        "best_p": None if s["best"] is None else s["best"]["p"],
        "strategy": s["search"]["strategy"],
        "stop": s["search"]["stop"],
        "refined": s["search"]["refined"],
        "timings": s["timings"],
    }


def study(path, config: StudyConfig, *, workers: int = 1, keep: bool = False):
    """One study's figures (or its error); with ``keep`` also the StudyResult (or None)."""
    t0 = time.perf_counter()
    try:
        result = run_study(path, config, workers=workers)
    except FixturekitError as exc:
        out = {"error": str(exc), "wall_s": time.perf_counter() - t0}
        return (out, None) if keep else out
    out = figures(result, time.perf_counter() - t0)
    return (out, result) if keep else out


def no_time_limit(config: StudyConfig) -> StudyConfig:
    return config.replace(**{"search.max_seconds": NO_TIME_LIMIT})


def scaled(config: StudyConfig, scale: int, seed: int) -> StudyConfig:
    sc = config.search
    return no_time_limit(config).replace(seed=seed, **{
        "search.max_layouts": sc.max_layouts * scale, "search.starts": sc.starts * scale,
        "search.refine_top": sc.refine_top * scale})


# -- comparisons ---------------------------------------------------------------------------------

def rank_key(best: dict | None) -> tuple:
    """The ranking's order of two rank-1 layouts (smaller is better): p up to p_tie, then margin."""
    if best is None:
        return (math.inf, math.inf, math.inf)
    margin = best["margin"] if best["margin"] is not None else -math.inf
    return (max(best["p"], P_ABS), -margin, best["p"])


def p_tol(p_ref: float) -> float:
    return max(REL * p_ref, P_ABS)


def not_worse(p: float | None, ref: float | None) -> bool | None:
    """p is no worse than ref, up to max(2% ref, 1e-3) (None when either is missing)."""
    if p is None or ref is None:
        return None
    return p <= ref + p_tol(ref)


def same_p(a: float | None, b: float | None) -> bool | None:
    if a is None or b is None:
        return None if a is None and b is None else False
    return abs(a - b) <= p_tol(max(a, b))


def margin_line(a: dict | None, b: dict | None) -> dict | None:
    """When both p tie at <= p_tie: the two margins and whether the first is within 2% of the second."""
    if a is None or b is None or a["p"] > P_ABS or b["p"] > P_ABS:
        return None
    ma, mb = a["margin"], b["margin"]
    within = None if ma is None or mb is None else ma >= mb - REL * abs(mb)
    return {"margin": ma, "margin_ref": mb, "within_2pct": within}


def margin_sym(a: dict | None, b: dict | None) -> dict | None:
    line = margin_line(a, b)
    if line and line["margin"] is not None and line["margin_ref"] is not None:
        ma, mb = line["margin"], line["margin_ref"]
        line["within_2pct"] = abs(ma - mb) <= REL * max(abs(ma), abs(mb))
    return line


# -- section 3: a moved copy ---------------------------------------------------------------------

def moved_copy(path: Path, folder: Path) -> Path:
    """The part rotated and moved (no repair: the same triangles), as a binary STL."""
    mesh = trimesh.load(str(path), force="mesh", process=False)
    transform = trimesh.transformations.rotation_matrix(ROTATION_ANGLE, ROTATION_AXIS)
    diagonal = float(np.linalg.norm(mesh.bounds[1] - mesh.bounds[0]))
    transform[:3, 3] = np.asarray(SHIFT_DIAGONALS) * diagonal
    mesh.apply_transform(transform)
    out = folder / f"moved_{path.stem}.stl"
    mesh.export(str(out), file_type="stl")
    return out


# -- section 4: the random baseline --------------------------------------------------------------

def random_layouts(usable: np.ndarray, m: int, count: int, seed: int) -> np.ndarray:
    """``count`` distinct m-subsets of ``usable`` drawn uniformly (all of them when there are fewer)."""
    usable = np.asarray(usable, dtype=np.int64)
    total = math.comb(len(usable), m)
    if total <= count:
        return usable[np.array(list(itertools.combinations(range(len(usable)), m)), dtype=np.int64)]
    rng = np.random.default_rng(seed)
    seen: set[bytes] = set()
    rows = []
    while len(rows) < count:
        draw = np.sort(rng.integers(len(usable), size=(2 * (count - len(rows)) + 16, m)), axis=1)
        draw = draw[np.all(np.diff(draw, axis=1) != 0, axis=1)]
        for row in draw:
            b = row.tobytes()
            if b not in seen:
                seen.add(b)
                rows.append(row)
                if len(rows) == count:
                    break
    return usable[np.stack(rows)]


def random_baseline(result, count: int, seed: int = 0) -> dict:
    """Best of ``count`` uniform random layouts of the study's usable candidates, scored as the study does."""
    config = result.config
    usable = np.flatnonzero(np.asarray(result.candidate_access.status, dtype=str) == "OK")
    t0 = time.perf_counter()
    layouts = random_layouts(usable, config.contacts, count, seed)
    table = score_layouts(result, layouts)
    return {"layouts": len(layouts), "usable": len(usable), "seed": seed,
            "ranked": int(table["rank"].notna().sum()), "best": _rank1(table),
            "seconds": time.perf_counter() - t0}


# -- the run -------------------------------------------------------------------------------------

def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--part", action="append", help="run only parts whose label contains this (repeatable)")
    parser.add_argument("--quick", action="store_true", help=f"only the subset {', '.join(QUICK)}")
    parser.add_argument("--no-convergence", action="store_true", help="skip section 2 (budget and seeds)")
    parser.add_argument("--no-invariance", action="store_true", help="skip section 3 (rotated copy)")
    parser.add_argument("--no-random", action="store_true", help="skip section 4 (random baseline)")
    parser.add_argument("--no-workers", action="store_true", help="skip section 5 (workers=2 vs 1)")
    parser.add_argument("--seeds", default="0,1,2", help="seeds of the scaled-budget studies")
    parser.add_argument("--scale", type=int, default=8, help="budget multiplier of section 2")
    parser.add_argument("--workers-parts", type=int, default=4, help="slowest parts timed in section 5")
    parser.add_argument("--workers-only", action="store_true",
                        help="only section 5, on every part selected (--part, --quick)")
    parser.add_argument("--workers-scheme", default=StudyConfig().fixture.scheme,
                        help="fixture.scheme of section 5 (default: the default study's)")
    parser.add_argument("--max-layouts", type=int, help="override search.max_layouts (smoke tests)")
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                        help="override a configuration field of every study (smoke tests; repeatable)")
    parser.add_argument("--ceiling-loops", type=int, default=CEILING_LOOPS,
                        help="busy-loop iterations of the machine's ceiling in section 5 (smoke tests)")
    parser.add_argument("--out", default=str(HERE / "results" / "study.json"))
    args = parser.parse_args()
    seeds = [int(s) for s in args.seeds.split(",") if s.strip()]

    selected = [p for p in parts() if (not args.part or any(s in p[0] for s in args.part))
                and (not args.quick or p[0] in QUICK)]
    if not selected:
        print("no parts selected", file=sys.stderr)
        return 2
    # the paper's grasp problem (the search by p this benchmark measures); the default fixture study is
    # measured by bench_fixture.py
    base = StudyConfig().replace(**{"fixture.scheme": "free"})
    if args.max_layouts:
        base = base.replace(**{"search.max_layouts": args.max_layouts})
    sets = parse_sets(args.set, several=False)
    base = apply_sets(base, sets)
    load_before = os.getloadavg()
    t_start = time.perf_counter()
    # one-time costs (imports, the LP's compilation) are paid by a small study outside the timings
    run_study(ROOT / "parts" / "ingot.stl", base.replace(**{"search.max_layouts": 200}))
    runs = []
    with tempfile.TemporaryDirectory() as tmp:
        for label, path, units in ([] if args.workers_only else selected):
            config = base.replace(units=units)
            row: dict = {"part": label, "units": units}
            row["default"], result = study(path, config, keep=True)
            d = row["default"]
            log = f"{label}: {fmt(d.get('timings', {}).get('total'), '.2f')} s, best p {fmt(d.get('best_p'))}"
            if "error" in d:
                print(log + f"  ERROR {d['error']}", file=sys.stderr, flush=True)
                runs.append(row)
                continue
            # the quality comparisons use a study that only the layout budget stopped
            if d["stop"] == "time":
                row["quality_default"], result = study(path, no_time_limit(config), keep=True)
                row["quality_default"]["rerun_without_time_limit"] = True
            q = row.get("quality_default", d)
            if not args.no_random:
                row["random"] = random_baseline(result, q["search_layouts"], seed=0)
                log += f", random best p {fmt((row['random']['best'] or {}).get('p'))}"
            del result
            if not args.no_convergence:
                row["scaled"] = {str(s): study(path, scaled(config, args.scale, s)) for s in seeds}
                ok = [v for v in row["scaled"].values() if "error" not in v]
                ref = min((v["best"] for v in ok), key=rank_key) if ok else None
                row["convergence"] = {
                    "ref": ref, "p_default": q["best_p"], "p_ref": None if ref is None else ref["p"],
                    "ratio": ratio(q["best_p"], None if ref is None else ref["p"]),
                    "within": not_worse(q["best_p"], None if ref is None else ref["p"]),
                    "margins": margin_line(q["best"], ref)}
                log += f", {args.scale}x best p {fmt(row['convergence']['p_ref'])}"
            if not args.no_invariance:
                c16 = no_time_limit(config).replace(cone_sides=16)
                moved = moved_copy(path, Path(tmp))
                orig, copy = study(path, c16), study(moved, c16)
                pa = orig.get("best_p") if "error" not in orig else None
                pb = copy.get("best_p") if "error" not in copy else None
                row["invariance"] = {"original": orig, "moved": copy, "p": pa, "p_moved": pb,
                                     "ratio": ratio(pb, pa), "equal": same_p(pa, pb),
                                     "margins": margin_sym(orig.get("best"), copy.get("best"))}
                log += f", cone16 p {fmt(pa)} / moved {fmt(pb)}"
            runs.append(row)
            print(log, file=sys.stderr, flush=True)
            # what is done so far survives an interrupted run
            partial = Path(args.out).with_suffix(".partial.json")
            partial.parent.mkdir(parents=True, exist_ok=True)
            partial.write_text(json.dumps({"runs": runs}, indent=1) + "\n")

    ok_runs = [r for r in runs if "error" not in r["default"]]
    workers = None
    if not args.no_workers and (ok_runs or args.workers_only):
        slowest = sorted(ok_runs, key=lambda r: -r["default"]["timings"]["total"])[: args.workers_parts]
        chosen = selected if args.workers_only else [p for r in slowest for p in selected if p[0] == r["part"]]
        workers_base = StudyConfig().replace(**{"fixture.scheme": args.workers_scheme})
        if args.max_layouts:
            workers_base = workers_base.replace(**{"search.max_layouts": args.max_layouts})
        workers = bench_workers(chosen, apply_sets(workers_base, sets), args.ceiling_loops)

    summary = report(runs, ok_runs, args, workers, seeds)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    doc = {
        "benchmark": "study",
        "fixturekit": fixturekit.__version__,
        "python": platform.python_version(),
        "machine": platform.machine(),
        "cpus": os.cpu_count(),
        "load_average_before": list(load_before),
        "load_average_after": list(os.getloadavg()),
        "wall_s": time.perf_counter() - t_start,
        "config": base.to_dict(),
        "target_seconds": TARGET_SECONDS,
        "tolerance": {"relative": REL, "absolute_p": P_ABS},
        "scale": args.scale,
        "seeds": seeds,
        "quality_max_seconds": NO_TIME_LIMIT,
        "summary": summary,
        "workers": workers,
        "runs": runs,
    }
    tmp = out.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(doc, indent=2) + "\n")
    os.replace(tmp, out)
    print(f"wrote {out}")
    return 0


#: why a stage of the study gains little or nothing from a second worker (the others are split)
STAGE_NOTES = {
    "load": "serial: reading the part (the workers start up meanwhile)",
    "segment": "serial: face segmentation, before any split",
    "candidates": "serial: sampling the faces (the forkserver imports meanwhile)",
    "access": "split over candidates, then the pair table's FCL distances over pairs (its broad phase is serial)",
    "prune": "serial: numpy over each batch, too small to hand off",
    "closure": "split over layouts in batches of >= 512 (a scheme's batch is smaller: run here)",
    "layout_access": "serial: table look-ups, milliseconds",
    "clamping": "split over layouts (pieces of >= 2 LPs)",
    "scheme": "holds clamping; building the scheme's layouts is serial",
    "refine": "split over layouts, one per piece: the slowest of the best 8 bounds it",
    "search": "holds access, scheme, clamping, refine (per pose; poses run one after another)",
    "rank": "serial: table building, small",
    "snap": "holds place; the snapped layouts' clamping LPs and access checks are split",
    "place": "split over the best fixtures (hardware.snap_top), one per piece: placing, snapping, refining each",
    "fixture": "split over the analysed layouts (fixture.analysis_top)",
    "build": "split over the built layouts (hardware.build_top), one per piece; the shop outputs are serial",
    "total": "the study, the workers' start-up included (their exit after it is not)",
}


def spin(n: int) -> int:
    """Pure-Python busy work (no I/O, no shared state): what the machine's ceiling is measured on."""
    x = 0
    for i in range(n):
        x = (x + i * i) % 1_000_003
    return x


#: the busy loop's iterations of the machine's ceiling (``--ceiling-loops``)
CEILING_LOOPS = 4_000_000


def machine_ceiling(n: int = CEILING_LOOPS) -> float:
    """The speed-up two of a study's workers get on work with no hand-off to speak of: two busy
    loops one after the other (here) and side by side (on the workers). A shared machine, or one
    whose scheduler gives each session a fixed share (autogroup), gives less than 2x to anyone."""
    from fixturekit.study.workers import StudyWorkers

    with StudyWorkers(2) as pool:
        pool.wait_ready()
        t0 = time.perf_counter()
        spin(n)
        spin(n)
        serial = time.perf_counter() - t0
        t0 = time.perf_counter()
        pool.starmap(spin, [(n,), (n,)])
        parallel = time.perf_counter() - t0
    return serial / parallel


#: one study in a fresh interpreter, as ``fixturekit study`` runs it: its figures and tables
_FRESH = """
import json, os, pickle, sys, time
from multiprocessing import forkserver
sys.path.insert(0, {here!r})
from bench_study import figures
from fixturekit import StudyConfig, run_study
config = StudyConfig.from_dict(json.loads({config!r}))
cpu0 = sum(os.times()[:4])
t0 = time.perf_counter()
result = run_study({path!r}, config, workers={workers})
out = figures(result, time.perf_counter() - t0)
# the forkserver ends (after reaping its workers) and is reaped here: its CPU time and theirs
# count in this process's children's
forkserver._forkserver._stop()
out["cpu_s"] = sum(os.times()[:4]) - cpu0
with open({out!r}, "wb") as f:
    pickle.dump((out, result.layouts, result.contacts), f)
"""


def fresh_study(path, config: StudyConfig, workers: int, tmp: Path):
    """(figures, layouts, contacts) of a study run in a new process (its imports before the clock
    starts; a 2-worker study's start-up, forkserver included, inside it), or ({"error"}, None, None)."""
    import pickle
    import subprocess

    out = tmp / f"study-{workers}.pkl"
    code = _FRESH.format(here=str(HERE), config=json.dumps(config.to_dict()), path=str(path), workers=workers,
                         out=str(out))
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    if done.returncode != 0:
        return {"error": done.stderr.strip().splitlines()[-1] if done.stderr.strip() else "failed", "wall_s": 0.0}, \
            None, None
    with open(out, "rb") as f:
        return pickle.load(f)


def same_tables(tables1, tables2) -> tuple[bool, float | None]:
    """(every non-float column identical, the largest relative difference of the float columns)
    of two studies' (layouts, contacts)."""
    if tables1 is None or tables2 is None:
        return False, None
    identical, float_diff = True, 0.0
    for a, b in zip(tables1, tables2, strict=True):
        if a.shape != b.shape or list(a.columns) != list(b.columns):
            return False, None
        floats = [c for c in a.columns if a[c].dtype.kind == "f"]
        identical &= bool(a.drop(columns=floats).equals(b.drop(columns=floats)))
        x, y = a[floats].to_numpy(), b[floats].to_numpy()
        identical &= bool(np.array_equal(np.isnan(x), np.isnan(y)))
        with np.errstate(invalid="ignore", divide="ignore"):
            rel = np.abs(x - y) / np.maximum(np.maximum(np.abs(x), np.abs(y)), 1e-300)
        float_diff = max(float_diff, float(np.nanmax(np.where(x == y, 0.0, rel), initial=0.0)))
    return identical, float_diff


def bench_workers(chosen: list[tuple[str, Path, str]], base: StudyConfig, loops: int = CEILING_LOOPS) -> dict:
    """workers=2 against workers=1 per part and per stage (no time limit: the same work on both)."""
    ceiling = machine_ceiling(loops)
    print(f"workers: the machine gives two busy loops {ceiling:.2f}x side by side (the ceiling)", file=sys.stderr)
    rows = []
    for label, path, units in chosen:
        config = no_time_limit(base.replace(units=units))
        with tempfile.TemporaryDirectory() as tmp:
            one, *tables1 = fresh_study(path, config, 1, Path(tmp))
            two, *tables2 = fresh_study(path, config, 2, Path(tmp))
        identical, float_diff = same_tables(None if tables1[0] is None else tables1,
                                            None if tables2[0] is None else tables2)
        t1, t2 = one.get("timings", {}), two.get("timings", {})
        ok = "error" not in one and "error" not in two
        rows.append({"part": label, "workers_1_s": one["wall_s"], "workers_2_s": two["wall_s"],
                     "search_1_s": t1.get("search"), "search_2_s": t2.get("search"),
                     "timings_1": t1, "timings_2": t2, "error": one.get("error") or two.get("error"),
                     "cpu_1_s": one.get("cpu_s"), "cpu_2_s": two.get("cpu_s"),
                     "speedup": one["wall_s"] / two["wall_s"] if ok else None, "identical_tables": bool(identical),
                     "max_rel_float_diff": float_diff})
        print(f"workers {label}: {one['wall_s']:.2f} s / {two['wall_s']:.2f} s, identical tables {identical}, "
              f"floats to {fmt(float_diff, '.2g')} relative", file=sys.stderr, flush=True)
    t1 = sum(x["workers_1_s"] for x in rows)
    t2 = sum(x["workers_2_s"] for x in rows)
    stages = [k for k in STAGE_NOTES if any(k in x["timings_1"] for x in rows)]
    stages += sorted({k for x in rows for k in x["timings_1"]} - set(stages))
    per_stage = {}
    for k in stages:
        a = sum(x["timings_1"].get(k, 0.0) for x in rows)
        b = sum(x["timings_2"].get(k, 0.0) for x in rows)
        per_stage[k] = {"workers_1_s": a, "workers_2_s": b, "speedup": a / b if b > 0 else None,
                        "note": STAGE_NOTES.get(k, "")}
    ceiling_after = machine_ceiling(loops)   # a shared machine's load changes: before and after
    return {"scheme": base.fixture.scheme, "machine_ceiling": (ceiling + ceiling_after) / 2,
            "machine_ceiling_before_after": [ceiling, ceiling_after], "rows": rows, "stages": per_stage,
            "total_1_s": t1, "total_2_s": t2, "speedup": t1 / t2 if t2 else None,
            "all_identical": all(x["identical_tables"] for x in rows)}


# -- printing ------------------------------------------------------------------------------------

def fmt(value, spec: str = ".4g") -> str:
    return "-" if value is None else format(value, spec)


def ratio(a: float | None, b: float | None) -> float | None:
    if a is None or b is None:
        return None
    if b <= 0:
        return None if a > 0 else 1.0
    return a / b


def yes(v) -> str:
    return "-" if v is None else ("yes" if v else "NO")


def report(runs, ok_runs, args, workers, seeds) -> dict:
    summary: dict = {}
    if runs:
        summary["time"] = print_time_section(runs, ok_runs)

    conv = [r for r in ok_runs if "convergence" in r]
    if conv:
        rows = []
        for r in conv:
            c, q = r["convergence"], r.get("quality_default", r["default"])
            ml = c["margins"]
            rows.append([r["part"], fmt(c["p_default"]), fmt(c["p_ref"]), fmt(c["ratio"], ".3g"),
                         yes(c["within"]), fmt(q["search_layouts"], "d"),
                         fmt(max(v.get("search_layouts", 0) for v in r["scaled"].values()), "d"),
                         "-" if not ml else f"{fmt(ml['margin'])} / {fmt(ml['margin_ref'])} {yes(ml['within_2pct'])}"])
        print(f"\n2. convergence: default best p vs the best over seeds {seeds} with {args.scale}x "
              "max_layouts, starts and refine_top (no time limit on either):")
        _print(["part", "default p", f"{args.scale}x best p", "ratio", "within", "eval", f"{args.scale}x eval",
                "margins (p tied)"], rows)
        within = [r["part"] for r in conv if r["convergence"]["within"]]
        fails = [r["part"] for r in conv if not r["convergence"]["within"]]
        print(f"within max(2%, 1e-3) on {len(within)} of {len(conv)} parts"
              + (f"; not within: {', '.join(fails)}" if fails else ""))
        summary["convergence"] = {"within": len(within), "parts": len(conv), "not_within": fails}

    inv = [r for r in ok_runs if "invariance" in r]
    if inv:
        rows = []
        for r in inv:
            v = r["invariance"]
            ml = v["margins"]
            rows.append([r["part"], fmt(v["p"]), fmt(v["p_moved"]), fmt(v["ratio"], ".3g"), yes(v["equal"]),
                         "-" if not ml else f"{fmt(ml['margin'])} / {fmt(ml['margin_ref'])} {yes(ml['within_2pct'])}"])
        print("\n3. invariance: best p of the part and of a rotated and moved copy, cone_sides = 16:")
        _print(["part", "p", "p moved", "ratio", "equal", "margins (p tied)"], rows)
        equal = [r["part"] for r in inv if r["invariance"]["equal"]]
        fails = [r["part"] for r in inv if not r["invariance"]["equal"]]
        print(f"equal within max(2%, 1e-3) on {len(equal)} of {len(inv)} parts"
              + (f"; not equal: {', '.join(fails)}" if fails else ""))
        summary["invariance"] = {"equal": len(equal), "parts": len(inv), "not_equal": fails}

    rnd = [r for r in ok_runs if "random" in r]
    if rnd:
        rows = []
        beat_search = beat_final = 0
        fails = []
        for r in rnd:
            q = r.get("quality_default", r["default"])
            bs, bf, br = q["best_search"], q["best"], r["random"]["best"]
            ps, pf, pr = (None if b is None else b["p"] for b in (bs, bf, br))
            ok_s = pr is None or (ps is not None and ps <= pr + P_ABS)
            ok_f = pr is None or (pf is not None and pf <= pr + P_ABS)
            beat_search += ok_s
            beat_final += ok_f
            if not ok_s:
                fails.append(r["part"])
            ml = margin_line(bs, br)
            r["random"].update({"default_search_not_worse": ok_s, "default_final_not_worse": ok_f,
                                "margins_search_vs_random": ml})
            rows.append([r["part"], fmt(q["search_layouts"], "d"), fmt(r["random"]["usable"], "d"), fmt(ps), fmt(pf),
                         fmt(pr), fmt(ratio(pr, ps), ".3g"), yes(ok_s),
                         "-" if not ml else f"{fmt(ml['margin'])} / {fmt(ml['margin_ref'])} {yes(ml['within_2pct'])}"])
        print("\n4. random baseline: the same number of uniform random layouts of the usable candidates, "
              "scored by the study's evaluation:")
        _print(["part", "layouts", "usable", "search p", "refined p", "random p", "random/search", "search <= random",
                "margins search/random (p tied)"], rows)
        print(f"default search (before refinement) no worse than random (1e-3 ties) on {beat_search} of {len(rnd)} "
              f"parts; after refinement on {beat_final}" + (f"; worse: {', '.join(fails)}" if fails else ""))
        gains = [ratio(r.get("quality_default", r["default"])["best"]["p"],
                       r.get("quality_default", r["default"])["best_search"]["p"]) for r in rnd
                 if r.get("quality_default", r["default"])["best_search"]]
        summary["random"] = {"search_not_worse": beat_search, "final_not_worse": beat_final, "parts": len(rnd),
                             "worse": fails}
        over = [x for x in (ratio((r["random"]["best"] or {}).get("p"),
                                  (r.get("quality_default", r["default"])["best_search"] or {}).get("p"))
                            for r in rnd) if x is not None]
        if over:
            summary["random"]["median_random_over_search_p"] = statistics.median(over)
            print(f"median p ratio random / search (before refinement) {statistics.median(over):.3g}")
        refined_better = sum(
            1 for r in rnd
            if (q := r.get("quality_default", r["default"]))["best_search"] and q["best"]["p"]
            < q["best_search"]["p"] - P_ABS)
        print(f"the refinement lowered the best p by more than 1e-3 on {refined_better} of {len(rnd)} parts"
              + (f" (median refined/search p ratio {statistics.median([g for g in gains if g is not None]):.3g})"
                 if any(g is not None for g in gains) else ""))
        summary["random"]["refinement_lowered_p"] = refined_better

    if workers:
        print(f"\n5. workers: run_study (fixture.scheme = {workers['scheme']}), workers=2 vs 1, no time limit "
              "(the same work on both):")
        _print(["part", "1 worker s", "2 workers s", "speed-up", "CPU s 1", "CPU s 2", "search 1", "search 2",
                "identical tables", "max rel float diff"],
               [[x["part"], fmt(x["workers_1_s"], ".2f"), fmt(x["workers_2_s"], ".2f"), fmt(x["speedup"], ".2f"),
                 fmt(x["cpu_1_s"], ".2f"), fmt(x["cpu_2_s"], ".2f"),
                 fmt(x["search_1_s"], ".2f"), fmt(x["search_2_s"], ".2f"), yes(x["identical_tables"]),
                 fmt(x["max_rel_float_diff"], ".2g")] for x in workers["rows"]])
        cpu1 = sum(x["cpu_1_s"] or 0.0 for x in workers["rows"])
        cpu2 = sum(x["cpu_2_s"] or 0.0 for x in workers["rows"])
        if cpu1 > 0:
            print(f"CPU seconds of every process (the study, its forkserver and workers): {cpu1:.2f} / {cpu2:.2f}, "
                  f"{cpu2 / cpu1:.2f}x: what splitting costs in work; on 2 free cores the 2-worker wall time tends "
                  "to CPU / 2 plus the serial stages")
        print("per stage over these parts (summary.json timings, seconds; stages nest: search holds access, "
              "scheme, refine; scheme holds clamping):")
        _print(["stage", "1 worker s", "2 workers s", "speed-up", "on the workers / why not"],
               [[k, fmt(v["workers_1_s"], ".2f"), fmt(v["workers_2_s"], ".2f"), fmt(v["speedup"], ".2f"), v["note"]]
                for k, v in workers["stages"].items()])
        print("(each study in a fresh process, as `fixturekit study` runs: the 2-worker time includes starting "
              "the forkserver and its 2 workers, which overlaps the first stages (until a worker is warm the "
              "study's own process runs the pieces); layouts and contacts tables: every non-float column "
              "identical, float columns within the relative difference shown)")
        ceiling = workers["machine_ceiling"]
        print(f"total {workers['total_1_s']:.2f} s / {workers['total_2_s']:.2f} s: {fmt(workers['speedup'], '.2f')}x "
              f"(target 1.5x), {100 * workers['speedup'] / ceiling:.0f}% of the machine's own {ceiling:.2f}x "
              f"(two busy loops side by side, before {workers['machine_ceiling_before_after'][0]:.2f}x and after "
              f"{workers['machine_ceiling_before_after'][1]:.2f}x); tables identical on "
              f"{'all' if workers['all_identical'] else 'NOT all'} parts")
        summary["workers"] = {"speedup": workers["speedup"], "all_identical": workers["all_identical"],
                              "machine_ceiling": ceiling,
                              "stages": {k: v["speedup"] for k, v in workers["stages"].items()}}
    print(f"\nload average {', '.join(f'{x:.1f}' for x in os.getloadavg())}")
    return summary


def print_time_section(runs: list[dict], ok_runs: list[dict]) -> dict:
    """Section 1: the table of times per part and stage, the median and the slowest."""
    print_times(runs)
    totals = [r["default"]["timings"]["total"] for r in ok_runs]
    median = statistics.median(totals) if totals else None
    slowest = max(ok_runs, key=lambda r: r["default"]["timings"]["total"]) if ok_runs else None
    over = [r["part"] for r in ok_runs if r["default"]["timings"]["total"] > TARGET_SECONDS]
    print(f"\n1. time: median total {fmt(median, '.2f')} s over {len(ok_runs)} parts, slowest "
          + (f"{slowest['default']['timings']['total']:.2f} s ({slowest['part']})" if slowest else "-")
          + f"; target <= {TARGET_SECONDS:g} s: " + ("all within" if not over else f"over on {', '.join(over)}"))
    return {"median_total_s": median, "slowest_s": slowest and slowest["default"]["timings"]["total"],
            "slowest_part": slowest and slowest["part"], "over_target": over,
            "median_within_target": median is not None and median <= TARGET_SECONDS}


def print_times(runs: list[dict]) -> None:
    head = ["part", "tri", "faces", "cand", "eval", "ranked", "stop", "best p", *STAGES, "total"]
    rows = []
    for r in runs:
        b = r["default"]
        if "error" in b:
            rows.append([r["part"], "error: " + b["error"][:60]])
            continue
        t = b["timings"]
        rows.append([r["part"], str(b["triangles"]), str(b["faces"]), str(b["candidates"]),
                     str(b["layouts_evaluated"]), str(b["ranked"]), b["stop"], fmt(b["best_p"]),
                     *[fmt(t.get(s), ".2f") for s in STAGES], fmt(t["total"], ".2f")])
    print("1. default study per part (seconds; prune, closure, layout_access and refine are parts of search):")
    _print(head, rows)


def _print(head: list[str], rows: list[list[str]]) -> None:
    widths = [max([len(h), *(len(row[i]) for row in rows if i < len(row))]) for i, h in enumerate(head)]
    print("  ".join(h.rjust(w) if i else h.ljust(w) for i, (h, w) in enumerate(zip(head, widths, strict=True))))
    for row in rows:
        print("  ".join(c.rjust(widths[i]) if i else c.ljust(widths[i]) for i, c in enumerate(row)))


if __name__ == "__main__":
    raise SystemExit(main())
