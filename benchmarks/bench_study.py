"""Benchmark of the whole study: time per stage on every valid part, and what the budgeted search buys.

Runs :func:`fixturekit.run_study` with the default settings on every valid solid in
``tests/data/realparts`` (in the units it was drawn in; ``soup.stl`` is an open surface that a study
refuses) and on ``parts/*.stl``, and prints one row per part: triangles, faces, candidates,
layouts evaluated, ranked (accessible force-closure) layouts, the best p, the seconds of each stage
(``summary["timings"]``) and the total. The target is at most 30 s per part here.

A small warm-up study first pays the one-time costs (imports, compiling the LP).

Baseline, measured in the same run: the same study with ``search.strategy = "exhaustive"`` and the
same budget (``search.max_layouts`` layouts, ``search.max_seconds`` seconds), i.e. the first
``max_layouts`` combinations of the usable candidates in lexicographic order. The table gives the
best p each strategy finds for the same budget (smaller is better).

Usage::

    python benchmarks/bench_study.py [--part NAME ...] [--no-baseline] [--out FILE.json]

Writes ``benchmarks/results/study.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import fixturekit
from fixturekit import StudyConfig, run_study
from fixturekit.errors import FixturekitError

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
REALPARTS = ROOT / "tests" / "data" / "realparts"
#: the valid solids among the real parts and the units they were drawn in (realparts/README.md)
REAL_UNITS = {
    "20mm-xyz-cube.stl": "mm",
    "7_8ths_cube.stl": "mm",
    "angle_block.STL": "in",
    "busted.STL": "in",
    "featuretype.STL": "in",
    "idler_riser.STL": "in",
    "multibody.stl": "in",
    "numpystl_rear_case.stl": "mm",
    "octagonal_pocket.stl": "m",
    "plate_holes.STL": "mm",
    "round.stl": "mm",
}
TARGET_SECONDS = 30.0
STAGES = ("load", "segment", "candidates", "access", "search", "prune", "closure", "layout_access", "rank")


def parts() -> list[tuple[str, Path, str]]:
    """(label, path, units) of every part the benchmark runs on."""
    out = [(name, REALPARTS / name, units) for name, units in REAL_UNITS.items()
           if (REALPARTS / name).is_file()]
    out += [(f"parts/{p.name}", p, "mm") for p in sorted((ROOT / "parts").glob("*.stl"))]
    return out


def study(path: Path, config: StudyConfig) -> dict:
    """One study's figures (or its error)."""
    t0 = time.perf_counter()
    try:
        result = run_study(path, config)
    except FixturekitError as exc:
        return {"error": str(exc), "wall_s": time.perf_counter() - t0}
    wall = time.perf_counter() - t0
    s = result.summary
    best = s["best"]
    return {
        "wall_s": wall,
        "triangles": s["counts"]["triangles"],
        "faces": s["counts"]["faces"],
        "candidates": s["counts"]["candidates"],
        "candidates_usable": s["counts"]["candidates_usable"],
        "combinations": s["counts"]["combinations"],
        "layouts_evaluated": s["counts"]["layouts_evaluated"],
        "layouts_scored": s["counts"]["layouts_scored"],
        "ranked": s["counts"]["ranked"],
        "best_p": None if best is None else best["p"],
        "strategy": s["search"]["strategy"],
        "truncated": s["search"]["truncated"],
        "timings": s["timings"],
    }


