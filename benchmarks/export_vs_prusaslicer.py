"""A real slicer decides (issue 5): our exported parts vs the whole model vs the best single planar cut,
all sliced by PrusaSlicer 2.5 with auto supports and measured by our G-code evaluator.

Per mesh of ``--meshes`` (smallest files first; meshes smaller than 20 mm or larger than 150 mm scaled
to 50 mm with ``planar_cut_baseline.scaled``), in a child process with a timeout:

- **whole**: sliced in the cost model's best orientation (what ``slicerplug.verify.compare`` uses) and in each
  of the 6 axis orientations; a mesh whose whole needs < 5 mm3 of support in the cost model's
  orientation is reported as "needs no support" and not counted.
- **ours**: ``slicerplug.app.decompose_model`` with the defaults of ``slicerplug decompose`` (cost-model
  ranking ``saving_per_part``, connectors pins), then ``slicerplug.verify.compare.verify_summary`` (PrusaSlicer):
  every exported part sliced as written; measured saving = 1 - support(parts) / support(whole),
  ``estimated_saving`` from summary.json, gap = measured - estimated (points). Pins are not sliced.
- **baseline**: axis-normal planes (x, y, z) at 7 heights (10 %..90 % of the extent) cut with
  manifold3d ``split_by_plane``; the half above the plane printed with up = +n, the one below with
  up = -n (cut face on z = 0); both halves sliced; the cut with the least measured support wins.
  With ``--baseline-cuts K`` (or automatically when the whole takes > ``--slow-slice`` s to slice) only
  the K cuts with the least cost-model support are sliced.

The 3D shapes with an exact 2-part decomposition (``slicerplug.testing.synthetic.random_2pd``, the generator
of benchmarks/decomposition_2pd.py, seeds ``--seed`` + i) are judged the same way: ours must cut
the support filament by >= 80 % against the whole in its best orientation (the least measured
support of the cost model's orientation and the 6 axes); the ground-truth 2-part cut is sliced too.

The mesh-only measurements (whole, baseline) do not depend on the decomposition engine and are cached
in ``WORK/base_*.json``; ours in ``WORK/ours_*.json`` (``--phase base`` computes only the former).
Reruns resume from the cache; ``--redo-ours`` recomputes ours.

    python benchmarks/export_vs_prusaslicer.py [--count 18] [--cases2pd 10] [--timeout 300]
        [--work /tmp/slicerplug-export-vs-prusa] [--names over_t.stl,hook.stl] [--set KEY=VALUE]
"""
from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE))

DATA = HERE.parents[1] / "shared" / "data" / "meshes"
SUFFIXES = (".stl", ".obj", ".off", ".ply")
AXES6 = ((0, 0, 1), (0, 0, -1), (1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0))
FRACTIONS = np.linspace(0.1, 0.9, 7)
MIN_SUPPORT_MM3 = 5.0  # below this the whole "needs no support" (as in slicerplug.verify.compare)
TIE_MM3, TIE_SHARE = 5.0, 0.05  # ours and the baseline tie within max(5 mm3, 5 % of the larger)


@dataclass(frozen=True)
class Ctx:
    tool: object
    profile: object
    settings_file: str
    jobs: int
    timeout_s: float


def _context(sets: list[str], folder: Path, jobs: int, timeout_s: float) -> Ctx:
    from costmodel.profiles import load_profile
    from slicerplug.verify.slicers import find_slicer, write_settings

    tool = find_slicer("prusaslicer")
    prof = load_profile(None, overrides=sets)
    return Ctx(tool, prof, write_settings(tool, prof, folder), jobs, timeout_s)


def _measure(gcode: str, profile, *, planner: bool) -> dict:
    from costmodel.gcode import evaluate_gcode

    c = evaluate_gcode(gcode, profile=profile, planner=planner)
    sup = [c.per_feature[f] for f in ("support", "support_interface")]
    return {"support_volume_mm3": float(sum(r["volume_mm3"] for r in sup)),
            "support_filament_mm": float(sum(r["filament_mm"] for r in sup)),
            "filament_mm": float(c.filament_mm), "mass_g": float(c.mass_g),
            "time_s": float(c.time_s) if planner else None}


