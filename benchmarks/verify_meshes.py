"""Measured (real slicer) vs estimated support saving over benchmark meshes.

For each mesh of ``--meshes`` (default ../shared/data/meshes, read-only), smallest files first: scale it so
its largest extent is ``--size`` mm when it is smaller than 20 mm or larger than 150 mm (unit meshes),
decompose it with the default settings (``slicerplug.app.decompose_model``: engine default samples, the
cost-model ranking), then ``slicerplug.verify.compare.verify_summary`` with each slicer of ``--slicers``.

*estimated* is summary.json ``estimated_saving`` (the cost model's saving of the chosen alternative);
*measured* = 1 - support(parts) / support(whole) on the support plastic in the slicer's G-code (the whole
in the cost model's least-support orientation); *gap* = measured - estimated, percentage points. The
median and worst |gap| per slicer are over the meshes whose whole needs support (>= 5 mm³ with that
slicer). Each mesh runs in its own process group with a timeout (``--timeout`` s); its result is cached
as JSON in ``--work`` after every stage, so a rerun resumes and a timeout keeps what finished.

    nice python benchmarks/verify_meshes.py --limit 28 --timeout 240 [--set layer_height_mm=0.3]
"""
from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
DEFAULT_MESHES = HERE.parent.parent / "shared" / "data" / "meshes"
SUFFIXES = (".stl", ".obj", ".off", ".ply")
SLICERS = ("prusaslicer", "curaengine")
NAMES = {"prusaslicer": "PrusaSlicer", "curaengine": "CuraEngine"}


def _prepare(src: Path, dst: Path, size_mm: float) -> float:
    import trimesh

    mesh = trimesh.load(str(src), force="mesh")
    ext = float(np.max(mesh.extents))
    scale = size_mm / ext if (ext < 20.0 or ext > 150.0) else 1.0
    if scale != 1.0:
        mesh.apply_scale(scale)
    mesh.export(str(dst))
    return scale


def _save(path: Path, res: dict) -> None:
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(res, indent=1))
    os.replace(tmp, path)


def one(mesh_path: str, work: str, *, size_mm: float, samples: int | None, sets: list[str], jobs: int,
        slicers: list[str], slice_timeout_s: float, rank: str = "saving_per_part") -> dict:
    """Decompose + verify one mesh (run in a child process); the cache file is rewritten after each stage."""
    from costmodel.profiles import load_profile
    from slicerplug.app import Options, decompose_model
    from slicerplug.decompose.pipeline import Params
    from slicerplug.verify.compare import verify_summary

    src = Path(mesh_path)
    out = Path(work) / src.stem
    out.mkdir(parents=True, exist_ok=True)
    cache = Path(work) / f"{src.stem}.json"
    model = out / f"{src.stem}.stl"
    res: dict = {"mesh": src.name, "scale": _prepare(src, model, size_mm)}
    prof = load_profile(None, overrides=sets)
    t0 = time.perf_counter()
    try:
        doc = decompose_model(model, out / "parts", Options(params=Params(samples=samples), profile=prof,
                                                            picture=False, rank=rank)).to_summary()
    except Exception as exc:  # noqa: BLE001 - a benchmark records every failure and goes on
        res["error"] = f"decomposition failed: {type(exc).__name__}: {str(exc)[:160]}"
        _save(cache, res)
        return res
    res.update(part_count=doc["part_count"], estimated_saving=doc["estimated_saving"],
               deficit_saving=doc.get("deficit_saving"), ranked="ranking" in doc,
               decompose_s=round(time.perf_counter() - t0, 1))
    _save(cache, res)
    for sl in slicers:
        t0 = time.perf_counter()
        try:
            v = verify_summary(out / "parts" / "summary.json", slicer=sl, profile=prof, jobs=jobs, write=False,
                               timeout_s=slice_timeout_s)
        except Exception as exc:  # noqa: BLE001
            res[sl] = {"error": f"{type(exc).__name__}: {str(exc)[:160]}"}
            _save(cache, res)
            continue
        res[sl] = {"measured_saving": v["measured_saving"], "costmodel_saving": v["costmodel_saving"],
                   "gap_points": v["gap_points"], "costmodel_gap_points": v["costmodel_gap_points"],
                   "whole_support_mm3": v["whole"].get("support_volume_mm3"),
                   "whole_costmodel_mm3": v["whole"]["costmodel"]["support_volume_mm3"],
                   "parts_support_mm3": v["parts_total"]["support_volume_mm3"],
                   "parts_costmodel_mm3": sum((p.get("costmodel") or {}).get("support_volume_mm3", 0.0)
                                              for p in v["parts"]),
                   "complete": v["complete"], "problems": v["problems"][:3], "note": v["measured_saving_note"],
                   "verify_s": round(time.perf_counter() - t0, 1)}
        _save(cache, res)
    res["done"] = True
    _save(cache, res)
    return res