def fmt(value, spec: str = ".4g") -> str:
    return "-" if value is None else format(value, spec)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--part", action="append", help="run only parts whose label contains this (repeatable)")
    parser.add_argument("--no-baseline", action="store_true", help="skip the exhaustive baseline")
    parser.add_argument("--out", default=str(HERE / "results" / "study.json"))
    args = parser.parse_args()

    selected = [p for p in parts() if not args.part or any(s in p[0] for s in args.part)]
    if not selected:
        print("no parts selected", file=sys.stderr)
        return 2
    # one-time costs (imports, the LP's compilation) are paid by a small study outside the timings
    run_study(ROOT / "parts" / "ingot.stl", StudyConfig().replace(**{"search.max_layouts": 200}))
    runs = []
    for label, path, units in selected:
        config = StudyConfig(units=units)
        row = {"part": label, "units": units, "budgeted": study(path, config)}
        if not args.no_baseline and "error" not in row["budgeted"]:
            row["exhaustive"] = study(path, config.replace(**{"search.strategy": "exhaustive"}))
        runs.append(row)
        b = row["budgeted"]
        print(f"{label}: {fmt(b.get('timings', {}).get('total'), '.2f')} s, best p {fmt(b.get('best_p'))}"
              + (f", exhaustive best p {fmt(row['exhaustive'].get('best_p'))}" if "exhaustive" in row else "")
              + (f"  ERROR {b['error']}" if "error" in b else ""), file=sys.stderr, flush=True)

    print_table(runs)
    ok = [r for r in runs if "error" not in r["budgeted"]]
    totals = [r["budgeted"]["timings"]["total"] for r in ok]
    median = statistics.median(totals) if totals else None
    over = [r["part"] for r in ok if r["budgeted"]["timings"]["total"] > TARGET_SECONDS]
    print(f"\nmedian total {fmt(median, '.2f')} s over {len(ok)} parts; target <= {TARGET_SECONDS:g} s each: "
          + ("all within" if not over else f"over on {', '.join(over)}"))
    if not args.no_baseline:
        print_comparison(ok)

    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    doc = {
        "benchmark": "study",
        "fixturekit": fixturekit.__version__,
        "python": platform.python_version(),
        "machine": platform.machine(),
        "cpus": os.cpu_count(),
        "config": StudyConfig().to_dict(),
        "target_seconds": TARGET_SECONDS,
        "median_total_s": median,
        "over_target": over,
        "runs": runs,
    }
    tmp = out.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(doc, indent=2) + "\n")
    os.replace(tmp, out)
    print(f"wrote {out}")
    return 0


def print_table(runs: list[dict]) -> None:
    head = ["part", "tri", "faces", "cand", "eval", "ranked", "best p", *STAGES, "total"]
    rows = []
    for r in runs:
        b = r["budgeted"]
        if "error" in b:
            rows.append([r["part"], "error: " + b["error"][:60]])
            continue
        t = b["timings"]
        rows.append([r["part"], str(b["triangles"]), str(b["faces"]), str(b["candidates"]),
                     str(b["layouts_evaluated"]), str(b["ranked"]), fmt(b["best_p"]),
                     *[fmt(t.get(s), ".2f") for s in STAGES], fmt(t["total"], ".2f")])
    _print(head, rows)
    print("(seconds; prune, closure and layout_access are parts of search)")


def print_comparison(runs: list[dict]) -> None:
    head = ["part", "combinations", "strategy", "default best p", "eval", "ranked", "s",
            "exhaustive best p", "eval", "ranked", "s", "p ratio"]
    rows = []
    better = 0
    for r in runs:
        b, e = r["budgeted"], r.get("exhaustive", {})
        if "error" in e or not e:
            continue
        ratio = (e["best_p"] / b["best_p"]) if b["best_p"] and e["best_p"] else None
        if b["best_p"] is not None and (e["best_p"] is None or b["best_p"] < e["best_p"] * (1 - 1e-9)):
            better += 1
        rows.append([r["part"], str(b["combinations"]), b["strategy"], fmt(b["best_p"]),
                     str(b["layouts_evaluated"]), str(b["ranked"]), fmt(b["timings"]["total"], ".2f"),
                     fmt(e["best_p"]), str(e["layouts_evaluated"]), str(e["ranked"]),
                     fmt(e["timings"]["total"], ".2f"), fmt(ratio, ".3g")])
    print("\nsame budget, two strategies (p: smaller is better; ratio = exhaustive p / default p):")
    _print(head, rows)
    print(f"the default search (auto: budgeted unless the combinations fit the budget) found a smaller p "
          f"on {better} of {len(rows)} parts")
    ratios = [e_p / b_p for e_p, b_p in ((r.get("exhaustive", {}).get("best_p"), r["budgeted"]["best_p"])
                                         for r in runs) if e_p and b_p]
    if ratios:
        print(f"median p ratio (exhaustive / default) {statistics.median(ratios):.3g}")


def _print(head: list[str], rows: list[list[str]]) -> None:
    widths = [max([len(h), *(len(row[i]) for row in rows if i < len(row))]) for i, h in enumerate(head)]
    print("  ".join(h.rjust(w) if i else h.ljust(w) for i, (h, w) in enumerate(zip(head, widths, strict=True))))
    for row in rows:
        print("  ".join(c.rjust(widths[i]) if i else c.ljust(widths[i]) for i, c in enumerate(row)))


if __name__ == "__main__":
    raise SystemExit(main())