def _placed(mesh: trimesh.Trimesh, up) -> trimesh.Trimesh:
    from costmodel.mesh.cost import place

    return trimesh.Trimesh(place(np.asarray(mesh.vertices, dtype=float), up), np.asarray(mesh.faces), process=False)


def slice_many(ctx: Ctx, items: list[tuple[str, trimesh.Trimesh]], folder: Path, *, planner: bool) -> dict:
    """Slice each (key, placed mesh) with PrusaSlicer; {key: measured dict or {"error": ...}}."""
    from slicerplug.verify.slicers import slice_stl

    def one(key, mesh):
        stl, gcode = folder / f"{key}.stl", folder / f"{key}.gcode"
        mesh.export(str(stl))
        run = slice_stl(ctx.tool, stl, gcode, ctx.profile, settings_file=ctx.settings_file, timeout_s=ctx.timeout_s)
        if not run.ok:
            return {"error": run.error, "slice_wall_s": round(run.wall_s, 2)}
        try:
            return {**_measure(str(gcode), ctx.profile, planner=planner), "slice_wall_s": round(run.wall_s, 2)}
        except Exception as exc:  # noqa: BLE001 - a benchmark records every failure and goes on
            return {"error": f"G-code evaluation failed: {exc}"}

    with ThreadPoolExecutor(max_workers=ctx.jobs) as pool:
        futs = {k: pool.submit(one, k, m) for k, m in items}
        return {k: f.result() for k, f in futs.items()}


def whole_runs(ctx: Ctx, mesh: trimesh.Trimesh, folder: Path) -> dict:
    """The whole in the cost model's best orientation (with print time) and in the 6 axis orientations."""
    import costmodel

    cm = costmodel.estimate(mesh, ctx.profile)
    best = slice_many(ctx, [("whole_cm", _placed(mesh, cm.up))], folder, planner=True)["whole_cm"]
    out = {"cm_up": [round(float(x), 6) for x in cm.up], "cm_support_mm3": float(cm.support_volume_mm3),
           "cm_orientation": best, "axes": {}}
    if "error" in best or best["support_volume_mm3"] < MIN_SUPPORT_MM3:
        return out
    axes = [(f"whole_{'+-'[a[0] + a[1] + a[2] < 0]}{'xyz'[int(np.argmax(np.abs(a)))]}", a) for a in AXES6]
    res = slice_many(ctx, [(k, _placed(mesh, a)) for k, a in axes], folder, planner=False)
    out["axes"] = {k[6:]: v for k, v in res.items()}
    return out


def best_whole_support(base: dict, key: str = "support_volume_mm3") -> float | None:
    """Least measured support of the whole over the cost model's orientation and the 6 axes."""
    runs = [base["whole"]["cm_orientation"], *base["whole"]["axes"].values()]
    vals = [r[key] for r in runs if "error" not in r]
    return min(vals) if vals else None


def planar_cuts(mesh: trimesh.Trimesh) -> list[dict]:
    """Every axis-normal cut at FRACTIONS: {"cut", "above", "below"} with both halves placed cut face down."""
    from slicerplug.parts.cutting import checked, to_manifold, to_trimesh

    solid = to_manifold(mesh)
    lo, hi = mesh.bounds
    out = []
    for axis in range(3):
        n = np.eye(3)[axis]
        for f in FRACTIONS:
            off = float(lo[axis] + f * (hi[axis] - lo[axis]))
            above, below = checked(solid.split_by_plane(tuple(n), off), f"split at {'xyz'[axis]} {f:.0%}")
            if above.is_empty() or below.is_empty():
                continue
            out.append({"cut": f"{'xyz'[axis]} at {f:.0%}", "above": _placed(to_trimesh(above), n),
                        "below": _placed(to_trimesh(below), -n)})
    return out


