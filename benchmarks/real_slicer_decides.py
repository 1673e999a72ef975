"""A real slicer decides (issue 14 item 4): whole, the best single planar cut, the best pair of cuts
(3 parts), and ours, every part sliced by PrusaSlicer 2.5 with auto supports and measured by our
G-code evaluator (``export_vs_prusaslicer._measure``: support = ``support`` + ``support_interface``).

Items: every mesh of ``../shared/data/meshes`` (scaled as ``export_vs_prusaslicer`` does: under 20 mm or
over 150 mm -> 50 mm) and the paper-like models of ``slicerplug.testing.paperlike`` (about 80 mm).
An item is judged when its whole needs >= 5 mm³ of support in PrusaSlicer in its best axis orientation.

- **whole**: the 6 axis orientations, sliced in the order of a facet proxy's support (below);
  the least measured support is the whole. If one orientation needs < 5 mm³ the item needs no support
  and stops there.
- **one cut** (the oracle of ``export_vs_prusaslicer``): x, y, z planes at 10 %..90 % of the extent (7
  heights, 21 cuts) with manifold3d ``split_by_plane``; the half above prints with up = +n, the half below
  with up = -n (cut face on the bed); PrusaSlicer slices the ``--single-cuts`` cuts the proxy likes best
  (21 = all) and the least measured support wins.
- **two cuts** (3 parts): the ``--pair-first`` best single cuts (measured); each of their two halves is cut
  again by the 21 axis planes of its own extent; each new part prints along the axis (of 6) the proxy likes
  best, the untouched half cut face down or along its proxy-best axis (both sliced, the lesser kept).
  Per half the ``--pair-second`` best second cuts by the proxy; of those pairs the ``--pair-sliced`` with the
  least (measured untouched half + proxy of the two new parts) are sliced; the least measured support wins.
- **ours**: ``slicerplug.app.decompose_model(model, out, Options())`` (the defaults of ``slicerplug decompose``),
  wall seconds end to end,
  then ``verify_summary`` with PrusaSlicer (every part as written; pins not sliced). ``source`` from
  summary.json says which kind of answer won (cover, slope_cover, planar_cut, whole).

Parts are counted as files; where a part file holds several disconnected solids (a plane through a coil
cuts it into arcs) the table adds the number of bodies, for the two-cut baseline and for ours: each body
is a piece to glue.

Savings are against the whole in its best measured orientation (the least of the 6 axes and the cost
model's pick that ``verify_summary`` slices). Targets (issue 14): ours >= the best single cut on every
item (a tie within 2 points counts); where the best single cut leaves > 20 % of the support, ours saves
>= 90 % with <= 6 parts in <= 30 s end to end.

The facet proxy (only to choose what to slice): for the mesh placed with ``up`` as +z, the sum over
downward faces steeper than the profile's support threshold of (projected area x height above the bed).

Caching: every PrusaSlicer run is cached in ``WORK/slices/`` under the hash of the placed STL's bytes and
the slicer settings, so the whole, cut and pair measurements of a re-run are free, and ours is
re-decomposed every run (that is what is measured) but re-verified only when a part file changed
(``WORK/verify/``, keyed by the hash of the model and part files). ``WORK/items/NAME.json`` holds one
item's result; ``--report`` only prints the table from those.

    nice python benchmarks/real_slicer_decides.py [--meshes a.stl,b,helix] [--paperlike] [--jobs 2]
        [--single-cuts 21] [--pair-first 3] [--pair-second 3] [--pair-sliced 18] [--timeout 1200]
        [--stop-after MIN] [--work /tmp/slicerplug-real-slicer] [--report]

``--meshes`` names data meshes (with or without suffix) and paper-like models; ``--paperlike`` adds all
paper-like models (alone: only them); neither: every data mesh and every paper-like model.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import trimesh

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE))

import export_vs_prusaslicer as evp  # noqa: E402  (the slicer context, measuring, placing)
from planar_cut_baseline import scaled  # noqa: E402  (loaded like an input; under 20 / over 150 mm -> 50 mm)
from real_slicer_tables import misses, side_table, table  # noqa: E402  (the report)

DATA = evp.DATA
SUFFIXES = evp.SUFFIXES
AXES6 = evp.AXES6
FRACTIONS = evp.FRACTIONS
MIN_SUPPORT_MM3 = evp.MIN_SUPPORT_MM3
AXIS_NAMES = {(0, 0, 1): "+z", (0, 0, -1): "-z", (1, 0, 0): "+x", (-1, 0, 0): "-x", (0, 1, 0): "+y", (0, -1, 0): "-y"}


# ----------------------------------------------------------------------------- the package's entry points

def _cutting():
    from slicerplug.parts.cutting import to_manifold, to_trimesh

    return to_manifold, to_trimesh


def run_decompose(model: Path, out: Path) -> tuple[dict, str]:
    """Ours with the defaults every surface uses; (summary document, which entry point)."""
    from slicerplug.app import Options, decompose_model

    return decompose_model(model, out, Options()).to_summary(), "app.decompose_model"


def run_verify(out: Path, profile, timeout_s: float) -> dict:
    from slicerplug.verify.compare import verify_summary

    return verify_summary(out / "summary.json", slicer="prusaslicer", profile=profile, jobs=1, timeout_s=timeout_s)


# ----------------------------------------------------------------------------- items

def paperlike_names() -> list[str]:
    from slicerplug.testing.paperlike import MODELS

    return list(MODELS)


def item_mesh(spec: str) -> trimesh.Trimesh:
    if spec.startswith("paperlike:"):
        from slicerplug.testing.paperlike import MODELS

        return MODELS[spec.split(":", 1)[1]]()
    return scaled(Path(spec))


def item_name(spec: str) -> str:
    return spec.split(":", 1)[1] if spec.startswith("paperlike:") else Path(spec).name


# ----------------------------------------------------------------------------- proxy, cuts, cached slicing

def proxy_support(mesh: trimesh.Trimesh, up, threshold_deg: float) -> float:
    """Facet proxy of the support volume (mm³, an over-estimate: no self-shadowing, no infill density)."""
    v = evp._placed(mesh, up).vertices
    tri = v[np.asarray(mesh.faces)]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area2 = np.linalg.norm(cross, axis=1)
    ok = area2 > 1e-12
    nz = np.zeros(len(tri))
    nz[ok] = cross[ok, 2] / area2[ok]
    zc = tri[:, :, 2].mean(axis=1)
    over = (nz < -np.cos(np.radians(threshold_deg))) & (zc > 0.3)
    return float(np.sum(0.5 * area2[over] * -nz[over] * zc[over]))


def best_axis(mesh: trimesh.Trimesh, thr: float) -> tuple[tuple, float]:
    scores = [(proxy_support(mesh, a, thr), a) for a in AXES6]
    s, a = min(scores)
    return a, s


def axis_cuts(man, lo, hi) -> list[dict]:
    """The 21 axis-normal cuts of manifold ``man`` over the box lo..hi: {"cut", "n", "above", "below"}
    (manifolds in the input frame; empty sides dropped)."""
    out = []
    for axis in range(3):
        n = np.eye(3)[axis]
        for f in FRACTIONS:
            off = float(lo[axis] + f * (hi[axis] - lo[axis]))
            above, below = man.split_by_plane(tuple(float(x) for x in n), off)
            if above.is_empty() or below.is_empty():
                continue
            out.append({"cut": f"{'xyz'[axis]} at {f:.0%}", "n": tuple(int(x) for x in n), "above": above,
                        "below": below})
    return out


class Slicer:
    """PrusaSlicer runs cached by (placed STL bytes, settings)."""

    def __init__(self, ctx, folder: Path, cache: Path):
        self.ctx, self.folder, self.cache = ctx, folder, cache
        cache.mkdir(parents=True, exist_ok=True)
        settings = Path(ctx.settings_file).read_bytes() if ctx.settings_file else b""
        self.salt = hashlib.sha1(settings + str(ctx.tool.executable).encode()).hexdigest()[:12]
        self.runs = self.hits = 0
        self.slice_s = 0.0

    def measure(self, items: list[tuple[str, trimesh.Trimesh]]) -> dict:
        """{label: measured dict (support_volume_mm3, filament_mm, mass_g, time_s, ...) or {"error"}}."""
        out, todo = {}, []
        for label, mesh in items:
            data = trimesh.exchange.stl.export_stl(mesh)
            key = hashlib.sha1(data + self.salt.encode()).hexdigest()
            path = self.cache / f"{key}.json"
            if path.exists():
                out[label] = json.loads(path.read_text())
                self.hits += 1
            else:
                todo.append((label, mesh, path))
        if todo:
            res = evp.slice_many(self.ctx, [(f"s{i:03d}", m) for i, (_l, m, _p) in enumerate(todo)], self.folder,
                                 planner=True)
            for i, (label, _m, path) in enumerate(todo):
                r = res[f"s{i:03d}"]
                self.runs += 1
                self.slice_s += float(r.get("slice_wall_s", 0.0))
                if "error" not in r:
                    evp._dump(path, r)
                out[label] = r
        return out


FIELDS = ("support_volume_mm3", "filament_mm", "mass_g", "time_s")


def _sum(runs: list[dict]) -> dict:
    bad = [r for r in runs if "error" in r]
    if bad:
        return {"error": bad[0]["error"]}
    return {k: float(sum(r[k] or 0.0 for r in runs)) for k in FIELDS}


# ----------------------------------------------------------------------------- the four columns

def whole_column(sl: Slicer, mesh, thr) -> dict:
    order = sorted(AXES6, key=lambda a: proxy_support(mesh, a, thr))
    runs = {}
    for a in order:
        r = sl.measure([("w", evp._placed(mesh, a))])["w"]
        runs[AXIS_NAMES[a]] = r
        if "error" not in r and r["support_volume_mm3"] < MIN_SUPPORT_MM3:
            break
    ok = {k: r for k, r in runs.items() if "error" not in r}
    out = {"runs": runs}
    if ok:
        k = min(ok, key=lambda k: (ok[k]["support_volume_mm3"], ok[k]["filament_mm"]))
        out["best"] = {"up": k, **{f: ok[k][f] for f in FIELDS}}
    return out


def single_column(sl: Slicer, man, mesh, thr, k: int, to_trimesh) -> tuple[dict, list[dict]]:
    cuts = axis_cuts(man, *mesh.bounds)
    for c in cuts:
        c["above_m"], c["below_m"] = to_trimesh(c["above"]), to_trimesh(c["below"])
        n = np.array(c["n"], dtype=float)
        c["proxy"] = proxy_support(c["above_m"], n, thr) + proxy_support(c["below_m"], -n, thr)
    chosen = sorted(cuts, key=lambda c: c["proxy"])[:k]
    items = []
    for i, c in enumerate(chosen):
        n = np.array(c["n"], dtype=float)
        items += [(f"{i}a", evp._placed(c["above_m"], n)), (f"{i}b", evp._placed(c["below_m"], -n))]
    res = sl.measure(items)
    rows = []
    for i, c in enumerate(chosen):
        c["runs"] = (res[f"{i}a"], res[f"{i}b"])
        c["measured"] = _sum(list(c["runs"]))
        if "error" not in c["measured"]:
            rows.append(c)
    rows.sort(key=lambda c: (round(c["measured"]["support_volume_mm3"], 1), c["measured"]["filament_mm"]))
    out = {"cuts_total": len(cuts), "cuts_sliced": len(chosen),
           "cuts": [{"cut": c["cut"], "proxy_mm3": round(c["proxy"], 1), **c["measured"]} for c in chosen]}
    if rows:
        out["best"] = {"cut": rows[0]["cut"], **rows[0]["measured"]}
    return out, rows


def pair_column(sl: Slicer, singles: list[dict], thr, first: int, second: int, sliced: int, to_trimesh) -> dict:
    cands = []
    for c in singles[:first]:
        n = np.array(c["n"], dtype=float)
        halves = {"above": (c["above"], c["above_m"], n, c["runs"][0]), "below": (c["below"], c["below_m"], -n,
                                                                                   c["runs"][1])}
        for side, (hman, _hm, _hup, _hrun) in halves.items():
            other = "below" if side == "above" else "above"
            oman, om, oup, orun = halves[other]
            hmesh = to_trimesh(hman)
            per_half = []
            for c2 in axis_cuts(hman, *hmesh.bounds):
                p1, p2 = to_trimesh(c2["above"]), to_trimesh(c2["below"])
                (u1, s1), (u2, s2) = best_axis(p1, thr), best_axis(p2, thr)
                per_half.append({"first": c["cut"], "cut_half": side, "second": c2["cut"], "parts": (p1, p2),
                                 "ups": (u1, u2), "proxy": s1 + s2, "other": (om, oup, orun)})
            per_half.sort(key=lambda d: d["proxy"])
            cands += per_half[:second]
    for d in cands:
        orun = d["other"][2]
        d["rank"] = (orun.get("support_volume_mm3", np.inf) if "error" not in orun else np.inf) + d["proxy"]
    cands.sort(key=lambda d: d["rank"])
    chosen = cands[:sliced]
    rows = []
    for i, d in enumerate(chosen):
        om, oup, orun = d["other"]
        ou, _ = best_axis(om, thr)
        items = [("p1", evp._placed(d["parts"][0], d["ups"][0])), ("p2", evp._placed(d["parts"][1], d["ups"][1]))]
        if not np.allclose(ou, oup):
            items.append(("o", evp._placed(om, ou)))
        res = sl.measure(items)
        other = [orun] + ([res["o"]] if "o" in res else [])
        other_ok = [r for r in other if "error" not in r]
        o_best = min(other_ok, key=lambda r: r["support_volume_mm3"]) if other_ok else other[0]
        o_up = AXIS_NAMES.get(tuple(int(round(x)) for x in (ou if o_best is not orun else oup)), "?")
        tot = _sum([o_best, res["p1"], res["p2"]])
        row = {"cuts": f"{d['first']}, then {d['cut_half']} half {d['second']}", "proxy_mm3": round(d["proxy"], 1),
               "ups": [o_up, AXIS_NAMES[tuple(d["ups"][0])], AXIS_NAMES[tuple(d["ups"][1])]],
               "bodies": sum(_bodies(m) for m in (om, *d["parts"])), **tot}
        rows.append(row)
    ok = [r for r in rows if "error" not in r]
    out = {"candidates": len(cands), "sliced": len(chosen), "pairs": rows}
    if ok:
        out["best"] = min(ok, key=lambda r: (round(r["support_volume_mm3"], 1), r["filament_mm"]))
    return out


def _bodies(mesh: trimesh.Trimesh) -> int:
    """Disconnected solids in one part file: each is a piece to glue (a cut through a coil makes several)."""
    return int(mesh.body_count) if len(mesh.faces) else 0


def _files_hash(folder: Path, doc: dict, model: Path) -> str:
    h = hashlib.sha1(model.read_bytes())
    for p in doc.get("parts", []):
        if p.get("file"):
            h.update(p["file"].encode())
            h.update((folder / p["file"]).read_bytes())
    return h.hexdigest()


def ours_column(model: Path, out: Path, profile, cache: Path, timeout_s: float) -> dict:
    t0 = time.perf_counter()
    doc, entry = run_decompose(model, out)
    wall = time.perf_counter() - t0
    key = _files_hash(out, doc, model)
    vpath = cache / f"{key}.json"
    cache.mkdir(parents=True, exist_ok=True)
    if vpath.exists():
        v, reused = json.loads(vpath.read_text()), True
    else:
        v, reused = run_verify(out, profile, timeout_s), False
        if v.get("complete"):
            evp._dump(vpath, {k: v[k] for k in ("complete", "whole", "parts", "parts_total", "measured_saving",
                                                "problems")})
    printed = [p for p in doc["parts"] if p.get("file")]
    bodies = sum(_bodies(trimesh.load(out / p["file"], force="mesh")) for p in printed)
    w = v["whole"]
    return {"entry": entry, "source": doc.get("source"), "part_count": doc["part_count"], "printed": len(printed),
            "bodies": bodies,
            "estimated_saving": doc.get("estimated_saving"), "seconds": round(wall, 1),
            "timing_s": doc.get("timing_s"), "alternatives": [
                {k: a.get(k) for k in ("part_count", "source", "estimated_saving")} for a in doc.get("alternatives") or []],
            "complete": v["complete"], "verify_reused": reused,
            "verify_whole": {"up": w.get("up"), **{k: w.get(k) for k in FIELDS}, "error": w.get("error")},
            "parts_total": v["parts_total"], "problems": (v.get("problems") or [])[:4],
            "part_support_mm3": [p.get("support_volume_mm3") for p in v["parts"]]}


def child(spec: str, work: Path, args) -> None:
    from costmodel.profiles import load_profile

    name = item_name(spec)
    folder = work / "runs" / Path(name).stem
    folder.mkdir(parents=True, exist_ok=True)
    res_path = work / "items" / f"{Path(name).stem}.json"
    t0 = time.perf_counter()
    mesh = item_mesh(spec)
    model = folder / f"{Path(name).stem}.stl"
    mesh.export(str(model))
    thr = float(load_profile(None).effective_threshold_deg)
    res = {"item": name, "kind": "paperlike" if spec.startswith("paperlike:") else "mesh",
           "triangles": len(mesh.faces), "extent_mm": round(float(max(mesh.extents)), 1)}
    with tempfile.TemporaryDirectory(prefix="rsd-", dir=folder) as tmp:
        ctx = evp._context([], Path(tmp), 1, args.slice_timeout)
        sl = Slicer(ctx, Path(tmp), work / "slices")
        to_manifold, to_trimesh = _cutting()
        res["whole"] = whole_column(sl, mesh, thr)
        wb = res["whole"].get("best")
        res["needs_support"] = bool(wb and wb["support_volume_mm3"] >= MIN_SUPPORT_MM3)
        if res["needs_support"]:
            t1 = time.perf_counter()
            man = to_manifold(mesh)
            res["single"], singles = single_column(sl, man, mesh, thr, args.single_cuts, to_trimesh)
            res["single"]["seconds"] = round(time.perf_counter() - t1, 1)
            t1 = time.perf_counter()
            res["pair"] = pair_column(sl, singles, thr, args.pair_first, args.pair_second, args.pair_sliced, to_trimesh)
            res["pair"]["seconds"] = round(time.perf_counter() - t1, 1)
            try:
                res["ours"] = ours_column(model, folder / "parts", ctx.profile, work / "verify", args.slice_timeout)
            except Exception as exc:  # noqa: BLE001 - a benchmark records every failure and goes on
                res["ours"] = {"error": f"{type(exc).__name__}: {str(exc)[:300]}"}
        res["slicer_runs"], res["slicer_cache_hits"] = sl.runs, sl.hits
        res["slice_wall_s"] = round(sl.slice_s, 1)
    res["seconds"] = round(time.perf_counter() - t0, 1)
    res["commit"] = _commit()
    res["finished"] = time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime())
    evp._dump(res_path, res)


def _commit() -> str:
    try:
        head = subprocess.run(["git", "-C", str(HERE.parent), "rev-parse", "--short", "HEAD"], capture_output=True,
                              text=True, check=False).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(HERE.parent), "status", "--porcelain", "--", "slicerplug", "costmodel"],
                               capture_output=True, text=True, check=False).stdout.strip()
        return head + ("+dirty" if dirty else "")
    except OSError:
        return "?"


# ----------------------------------------------------------------------------- driver

def _specs(args) -> list[str]:
    pl = paperlike_names()
    files = sorted((p for p in DATA.iterdir() if p.suffix.lower() in SUFFIXES), key=lambda p: p.stat().st_size)
    by_name = {p.name: p for p in files} | {p.stem: p for p in files}
    if args.meshes is None and not args.paperlike:
        return [f"paperlike:{n}" for n in pl] + [str(p) for p in files]
    out = []
    for n in (args.meshes.split(",") if args.meshes and args.meshes != "none" else []):
        if n in pl:
            out.append(f"paperlike:{n}")
        elif n in by_name:
            out.append(str(by_name[n]))
        else:
            raise SystemExit(f"unknown mesh or paper-like model: {n}")
    if args.paperlike:
        out = [f"paperlike:{n}" for n in pl if f"paperlike:{n}" not in out] + out
    return out


def _run_child(spec: str, work: Path, args) -> None:
    name = item_name(spec)
    res_path = work / "items" / f"{Path(name).stem}.json"
    cmd = [sys.executable, __file__, "--one", spec, "--work", str(work), "--single-cuts", str(args.single_cuts),
           "--pair-first", str(args.pair_first), "--pair-second", str(args.pair_second), "--pair-sliced",
           str(args.pair_sliced), "--slice-timeout", str(args.slice_timeout)]
    t0 = time.perf_counter()
    if res_path.exists():
        res_path.unlink()
    try:
        proc = subprocess.run(cmd, timeout=args.timeout, check=False, capture_output=True, text=True)
        tail = (proc.stderr or "").strip().splitlines()[-1:] if proc.returncode else []
    except subprocess.TimeoutExpired:
        tail = [f"timeout after {args.timeout:g} s"]
    if not res_path.exists():
        evp._dump(res_path, {"item": name, "error": (tail or ["child process died"])[0][:300],
                             "finished": time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime())})
    print(f"{name}: {time.perf_counter() - t0:.0f} s", file=sys.stderr, flush=True)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--meshes", default=None, help="comma-separated data meshes and/or paper-like models")
    ap.add_argument("--paperlike", action="store_true", help="add every paper-like model")
    ap.add_argument("--jobs", type=int, default=2, help="items in parallel (each slices one at a time)")
    ap.add_argument("--work", default="/tmp/slicerplug-real-slicer")
    ap.add_argument("--timeout", type=float, default=1200.0, help="per item, s")
    ap.add_argument("--slice-timeout", type=float, default=180.0, help="per PrusaSlicer run, s")
    ap.add_argument("--single-cuts", type=int, default=21, help="single cuts sliced (the proxy's best; 21 = all)")
    ap.add_argument("--pair-first", type=int, default=3, help="best single cuts whose halves are cut again")
    ap.add_argument("--pair-second", type=int, default=3, help="second cuts per half kept by the proxy")
    ap.add_argument("--pair-sliced", type=int, default=18, help="pairs sliced (the least estimated)")
    ap.add_argument("--stop-after", type=float, default=None, help="start no new item after this many minutes")
    ap.add_argument("--report", action="store_true", help="only print the tables from WORK/items")
    ap.add_argument("--one", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    work = Path(args.work)
    (work / "items").mkdir(parents=True, exist_ok=True)
    if args.one:
        child(args.one, work, args)
        return 0
    specs = _specs(args)
    if not args.report:
        t0 = time.perf_counter()

        def go(spec):
            if args.stop_after is not None and time.perf_counter() - t0 > 60 * args.stop_after:
                print(f"{item_name(spec)}: not started (--stop-after)", file=sys.stderr, flush=True)
                return
            _run_child(spec, work, args)

        with ThreadPoolExecutor(max_workers=max(1, args.jobs)) as pool:
            list(pool.map(go, specs))
    results = []
    for spec in specs:
        p = work / "items" / f"{Path(item_name(spec)).stem}.json"
        if p.exists():
            results.append(json.loads(p.read_text()))
    print("\n".join(table(results)))
    print()
    print("\n".join(side_table(results)))
    print("\nMisses:\n")
    print("\n".join(misses(results)) or "- none")
    commits = sorted({r.get("commit", "?") for r in results})
    times = sorted(r["finished"] for r in results if r.get("finished"))
    print(f"\ncommits: {', '.join(commits)}; items finished {times[0] if times else '-'} .. {times[-1] if times else '-'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