def _pct(x) -> str:
    return "n/a" if x is None else f"{100 * x:.0f}%"


def _pts(x) -> str:
    return "n/a" if x is None else f"{x:+.1f}"


def _short(note: str, parts_mm3) -> str:
    if note.startswith("the whole model needs no support"):
        more = f", parts {parts_mm3:.0f} mm³" if parts_mm3 is not None and parts_mm3 >= 5 else ""
        return "whole needs no support" + more
    return note[:80]


def _stats(values) -> str:
    vals = [abs(v) for v in values if v is not None]
    if not vals:
        return "n/a"
    return f"median {np.median(vals):.1f}, worst {max(vals):.1f} (n = {len(vals)})"


def _run_child(f: Path, args, work: Path) -> None:
    cache = work / f"{f.stem}.json"
    cmd = [sys.executable, __file__, "--one", str(f), "--work", str(work), "--size", str(args.size),
           "--jobs", str(args.jobs), "--slicers", ",".join(args.slicers), "--timeout", str(args.timeout),
           "--rank", args.rank]
    if args.samples is not None:
        cmd += ["--samples", str(args.samples)]
    for item in args.set:
        cmd += ["--set", item]
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True)
    try:
        _, err = proc.communicate(timeout=args.timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)  # the child and the slicers it started
        proc.communicate()
        err = b""
        res = json.loads(cache.read_text()) if cache.exists() else {"mesh": f.name}
        if "part_count" not in res:
            res["error"] = f"timeout after {args.timeout:g} s (decomposition)"
        for sl in args.slicers:
            if "part_count" in res and sl not in res:
                res[sl] = {"error": f"timeout after {args.timeout:g} s"}
        res["done"] = True
        _save(cache, res)
    if not cache.exists():
        tail = (err or b"").decode(errors="replace").strip().splitlines()[-1:] or ["no message"]
        _save(cache, {"mesh": f.name, "error": f"child process died: {tail[0][:160]}", "done": True})
    print(f"{f.name}: {time.perf_counter() - t0:.0f} s", file=sys.stderr, flush=True)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--meshes", default=str(DEFAULT_MESHES))
    ap.add_argument("--work", default="/tmp/slicerplug-verify-bench")
    ap.add_argument("--limit", type=int, default=28, help="meshes to try (smallest files first)")
    ap.add_argument("--size", type=float, default=50.0, help="target size of unit meshes, mm")
    ap.add_argument("--samples", type=int, default=None, help="decomposition samples (default: the engine's)")
    ap.add_argument("--rank", default="saving_per_part", help="cost-model ranking (as `slicerplug decompose`)")
    ap.add_argument("--timeout", type=float, default=600.0, help="per mesh (decomposition + all slicers), s")
    ap.add_argument("--budget", type=float, default=None, help="start no new mesh after this many s")
    ap.add_argument("--jobs", type=int, default=2, help="slicer runs in parallel within a mesh")
    ap.add_argument("--slicers", default=",".join(SLICERS), help="comma-separated: prusaslicer,curaengine")
    ap.add_argument("--set", action="append", default=[], help="profile override KEY=VALUE (repeatable)")
    ap.add_argument("--one", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    args.slicers = [s.strip() for s in args.slicers.split(",") if s.strip()]
    bad = [s for s in args.slicers if s not in SLICERS]
    if bad or not args.slicers:
        print(f"--slicers: unknown {bad or 'empty'}; choose from {', '.join(SLICERS)}", file=sys.stderr)
        return 2
    work = Path(args.work)
    work.mkdir(parents=True, exist_ok=True)
    if args.one:
        one(args.one, str(work), size_mm=args.size, samples=args.samples, sets=args.set, jobs=args.jobs,
            slicers=args.slicers, slice_timeout_s=args.timeout, rank=args.rank)
        return 0
    root = Path(args.meshes)
    if not root.is_dir():
        print(f"{root}: mesh folder not found", file=sys.stderr)
        return 2
    files = sorted((p for p in root.iterdir() if p.suffix.lower() in SUFFIXES), key=lambda p: p.stat().st_size)
    files = files[: args.limit]
    t_start = time.perf_counter()
    rows = []
    for f in files:
        cache = work / f"{f.stem}.json"
        done = cache.exists() and json.loads(cache.read_text()).get("done")
        if not done:
            if args.budget is not None and time.perf_counter() - t_start > args.budget:
                print(f"{f.name}: not started (budget of {args.budget:g} s used)", file=sys.stderr)
                continue
            _run_child(f, args, work)
        rows.append(json.loads(cache.read_text()))
    print_table(rows, args.slicers)
    return 0


def print_table(rows: list[dict], slicers: list[str]) -> None:
    head = ["mesh", "parts", "estimated"]
    for sl in slicers:
        head += [f"{NAMES[sl]} measured", "gap"]
    head += ["cost model on part files", "support mm³ whole: cost model / " + " / ".join(NAMES[sl] for sl in slicers),
             "parts: cost model / " + " / ".join(NAMES[sl] for sl in slicers), "note"]
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    gaps = {sl: [] for sl in slicers}
    partial = {sl: [] for sl in slicers}  # meshes whose estimate is not a full saving (parts need support)
    for r in rows:
        if "error" in r:
            print("| " + " | ".join([r["mesh"]] + ["-"] * (len(head) - 2) + [f"skipped: {r['error']}"]) + " |")
            continue
        cells, notes = [], []
        for sl in slicers:
            v = r.get(sl, {})
            if "error" in v:
                cells += ["error", "-"]
                notes.append(f"{sl}: {v['error']}")
                continue
            cells += [_pct(v.get("measured_saving")), _pts(v.get("gap_points"))]
            if v.get("measured_saving") is not None:
                gaps[sl].append(v.get("gap_points"))
                if r["estimated_saving"] is not None and r["estimated_saving"] < 0.99:
                    partial[sl].append(v.get("gap_points"))
            if v.get("note"):
                notes.append(f"{sl}: {_short(v['note'], v.get('parts_support_mm3'))}")
        ok = [r[sl] for sl in slicers if "costmodel_saving" in r.get(sl, {})]
        cm = ok[0]["costmodel_saving"] if ok else None
        mm3 = []
        for key, cm_key in (("whole_support_mm3", "whole_costmodel_mm3"), ("parts_support_mm3", "parts_costmodel_mm3")):
            vals = [ok[0].get(cm_key) if ok else None] + [r.get(sl, {}).get(key) for sl in slicers]
            mm3.append(" / ".join("-" if v is None else f"{v:.0f}" for v in vals))
        print(f"| {r['mesh']} | {r['part_count']} | {_pct(r['estimated_saving'])} | {' | '.join(cells)} | "
              f"{_pct(cm)} | {' | '.join(mm3)} | {'; '.join(notes)} |")
    print()
    for sl in slicers:
        print(f"- {NAMES[sl]}: |measured - estimated| points over meshes whose whole needs support: "
              f"{_stats(gaps[sl])}; of them, those estimated below 99 %: {_stats(partial[sl])}")


if __name__ == "__main__":
    sys.exit(main())