def baseline(ctx: Ctx, mesh: trimesh.Trimesh, folder: Path, *, max_cuts: int) -> dict:
    """The best single planar cut by PrusaSlicer's measured support (both halves summed)."""
    from planar_cut_baseline import support as cm_support

    cuts = planar_cuts(mesh)
    for c in cuts:
        c["cm_support_mm3"] = cm_support(c["above"], (0, 0, 1), ctx.profile) + cm_support(c["below"], (0, 0, 1),
                                                                                        ctx.profile)
    chosen = sorted(cuts, key=lambda c: c["cm_support_mm3"])[:max_cuts] if max_cuts < len(cuts) else cuts
    items = []
    for i, c in enumerate(chosen):
        items += [(f"cut{i:02d}_above", c["above"]), (f"cut{i:02d}_below", c["below"])]
    res = slice_many(ctx, items, folder, planner=False)
    rows = []
    for i, c in enumerate(chosen):
        a, b = res[f"cut{i:02d}_above"], res[f"cut{i:02d}_below"]
        row = {"cut": c["cut"], "cm_support_mm3": round(c["cm_support_mm3"], 3), "index": i}
        if "error" in a or "error" in b:
            row["error"] = a.get("error") or b.get("error")
        else:
            row.update({k: a[k] + b[k] for k in ("support_volume_mm3", "support_filament_mm", "filament_mm", "mass_g")})
        rows.append(row)
    ok = [r for r in rows if "error" not in r]
    out = {"cuts_total": len(cuts), "cuts_sliced": len(chosen), "cuts": [{k: v for k, v in r.items() if k != "index"}
                                                                         for r in rows]}
    if not ok:
        return out
    win = min(ok, key=lambda r: (round(r["support_volume_mm3"], 1), r["filament_mm"]))
    # print time of the winning halves (the planner is skipped for the others)
    i = win["index"]
    t = [_measure(str(folder / f"cut{i:02d}_{h}.gcode"), ctx.profile, planner=True)["time_s"] for h in ("above", "below")]
    out["best"] = {**{k: v for k, v in win.items() if k != "index"}, "time_s": float(sum(t)),
                   "cm_best_cut": min(rows, key=lambda r: r["cm_support_mm3"])["cut"]}
    return out


def ours(ctx: Ctx, model: Path, out: Path) -> dict:
    """decompose_model with the CLI's defaults + verify_summary with PrusaSlicer."""
    from slicerplug.app import Options, decompose_model
    from slicerplug.verify.compare import verify_summary

    t0 = time.perf_counter()
    doc = decompose_model(model, out, Options(profile=ctx.profile, rank="saving_per_part", picture=False)).to_summary()
    t1 = time.perf_counter()
    v = verify_summary(out / "summary.json", slicer="prusaslicer", profile=ctx.profile, jobs=ctx.jobs,
                       timeout_s=ctx.timeout_s)
    parts = [{"file": p.get("file"), "status": p.get("status"),
              "support_volume_mm3": p.get("support_volume_mm3"), "cm_support_mm3": (p.get("costmodel") or {}).get(
                  "support_volume_mm3"), "up": q.get("up"), "volume_mm3": q.get("volume_mm3")}
             for p, q in zip(v["parts"], doc["parts"])]
    return {"part_count": doc["part_count"], "estimated_saving": doc.get("estimated_saving"),
            "deficit_saving": doc.get("deficit_saving"), "pins": len(doc.get("export", {}).get("pins", []) or []),
            "alternatives": len(doc.get("alternatives") or []), "decompose_s": round(t1 - t0, 1),
            "verify_s": round(time.perf_counter() - t1, 1), "complete": v["complete"],
            "verify_whole": {k: v["whole"].get(k) for k in ("up", "support_volume_mm3", "support_filament_mm", "filament_mm",
                                                      "mass_g", "time_s", "error")},
            "parts_total": v["parts_total"], "parts": parts, "measured_saving": v["measured_saving"],
            "gap_points": v["gap_points"], "costmodel_saving": v["costmodel_saving"], "problems": v["problems"][:4]}


# ----------------------------------------------------------------------------- child processes

def _dump(path: Path, doc: dict) -> None:
    from slicerplug.fileio import atomic_write_json

    atomic_write_json(path, doc)


