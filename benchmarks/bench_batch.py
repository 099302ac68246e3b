"""Batch scaling: the speed-up of 2 workers over 1 on real parts, and the overhead per task.

Run: ``python benchmarks/bench_batch.py [--parts N] [--tasks N]``. Prints a summary and writes
``benchmarks/results/batch.json``.

1. Speed-up: the same batch of real parts (from tests/data/realparts, each with translated copies
   so that the batch is long enough to amortise the workers' start-up) studied from scratch with
   the local engine and 1 worker (in the calling process) and then 2 workers (spawned processes,
   their start-up included). The studies use a layout budget, not a time budget, so that each task
   is a fixed amount of work (a time-budgeted search would finish "on time" under any load and
   fake a perfect speed-up). The baseline is the 1-worker run of the same invocation; the runs
   alternate (1, 2, 2, 1, ...) and the best wall time of each count is compared, because the
   machine is shared and other people's work comes and goes.
   The machine's own ceiling is measured first: two pure-Python busy loops one after the other
   and side by side (a shared or hyper-threaded pair of cores gives less than 2x to anyone).
2. Overhead per task: a trivial task (returns a record at once) through each engine, and through
   the whole batch runner (hashing, SQLite commit with fsync, folder rename, batch.csv), reported
   per task after subtracting nothing: it is the floor under any real study.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from fixturekit import __version__  # noqa: E402
from fixturekit.config import StudyConfig  # noqa: E402
from fixturekit.runs.batch import run_batch  # noqa: E402
from fixturekit.runs.engines import DaskEngine, LocalEngine  # noqa: E402

REALPARTS = ROOT / "tests" / "data" / "realparts"
#: real parts of a few hundred to a few thousand triangles, in a fixed order
PARTS = ["7_8ths_cube.stl", "20mm-xyz-cube.stl", "angle_block.STL", "idler_riser.STL", "round.stl",
         "plate_holes.STL", "featuretype.STL", "busted.STL"]


def noop_task(part_path: str, config_dict: dict, out_dir: str, assets: str = "inline") -> dict:
    """The trivial task: a record, no work."""
    return {"status": "ok", "error": "", "error_kind": None, "best_p": 0.5, "seconds": 0.0,
            "part": os.path.basename(part_path)}


def spin_task(part_path: str, config_dict: dict, out_dir: str, assets: str = "inline") -> dict:
    """Pure-Python busy work of a fixed size (the machine's own parallel scaling)."""
    t0 = time.perf_counter()
    x = 0
    for i in range(int(config_dict["n"])):
        x = (x * 31 + i) % 1_000_003
    return {"status": "ok", "error": "", "value": x, "seconds": time.perf_counter() - t0}


def bench_machine(n: int = 15_000_000) -> dict:
    """The speed-up two processes get here on work with no I/O and no shared state: the ceiling."""
    tasks = [(i, ("", {"n": n}, "")) for i in range(2)]
    with LocalEngine(2) as engine:
        # start both workers (a pool starts them on demand)
        list(engine.map_unordered(spin_task, [(k, ("", {"n": n // 10}, "")) for k in (8, 9)]))
        t0 = time.perf_counter()
        list(engine.map_unordered(spin_task, tasks[:1]))
        list(engine.map_unordered(spin_task, tasks[1:]))
        serial = time.perf_counter() - t0
        t0 = time.perf_counter()
        list(engine.map_unordered(spin_task, tasks))
        parallel = time.perf_counter() - t0
    print(f"  two busy loops: {serial:.2f} s one after the other, {parallel:.2f} s side by side: "
          f"{serial / parallel:.2f}x", flush=True)
    return {"serial_s": serial, "parallel_s": parallel, "speedup": serial / parallel}


def _config() -> StudyConfig:
    # a work budget (layouts), not a time budget: see the module notes
    return StudyConfig.from_dict({"search": {"max_layouts": 4000, "max_seconds": 600.0, "refine_rounds": 1}})


def _batch_parts(n_parts: int, copies: int, folder: Path) -> list[str]:
    """The real parts, plus ``copies - 1`` translated copies of each (new bytes, same work)."""
    import trimesh

    parts = [REALPARTS / name for name in PARTS[:n_parts]]
    missing = [str(p) for p in parts if not p.is_file()]
    if missing:
        raise SystemExit(f"missing real parts: {missing}")
    paths = [str(p) for p in parts]
    for k in range(1, copies):
        for p in parts:
            mesh = trimesh.load_mesh(p)
            mesh.apply_translation([k * mesh.scale / 10, 0.0, 0.0])
            copy = folder / f"{p.stem}-moved{k}.stl"
            mesh.export(copy)
            paths.append(str(copy))
    return paths


def bench_speedup(n_parts: int, copies: int, repeats: int) -> dict:
    """Wall time of the batch with 1 and 2 workers, in ABBA order, best of ``repeats`` each."""
    import pandas as pd

    runs: dict[int, list[dict]] = {1: [], 2: []}
    order = [1, 2, 2, 1] * ((repeats + 1) // 2)
    order = [w for i, w in enumerate(order) if sum(1 for x in order[:i] if x == w) < repeats]
    with tempfile.TemporaryDirectory(prefix="bench-parts-") as parts_dir:
        paths = _batch_parts(n_parts, copies, Path(parts_dir))
        for workers in order:
            with tempfile.TemporaryDirectory(prefix="bench-batch-") as tmp:
                # every length setting is relative to the part's size: one units setting suits all
                load = os.getloadavg()[0]
                t0 = time.perf_counter()
                table = run_batch(paths, Path(tmp) / "out", _config(), workers=workers,
                                  progress=lambda *a: None)
                wall = time.perf_counter() - t0
            run = {"wall_s": wall, "task_s": float(table["seconds"].sum()), "load_average": load,
                   "ok": int((table["status"] == "ok").sum()), "failed": int((table["status"] != "ok").sum()),
                   "best_p": [None if pd.isna(p) else float(p) for p in table["best_p"]],
                   "parts": list(table["part"]), "errors": [e for e in table["error"] if e]}
            runs[workers].append(run)
            print(f"  {workers} worker(s): {wall:.1f} s wall, {run['task_s']:.1f} s in tasks, "
                  f"{run['ok']} ok / {run['failed']} failed (load {load:.1f})", flush=True)
    best = {w: min(r["wall_s"] for r in rs) for w, rs in runs.items()}
    ref = runs[1][0]["best_p"]
    rel, same = 0.0, True
    for r in runs[1] + runs[2]:
        for x, y in zip(ref, r["best_p"], strict=True):
            same &= (x is None) == (y is None)
            if x is not None and y is not None:
                rel = max(rel, abs(x - y) / max(abs(x), 1e-300))
    for rs in runs.values():
        for r in rs:
            del r["best_p"], r["parts"]
    return {"parts": [Path(p).name for p in paths],
            "runs": {str(k): v for k, v in runs.items()}, "best_wall_s": {str(k): v for k, v in best.items()},
            "speedup_2_over_1": best[1] / best[2], "target": 1.6,
            "same_results": same and rel <= 1e-9, "max_rel_diff_best_p": rel}


def bench_cli_speedup(n_parts: int, copies: int, repeats: int) -> dict:
    """The same batch through the command line, each run a fresh process, as a user runs it.

    In-process, the 1-worker batch runs in the already-warm benchmark process while 2 workers pay
    for importing cvxpy, trimesh and fcl in their new processes (about 2.4 s here); from the
    command line both pay for their imports, which is the speed-up a user sees.
    """
    import subprocess
    import sys

    runs: dict[int, list[float]] = {1: [], 2: []}
    order = [1, 2, 2, 1] * ((repeats + 1) // 2)
    order = [w for i, w in enumerate(order) if sum(1 for x in order[:i] if x == w) < repeats]
    with tempfile.TemporaryDirectory(prefix="bench-parts-") as parts_dir:
        paths = _batch_parts(n_parts, copies, Path(parts_dir))
        toml = Path(parts_dir) / "study.toml"
        toml.write_text("[search]\nmax_layouts = 4000\nmax_seconds = 600.0\nrefine_rounds = 1\n")
        for workers in order:
            with tempfile.TemporaryDirectory(prefix="bench-batch-") as tmp:
                t0 = time.perf_counter()
                done = subprocess.run([sys.executable, "-m", "fixturekit", "-q", "batch", *paths, "--out",
                                       str(Path(tmp) / "out"), "--workers", str(workers), "--config", str(toml)],
                                      capture_output=True, text=True)
                wall = time.perf_counter() - t0
            if done.returncode != 0:
                raise SystemExit(f"batch failed ({done.returncode}): {done.stderr.strip()}")
            runs[workers].append(wall)
            print(f"  {workers} worker(s), fresh process: {wall:.1f} s wall", flush=True)
    best = {w: min(v) for w, v in runs.items()}
    return {"runs": {str(k): v for k, v in runs.items()}, "best_wall_s": {str(k): v for k, v in best.items()},
            "speedup_2_over_1": best[1] / best[2], "target": 1.6}


def _per_task(engine, n: int, repeats: int = 3) -> float:
    tasks = [(i, (f"p{i}.stl", {}, "")) for i in range(n)]
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        got = list(engine.map_unordered(noop_task, tasks))
        times.append(time.perf_counter() - t0)
        assert len(got) == n
    return statistics.median(times) / n


def bench_overhead(n_tasks: int) -> dict:
    out = {}
    for name, make in (("local_1_in_process", lambda: LocalEngine(1)), ("local_2_processes", lambda: LocalEngine(2)),
                       ("dask_local_cluster_2", lambda: DaskEngine(None, workers=2))):
        t0 = time.perf_counter()
        with make() as engine:
            # start-up: until the first task of every worker is back (pools start lazily)
            list(engine.map_unordered(noop_task, [(i, (f"w{i}.stl", {}, "")) for i in range(2 * engine.workers)]))
            startup = time.perf_counter() - t0
            per_task = _per_task(engine, n_tasks)
        out[name] = {"startup_s": startup, "per_task_ms": 1000 * per_task}
        print(f"  {name}: start-up {startup:.2f} s, {1000 * per_task:.3f} ms per trivial task", flush=True)
    # the whole runner: part hashing, staging folder, SQLite commit (fsync), rename, batch.csv
    with tempfile.TemporaryDirectory(prefix="bench-batch-") as tmp:
        paths = []
        for i in range(n_tasks):
            p = Path(tmp) / "in" / f"p{i}.stl"
            p.parent.mkdir(exist_ok=True)
            p.write_bytes(f"part {i}".encode())
            paths.append(str(p))
        t0 = time.perf_counter()
        run_batch(paths, Path(tmp) / "out", workers=1, task=noop_task, progress=lambda *a: None)
        first = (time.perf_counter() - t0) / n_tasks
        t0 = time.perf_counter()
        run_batch(paths, Path(tmp) / "out", workers=1, task=noop_task, progress=lambda *a: None)
        cached = (time.perf_counter() - t0) / n_tasks
    out["runner_per_task_ms"] = 1000 * first
    out["runner_cached_per_task_ms"] = 1000 * cached
    print(f"  batch runner (store commit, rename, csv): {1000 * first:.2f} ms per task; "
          f"rerun from the store: {1000 * cached:.2f} ms per task", flush=True)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--parts", type=int, default=len(PARTS), help="how many real parts (default all 8)")
    ap.add_argument("--copies", type=int, default=2, help="copies of each part in the batch (default 2)")
    ap.add_argument("--repeats", type=int, default=2, help="runs of each worker count, best taken (default 2)")
    ap.add_argument("--tasks", type=int, default=200, help="trivial tasks for the overhead figures")
    args = ap.parse_args()
    load_before = os.getloadavg()
    print(f"fixturekit {__version__}, {os.cpu_count()} cores, load average {load_before[0]:.1f} "
          "(other work on the machine lowers the speed-up)", flush=True)
    print("the machine's own scaling (the ceiling of any speed-up here):", flush=True)
    machine = bench_machine()
    print("speed-up on real parts:", flush=True)
    speed = bench_speedup(args.parts, args.copies, args.repeats)
    after = bench_machine()  # the load of a shared machine changes: the ceiling before and after
    machine = {"before": machine, "after": after, "speedup": (machine["speedup"] + after["speedup"]) / 2}
    speed["machine_speedup"] = machine["speedup"]
    speed["efficiency_vs_machine"] = speed["speedup_2_over_1"] / machine["speedup"]
    print(f"  speed-up 2 workers over 1: {speed['speedup_2_over_1']:.2f}x (target >= 1.6x); "
          f"same results: {speed['same_results']} (best p within {speed['max_rel_diff_best_p']:.1e}); "
          f"{100 * speed['efficiency_vs_machine']:.0f}% of the machine's {machine['speedup']:.2f}x", flush=True)
    print("speed-up through the command line (fresh processes, what a user sees):", flush=True)
    cli = bench_cli_speedup(args.parts, args.copies, args.repeats)
    print(f"  speed-up 2 workers over 1: {cli['speedup_2_over_1']:.2f}x (target >= 1.6x)", flush=True)
    print("overhead per task:", flush=True)
    overhead = bench_overhead(args.tasks)
    result = {"version": __version__, "python": platform.python_version(), "cores": os.cpu_count(),
              "time": time.strftime("%Y-%m-%dT%H:%M:%S"), "load_average_before": load_before[0],
              "load_average_after": os.getloadavg()[0], "machine": machine, "speedup": speed, "cli_speedup": cli,
              "overhead": overhead}
    path = ROOT / "benchmarks" / "results" / "batch.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
