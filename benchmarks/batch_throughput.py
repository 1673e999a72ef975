"""Batch throughput: models per minute with 1 and 2 workers (local pool, optionally a Dask LocalCluster),
the scaling ratio, and the time to the first finished model.

    python benchmarks/batch_throughput.py [--models 10] [--samples 2000] [--max-parts 8] [--time-limit 10]
                                        [--workers 1,2] [--dask]

Models: the ``--models`` smallest files (by size) of ../shared/data/meshes (or ``--data DIR``). Each
configuration runs into a fresh temp folder (no resume), the full task per model: load, decompose,
export parts, picture, cost model whole vs parts. Prints a markdown table.
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from slicerplug.app import Options
from slicerplug.batch import run_batch  # noqa: E402
from slicerplug.decompose.pipeline import Params  # noqa: E402
from slicerplug.input.shape import MESH_SUFFIXES  # noqa: E402


def _models(data: Path, n: int) -> list[Path]:
    files = [p for p in (data / "meshes").iterdir() if p.suffix.lower() in MESH_SUFFIXES]
    return sorted(files, key=lambda p: (p.stat().st_size, p.name))[:n]


def _one(label: str, models, options, **kw) -> dict:
    with tempfile.TemporaryDirectory(prefix="batch-bench-") as out:
        t0 = time.perf_counter()
        report = run_batch(models, out, options=options, **kw)
        wall = time.perf_counter() - t0
    c = report.counts()
    return {"label": label, "wall_s": wall, "first_s": report.first_result_s, "ok": c["ok"], "failed": c["failed"],
            "per_min": 60.0 * len(models) / wall,
            "task_s": sum(r["seconds"] or 0 for r in report.rows), "errors": [r["error"] for r in report.rows if r["status"] != "ok"]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=ROOT.parent / "shared" / "data")
    ap.add_argument("--models", type=int, default=10)
    ap.add_argument("--samples", type=int, default=2000)
    ap.add_argument("--max-parts", type=int, default=8)
    ap.add_argument("--time-limit", type=float, default=10.0, help="CP-SAT limit per solve, s")
    ap.add_argument("--workers", default="1,2")
    ap.add_argument("--dask", action="store_true", help="also run on a 2-worker Dask LocalCluster (loopback)")
    args = ap.parse_args(argv)
    if not (args.data / "meshes").is_dir():
        print(f"no data at {args.data}/meshes: nothing to measure")
        return 0
    models = _models(args.data, args.models)
    load0 = os.getloadavg()[0]
    options = Options(params=Params(samples=args.samples, max_parts=args.max_parts, time_limit_s=args.time_limit))
    results = [_one(f"local pool, {w} worker(s)", models, options, workers=int(w)) for w in args.workers.split(",")]
    if args.dask:
        from distributed import Client, LocalCluster

        t0 = time.perf_counter()
        with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                          dashboard_address=None) as cluster, Client(cluster) as client:
            start = time.perf_counter() - t0
            r = _one("Dask LocalCluster, 2 workers", models, options, client=client)
            r["label"] += f" (cluster start {start:.1f} s, not counted)"
            results.append(r)
    base = results[0]["wall_s"]
    print(f"{len(models)} models ({', '.join(p.name for p in models)}), samples {args.samples}, "
          f"max parts {args.max_parts}, CP-SAT limit {args.time_limit} s, "
          f"load average (1 min) at start {load0:.1f}, at end {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores\n")
    print("| configuration | models ok / failed | wall s | models/min | speed-up vs first row | first result s "
          "| sum of task s |")
    print("|---|---|---|---|---|---|---|")
    for r in results:
        print(f"| {r['label']} | {r['ok']} / {r['failed']} | {r['wall_s']:.1f} | {r['per_min']:.2f} | "
              f"{base / r['wall_s']:.2f} | {r['first_s']:.1f} | {r['task_s']:.1f} |")
    errs = sorted({e for r in results for e in r["errors"]})
    if errs:
        print("\nfailures: " + "; ".join(errs))
    return 0


if __name__ == "__main__":
    sys.exit(main())