def child_mesh(src: Path, work: Path, args) -> None:
    from planar_cut_baseline import scaled

    folder = work / src.stem
    folder.mkdir(parents=True, exist_ok=True)
    base_path, ours_path = work / f"base_{src.stem}.json", work / f"ours_{src.stem}.json"
    mesh = scaled(src)
    model = folder / f"{src.stem}.stl"
    mesh.export(str(model))
    with tempfile.TemporaryDirectory(prefix="evp-", dir=folder) as tmp:
        ctx = _context(args.set, Path(tmp), args.jobs, args.slice_timeout)
        if not base_path.exists():
            t0 = time.perf_counter()
            base = {"mesh": src.name, "triangles": len(mesh.faces), "extent_mm": round(float(max(mesh.extents)), 2)}
            base["whole"] = whole_runs(ctx, mesh, Path(tmp))
            w = base["whole"]["cm_orientation"]
            base["needs_support"] = "error" not in w and w["support_volume_mm3"] >= MIN_SUPPORT_MM3
            if base["needs_support"]:
                slow = w.get("slice_wall_s", 0) > args.slow_slice
                k = min(args.baseline_cuts, 5) if slow else args.baseline_cuts
                base["baseline"] = baseline(ctx, mesh, Path(tmp), max_cuts=k)
                base["baseline"]["reduced"] = "slow mesh: only the cost model's best cuts" if slow else (
                    "" if k >= 21 else f"--baseline-cuts {k}")
            base["seconds"] = round(time.perf_counter() - t0, 1)
            _dump(base_path, base)
        base = json.loads(base_path.read_text())
        if args.phase == "base" or not base["needs_support"]:
            return
        res = {"mesh": src.name}
        try:
            res.update(ours(ctx, model, folder / "parts"))
        except Exception as exc:  # noqa: BLE001
            res["error"] = f"{type(exc).__name__}: {str(exc)[:200]}"
        _dump(ours_path, res)


def child_2pd(i: int, work: Path, args) -> None:
    from slicerplug.testing import synthetic

    folder = work / f"2pd_{i:02d}"
    folder.mkdir(parents=True, exist_ok=True)
    base_path, ours_path = work / f"base_2pd_{i:02d}.json", work / f"ours_2pd_{i:02d}.json"
    geom, truth = synthetic.random_2pd(np.random.default_rng(args.seed + i), dimension=3)
    model = folder / "shape.stl"
    geom.export(str(model))
    with tempfile.TemporaryDirectory(prefix="evp-", dir=folder) as tmp:
        ctx = _context(args.set, Path(tmp), args.jobs, args.slice_timeout)
        if not base_path.exists():
            base = {"case": i, "family": truth.family, "triangles": len(geom.faces),
                    "whole": whole_runs(ctx, geom, Path(tmp))}
            parts = [(f"truth_{k}", _placed(truth.parts[k], truth.ups[k])) for k in (0, 1)]
            tr = slice_many(ctx, parts, Path(tmp), planner=False)
            base["truth"] = None if any("error" in r for r in tr.values()) else {
                k: tr["truth_0"][k] + tr["truth_1"][k] for k in ("support_volume_mm3", "support_filament_mm")}
            w = base["whole"]["cm_orientation"]
            base["needs_support"] = "error" not in w and w["support_volume_mm3"] >= MIN_SUPPORT_MM3
            _dump(base_path, base)
        if args.phase == "base" or not json.loads(base_path.read_text())["needs_support"]:
            return
        res = {"case": i}
        try:
            res.update(ours(ctx, model, folder / "parts"))
        except Exception as exc:  # noqa: BLE001
            res["error"] = f"{type(exc).__name__}: {str(exc)[:200]}"
        _dump(ours_path, res)


# ----------------------------------------------------------------------------- tables

def _pct(x) -> str:
    return "n/a" if x is None else f"{100 * x:.0f}%"


def _pts(x) -> str:
    return "n/a" if x is None else f"{x:+.0f}"


def _parts(o: dict) -> str:
    printed = sum(1 for p in o["parts"] if p.get("file"))
    return str(o["part_count"]) if printed == o["part_count"] else f"{o['part_count']} ({printed} printed)"


def _num(x) -> str:
    return "-" if x is None else f"{x:.0f}"


def _sav(parts, whole) -> float | None:
    return None if parts is None or whole is None or whole < MIN_SUPPORT_MM3 else 1.0 - parts / whole


def _hm(s) -> str:
    return "-" if s is None else f"{int(s // 3600)}:{int(s % 3600 // 60):02d}"


