"""The engine on real shapes: Kimia-99 silhouettes and the meshes of ../shared/data (issue 2).

Per shape the paper's Table 1 quantities: #cells, #blocks, #candidates (of the best solution's k),
part count, estimated saving (eq. 5), pd_score (eq. 6), seconds; failures are listed with their
one-line error. Each shape runs in a child process with a time limit, so one slow shape cannot stall
the table.

    python benchmarks/decomposition_real.py [--kimia] [--meshes] [--timeout 300] [--pictures DIR]
"""
from __future__ import annotations

import argparse
import multiprocessing as mp
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

DATA = Path(__file__).resolve().parents[2] / "shared" / "data"


def _one(path: str, pictures: str | None, q):
    try:
        from slicerplug.app import Options, decompose_model
        from slicerplug.decompose.pipeline import Params

        out = Path(pictures) / Path(path).stem if pictures else None
        t = time.perf_counter()
        if out is None:
            import tempfile

            with tempfile.TemporaryDirectory() as tmp:
                doc = decompose_model(path, tmp, Options(params=Params(), export=False, picture=False)).to_summary()
        else:
            doc = decompose_model(path, out, Options(params=Params(), export=False, picture=True)).to_summary()
        secs = time.perf_counter() - t
        c = doc["counts"]
        q.put(dict(ok=True, cells=c["cells"], blocks=c["blocks"], cands=c["candidates"], parts=doc["part_count"],
                   source=doc.get("source", "cover"),
                   saving=doc["estimated_saving"], pd=doc["pd_score"], whole=doc["whole"]["pyramidality"],
                   secs=secs, stages=doc["timing_s"]))
    except Exception as exc:  # noqa: BLE001 - a benchmark row records any failure
        q.put(dict(ok=False, error=f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}"))


def run(paths, timeout: float, pictures: str | None):
    rows = []
    ctx = mp.get_context("fork")
    for path in paths:
        q = ctx.Queue()
        p = ctx.Process(target=_one, args=(str(path), pictures, q))
        t = time.perf_counter()
        p.start()
        p.join(timeout)
        if p.is_alive():
            p.kill()
            p.join()
            r = dict(ok=False, error=f"timeout after {timeout:.0f} s")
        else:
            r = q.get() if not q.empty() else dict(ok=False, error=f"crashed (exit {p.exitcode})")
        r["name"] = path.name
        r.setdefault("secs", time.perf_counter() - t)
        rows.append(r)
        msg = (f"{r['parts']} parts saving {r['saving']:.2f} cells {r['cells']} blocks {r['blocks']}"
               if r["ok"] else r["error"])
        print(f"  {path.name:36s} {r['secs']:6.1f}s {msg}", file=sys.stderr, flush=True)
    return rows


def table(rows, title):
    ok = [r for r in rows if r["ok"]]
    lines = [f"**{title}**: {len(ok)}/{len(rows)} decomposed; median {statistics.median(r['secs'] for r in ok):.1f} s, "
             f"median parts {statistics.median(r['parts'] for r in ok)}, median estimated saving "
             f"{statistics.median(r['saving'] for r in ok):.2f}" if ok else f"**{title}**: none decomposed", "",
             "Best solution by source: " + ", ".join(f"{k} {v}" for k, v in sorted(
                 {src: sum(1 for r in ok if r["source"] == src) for src in {r["source"] for r in ok}}.items())), "",
             "| shape | whole pym | #cells | #blocks | #candidates | parts | source | est. saving (5) | pd_score (6) | s |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if r["ok"]:
            lines.append(f"| {r['name']} | {r['whole']:.2f} | {r['cells']} | {r['blocks']} | {r['cands']} | {r['parts']} "
                         f"| {r['source']} | {r['saving']:.2f} | {r['pd']:.3f} | {r['secs']:.1f} |")
        else:
            lines.append(f"| {r['name']} | failed: {r['error']} | | | | | | | | {r['secs']:.1f} |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--kimia", action="store_true")
    ap.add_argument("--meshes", action="store_true")
    ap.add_argument("--timeout", type=float, default=300)
    ap.add_argument("--pictures", default=None)
    args = ap.parse_args()
    if not DATA.exists():
        sys.exit(f"{DATA} not found")
    if args.kimia or not args.meshes:
        rows = run(sorted((DATA / "shapes2d" / "kimia99").glob("*")), args.timeout, args.pictures)
        print(table(rows, "Kimia-99 (2D)"))
    if args.meshes or not args.kimia:
        rows = run(sorted((DATA / "meshes").glob("*")), args.timeout, args.pictures)
        print(table(rows, "meshes (3D)"))


if __name__ == "__main__":
    main()