def verdict(ours_mm3: float, base_mm3: float) -> str:
    if abs(ours_mm3 - base_mm3) <= max(TIE_MM3, TIE_SHARE * max(ours_mm3, base_mm3)):
        return "tie"
    return "beats" if ours_mm3 < base_mm3 else "loses"


def mesh_tables(rows: list[tuple[dict, dict | None]]) -> list[str]:
    out = ["Ours vs the whole model (support as filament length, mm; the whole in the cost model's best "
           "orientation, as `slicerplug verify` prints it):", "",
           "| mesh | parts | whole: support mm | whole: filament mm (g) | whole: time | ours: support mm | "
           "ours: filament mm (g) | ours: time (sum) | measured saving | estimated | gap (pts) |",
           "|---|---|---|---|---|---|---|---|---|---|---|"]
    gaps, partial_gaps, verdicts, cm_verdicts = [], [], [], []
    for base, o in rows:
        if o is None or "error" in o:
            out.append(f"| {base['mesh']} | - | | | | | | | | | {'not run' if o is None else o['error'][:90]} |")
            continue
        w, t = o["verify_whole"], o["parts_total"]
        if o["gap_points"] is not None:
            gaps.append(o["gap_points"])
            if o["estimated_saving"] is not None and o["estimated_saving"] < 0.995:
                partial_gaps.append(o["gap_points"])
        out.append(f"| {base['mesh']} | {_parts(o)} | {w['support_filament_mm'] or 0:.0f} | "
                   f"{w['filament_mm'] or 0:.0f} ({w['mass_g'] or 0:.1f}) | {_hm(w['time_s'])} | "
                   f"{t['support_filament_mm']:.0f} | {t['filament_mm']:.0f} ({t['mass_g']:.1f}) | {_hm(t['time_s'])} | "
                   f"{_pct(o['measured_saving'])} | {_pct(o['estimated_saving'])} | "
                   f"{_pts(o['gap_points'])} |")
    out += ["", "Ours vs the best single planar cut (support filament, mm; savings against the whole in its best "
            "measured orientation: the least of the cost model's pick and the 6 axes):", "",
            "| mesh | whole: best of 7 orientations | best planar cut | cuts sliced | cut support | cut filament mm (g) "
            "| cut time | cut saving | ours: parts | ours support | ours saving | ours vs cut |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for base, o in rows:
        b = base.get("baseline", {}).get("best")
        wb = best_whole_support(base)
        wbf = best_whole_support(base, "support_filament_mm")
        if b is None or o is None or "error" in o or not o["complete"]:
            out.append(f"| {base['mesh']} | {wbf or 0:.0f} | {b['cut'] if b else '-'} | | | | | | | | | not judged |")
            continue
        ov = o["parts_total"]["support_volume_mm3"]
        v = verdict(ov, b["support_volume_mm3"])
        verdicts.append(v)
        cm_cut = min((c for c in base["baseline"]["cuts"] if "error" not in c), key=lambda c: c["cm_support_mm3"])
        cm_verdicts.append(verdict(ov, cm_cut["support_volume_mm3"]))
        cut_note = f"{base['baseline']['cuts_sliced']}/{base['baseline']['cuts_total']}"
        out.append(f"| {base['mesh']} | {wbf:.0f} | {b['cut']} | {cut_note} | {b['support_filament_mm']:.0f} | "
                   f"{b['filament_mm']:.0f} ({b['mass_g']:.1f}) | {_hm(b['time_s'])} | "
                   f"{_pct(_sav(b['support_volume_mm3'], wb))} | {_parts(o)} | "
                   f"{o['parts_total']['support_filament_mm']:.0f} | {_pct(_sav(ov, wb))} | **{v}** |")
    n = len(verdicts)
    out += ["", f"- ours vs the best single planar cut (measured support, tie within max({TIE_MM3:g} mm³, "
                f"{TIE_SHARE:.0%})): beats {verdicts.count('beats')} / ties {verdicts.count('tie')} / "
                f"loses {verdicts.count('loses')} of {n} meshes",
            f"- against the cut the cost model would pick (least estimated support), as sliced: beats "
            f"{cm_verdicts.count('beats')} / ties {cm_verdicts.count('tie')} / loses {cm_verdicts.count('loses')}",
            f"- gap measured - estimated (points): median {statistics.median(gaps):+.1f}, median |gap| "
            f"{statistics.median(abs(g) for g in gaps):.1f}, worst {max(gaps, key=abs):+.1f} (n = {len(gaps)})"
            if gaps else "- gap: n/a"]
    if partial_gaps:
        out.append(f"- over the {len(partial_gaps)} meshes whose estimate is below 100 %: median |gap| "
                   f"{statistics.median(abs(g) for g in partial_gaps):.1f} points")
    return out


def twopd_table(rows: list[tuple[dict, dict | None]]) -> list[str]:
    out = ["| case | family | whole: best support mm | ours: parts | ours: support mm | ours: saving | "
           "ground-truth cut: support mm | its saving | ours >= 80 % |", "|---|---|---|---|---|---|---|---|---|"]
    met = judged = 0
    for b, r in rows:
        if "whole" not in b or r is None or "error" in r or not r.get("complete"):
            why = b.get("error") or ("not run" if r is None else r.get("error", "incomplete"))
            out.append(f"| {b['case']} | {b.get('family', '')} | | | | | | | {why[:80]} |")
            continue
        wb, wbf = best_whole_support(b), best_whole_support(b, "support_filament_mm")
        s = _sav(r["parts_total"]["support_volume_mm3"], wb)
        ts = _sav(b["truth"]["support_volume_mm3"], wb) if b.get("truth") else None
        ok = s is not None and s >= 0.8
        judged += s is not None
        met += ok
        out.append(f"| {b['case']} | {b['family']} | {wbf:.0f} | {_parts(r)} | "
                   f"{r['parts_total']['support_filament_mm']:.0f} | {_pct(s)} | "
                   f"{_num(b['truth'] and b['truth']['support_filament_mm'])} | "
                   f"{_pct(ts)} | {'yes' if ok else ('n/a' if s is None else 'no')} |")
    out += ["", f"- 2PD shapes: support filament falls by >= 80 % on {met} of {judged} judged cases "
                f"({len(rows)} run)"]
    return out


# ----------------------------------------------------------------------------- driver

def _run_child(cmd: list[str], cache: Path, timeout_s: float, label: str) -> None:
    t0 = time.perf_counter()
    try:
        proc = subprocess.run(cmd, timeout=timeout_s, check=False, capture_output=True, text=True)
        tail = (proc.stderr or "").strip().splitlines()[-1:] if proc.returncode else []
    except subprocess.TimeoutExpired:
        tail = [f"timeout after {timeout_s:g} s"]
    if not cache.exists():
        _dump(cache, {"mesh": label, "case": label, "error": (tail or ["child process died"])[0][:200]})
    print(f"{label}: {time.perf_counter() - t0:.0f} s", file=sys.stderr, flush=True)


def _cached(work: Path, stem: str, child_args: list[str], label: str, args) -> tuple[dict, Path]:
    """The cached whole + baseline result of one item (computed in a child process when missing), and the
    path of its "ours" result, computed too when ``--phase all`` asks for it and the whole needs support."""
    base_path, ours_path = work / f"base_{stem}.json", work / f"ours_{stem}.json"
    if args.redo_ours and ours_path.exists():
        ours_path.unlink()
    need_base = not base_path.exists()
    need_ours = args.phase == "all" and not ours_path.exists() and (
        need_base or json.loads(base_path.read_text()).get("needs_support"))
    if need_base or need_ours:
        _run_child([sys.executable, __file__, *child_args], base_path if need_base else ours_path, args.timeout, label)
    return json.loads(base_path.read_text()), ours_path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--meshes", default=str(DATA), help="mesh folder (default ../shared/data/meshes)")
    ap.add_argument("--names", default=None, help="comma-separated file names in --meshes (default: all, by size)")
    ap.add_argument("--count", type=int, default=18, help="stop after this many meshes that need support")
    ap.add_argument("--cases2pd", type=int, default=10,
                    help="2PD shapes whose whole needs support (seeds tried in order, at most 4x as many; 0: none)")
    ap.add_argument("--seed", type=int, default=1000, help="2PD seeds seed..seed+cases-1 (as decomposition_2pd.py)")
    ap.add_argument("--work", default="/tmp/slicerplug-export-vs-prusa")
    ap.add_argument("--timeout", type=float, default=300.0, help="per mesh or 2PD case, s")
    ap.add_argument("--slice-timeout", type=float, default=120.0, help="per PrusaSlicer run, s")
    ap.add_argument("--baseline-cuts", type=int, default=21, help="slice only the K cuts the cost model likes best")
    ap.add_argument("--slow-slice", type=float, default=15.0,
                    help="if the whole takes longer than this to slice, slice only the cost model's 5 best cuts")
    ap.add_argument("--jobs", type=int, default=2, help="parallel PrusaSlicer runs")
    ap.add_argument("--set", action="append", default=[], help="profile override KEY=VALUE (repeatable)")
    ap.add_argument("--phase", choices=("base", "all"), default="all", help="base: whole + baseline only")
    ap.add_argument("--redo-ours", action="store_true", help="recompute ours (keep the cached whole/baseline)")
    ap.add_argument("--one-mesh", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--one-2pd", type=int, default=None, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    work = Path(args.work)
    work.mkdir(parents=True, exist_ok=True)
    if args.one_mesh:
        child_mesh(Path(args.one_mesh), work, args)
        return 0
    if args.one_2pd is not None:
        child_2pd(args.one_2pd, work, args)
        return 0
    root = Path(args.meshes)
    if args.names:
        files = [root / n for n in args.names.split(",")]
    else:
        files = sorted((p for p in root.iterdir() if p.suffix.lower() in SUFFIXES), key=lambda p: p.stat().st_size)
    common = ["--work", str(work), "--jobs", str(args.jobs), "--slice-timeout", str(args.slice_timeout),
              "--baseline-cuts", str(args.baseline_cuts), "--slow-slice", str(args.slow_slice),
              "--phase", args.phase, "--seed", str(args.seed), *[x for kv in args.set for x in ("--set", kv)]]
    rows, needing = [], 0
    for f in files:
        if needing >= args.count:
            break
        base, ours_path = _cached(work, f.stem, ["--one-mesh", str(f), *common], f.name, args)
        if "error" in base and "whole" not in base:
            print(f"{f.name}: {base['error']}", file=sys.stderr)
            continue
        if not base.get("needs_support"):
            continue
        needing += 1
        o = json.loads(ours_path.read_text()) if ours_path.exists() else None
        rows.append((base, o))
    cached = [json.loads(p.read_text()) for p in (work / f"base_{f.stem}.json" for f in files) if p.exists()]
    skipped = [b["mesh"] for b in cached if not b.get("needs_support")]
    from costmodel.profiles import load_profile

    print(f"profile {load_profile(None, overrides=args.set).name}{' ' + ' '.join(args.set) if args.set else ''}; "
          f"PrusaSlicer; {len(rows)} meshes whose whole needs support "
          f"(skipped, no support needed or not loadable: {', '.join(skipped) or 'none'})\n")
    if args.phase == "base":
        for base, _ in rows:
            b = base.get("baseline", {}).get("best") or {}
            print(f"{base['mesh']}: whole {base['whole']['cm_orientation'].get('support_volume_mm3', 0):.0f} mm3, "
                  f"best cut {b.get('cut')} {b.get('support_volume_mm3', float('nan')):.0f} mm3, {base['seconds']} s")
    else:
        print("\n".join(mesh_tables(rows)))
    if args.cases2pd > 0:
        out2, tried = [], 0
        for i in range(4 * args.cases2pd):
            if len(out2) >= args.cases2pd:
                break
            tried = i + 1
            base, ours_path = _cached(work, f"2pd_{i:02d}", ["--one-2pd", str(i), *common], f"2pd {i}", args)
            base = {"case": i, **base}
            if not base.get("needs_support", True):
                continue
            out2.append((base, json.loads(ours_path.read_text()) if ours_path.exists() else None))
        if args.phase == "base":
            return 0
        print("\n3D shapes with an exact 2-part decomposition (slicerplug.testing.synthetic.random_2pd, seeds "
              f"{args.seed}..{args.seed + tried - 1}, the {len(out2)} whose whole needs support in the cost model's "
              "orientation; support filament, mm; savings against the whole in its best measured orientation):\n")
        print("\n".join(twopd_table(out2)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
