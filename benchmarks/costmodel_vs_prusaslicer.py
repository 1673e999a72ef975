"""Cost model vs PrusaSlicer 2.5: support filament, total filament and time, mesh by mesh, 6 orientations.

    python benchmarks/costmodel_vs_prusaslicer.py [--meshes DIR] [--profile NAME] [--jobs 2]
                                                  [--cache DIR] [--limit N] [--exclude A,B]
                                                  [--orientations +z,-x,chosen] [--json OUT]

For each mesh and each of the 6 axis orientations (and, with ``chosen``, the orientation ``estimate``
picks itself, which can rest the mesh on a hull face) the mesh is placed exactly as ``costmodel.estimate``
places it (``up`` -> +z, resting on z = 0), written as STL and sliced with
``prusa-slicer --export-gcode --load X.ini`` where ``X.ini = to_prusaslicer_ini(profile)`` (supports on,
auto, grid style). Support filament in the G-code = forward extrusion under ``;TYPE:Support material``
and ``;TYPE:Support material interface`` (absolute E, ``G92 E`` resets; only extrusion beyond what was
retracted counts) -- counted by the small reader below, not by costmodel.gcode.

Scaling: meshes whose largest extent is under 10 mm or over 180 mm (metre / unit-scale models such as
the bunny at 0.15 units, or 355 mm trays) are scaled uniformly to a 60 mm largest extent; others are
printed at their file size (mm).

Metrics: Spearman rank correlation of support filament (ours vs PrusaSlicer) over all cases; median
absolute relative error of support on cases where PrusaSlicer extrudes >= 50 mm of support; median
absolute relative error of total filament and of print time (PrusaSlicer's "normal mode" estimate).
"""
from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

ORIENTATIONS = {"+z": (0, 0, 1), "-z": (0, 0, -1), "+x": (1, 0, 0), "-x": (-1, 0, 0), "+y": (0, 1, 0), "-y": (0, -1, 0)}
CHOSEN = "chosen"  # not an axis: the orientation costmodel.estimate chooses (up=None)
SUPPORT_TYPES = ("Support material", "Support material interface")
_E = re.compile(r"\sE(-?\d*\.?\d+)")
_TIME = re.compile(r"(\d+)([dhms])")


def count_gcode(path: str | Path) -> dict:
    """Forward filament (mm) per ``;TYPE:`` and PrusaSlicer's time estimate (s) from a G-code file."""
    per: dict[str, float] = {}
    typ = None
    e = e_max = 0.0
    relative = False
    time_s = None
    with open(path, encoding="utf-8", errors="replace") as fh:
        for line in fh:
            c = line[0]
            if c == ";":
                if line.startswith(";TYPE:"):
                    typ = line[6:].strip()
                elif line.startswith("; estimated printing time (normal mode)"):
                    time_s = sum(int(n) * {"d": 86400, "h": 3600, "m": 60, "s": 1}[u]
                                 for n, u in _TIME.findall(line.split("=", 1)[1]))
                continue
            if c != "G" and c != "M":
                continue
            code = line.split(";", 1)[0]
            if code.startswith("M83"):
                relative = True
            elif code.startswith("M82"):
                relative = False
            elif code.startswith("G92"):
                m = _E.search(" " + code[3:])
                if m:
                    debt = max(e_max - e, 0.0)  # what was retracted before the reset is still owed
                    e = float(m.group(1))
                    e_max = e + debt
            elif code.startswith(("G1 ", "G0 ", "G1\t")):
                m = _E.search(code)
                if m:
                    v = float(m.group(1))
                    e = e + v if relative else v
                    if e > e_max:
                        per[typ] = per.get(typ, 0.0) + e - e_max
                        e_max = e
    support = sum(per.get(t, 0.0) for t in SUPPORT_TYPES)
    return {"support_mm": support, "filament_mm": sum(per.values()), "per_type": per, "time_s": time_s}


def scale_for_print(mesh):
    ext = float(np.max(mesh.extents))
    if ext < 10.0 or ext > 180.0:
        return 60.0 / ext
    return 1.0


def load_mesh(path):
    import trimesh

    mesh = trimesh.load(str(path), force="mesh")
    s = scale_for_print(mesh)
    if s != 1.0:
        mesh.apply_scale(s)
    return mesh, s


def run_prusaslicer(mesh, up, ini_path: str, workdir: str) -> dict:
    import trimesh

    from costmodel.mesh.cost import place

    stl = os.path.join(workdir, "m.stl")
    gcode = os.path.join(workdir, "m.gcode")
    trimesh.Trimesh(place(np.asarray(mesh.vertices), up), mesh.faces, process=False).export(stl)
    t0 = time.perf_counter()
    proc = subprocess.run(["prusa-slicer", "--export-gcode", "--load", ini_path, stl, "-o", gcode],
                          capture_output=True, text=True, timeout=900)
    wall = time.perf_counter() - t0
    if proc.returncode != 0 or not os.path.exists(gcode):
        tail = (proc.stderr or proc.stdout).strip().splitlines()[-1:] or ["?"]
        return {"error": tail[0][-200:], "wall_s": wall}
    out = count_gcode(gcode)
    out["wall_s"] = wall
    return out


def one_case(args) -> dict:
    path, oname, profile_name, cache_dir = args
    from costmodel import estimate, load_profile
    from costmodel.profiles.slicer_settings import to_prusaslicer_ini

    prof = load_profile(profile_name)
    mesh, scale = load_mesh(path)
    if oname == CHOSEN:  # the orientation estimate() picks itself; cached under that up
        up = tuple(round(float(x), 5) for x in estimate(mesh, prof).up)
        key = f"{Path(path).name}_{oname}{'_'.join(f'{x:+.5f}' for x in up)}_{profile_name}"
    else:
        up = ORIENTATIONS[oname]
        key = f"{Path(path).name}_{oname}_{profile_name}"
    cached = Path(cache_dir) / f"{key}.json" if cache_dir else None
    if cached is not None and cached.exists():
        ps = json.loads(cached.read_text())
    else:
        with tempfile.TemporaryDirectory() as tmp:
            ini = os.path.join(tmp, "p.ini")
            Path(ini).write_text(to_prusaslicer_ini(prof))
            ps = run_prusaslicer(mesh, up, ini, tmp)
        if cached is not None:
            cached.parent.mkdir(parents=True, exist_ok=True)
            cached.write_text(json.dumps(ps))
    t0 = time.perf_counter()
    ours = estimate(mesh, prof, up=up)  # for ``chosen`` too: at the rounded up PrusaSlicer sliced, one orientation
    t_ours = time.perf_counter() - t0
    return {"mesh": Path(path).name, "orientation": oname, "up": list(up), "scale": scale,
            "triangles": len(mesh.faces),
            "ps": ps, "ours": {"support_mm": ours.support_filament_mm, "filament_mm": ours.filament_mm,
                               "time_s": ours.time_s, "wall_s": t_ours}}


def spearman(a, b) -> float:
    from scipy.stats import spearmanr

    return float(spearmanr(a, b).statistic)


def chosen_vs_axes(rows: list[dict]) -> dict:
    """For meshes with a ``chosen`` row and axis rows: PrusaSlicer's support in the chosen orientation over
    its least support on the axes measured (median ratio; meshes where the choice costs > 10 % more than
    the best axis), the choices that are not axes, and the cost model's error there."""
    by_mesh: dict[str, dict] = {}
    for r in rows:
        if "error" not in r["ps"]:
            by_mesh.setdefault(r["mesh"], {})[r["orientation"]] = r
    ratios, off_axis, off_err = [], 0, []
    for m, rs in by_mesh.items():
        axes = [r["ps"]["support_mm"] for o, r in rs.items() if o != CHOSEN]
        if CHOSEN not in rs or not axes:
            continue
        c = rs[CHOSEN]
        best = min(axes)
        ratios.append(c["ps"]["support_mm"] / best if best > 0 else (1.0 if c["ps"]["support_mm"] == 0 else np.inf))
        if max(abs(x) for x in c["up"]) < 0.9999:
            off_axis += 1
            if c["ps"]["support_mm"] >= 50:
                off_err.append((c["ours"]["support_mm"] - c["ps"]["support_mm"]) / c["ps"]["support_mm"])
    if not ratios:
        return {}
    return {"chosen_meshes": len(ratios), "chosen_off_axis": off_axis,
            "chosen_over_best_axis_median": float(np.median(ratios)),
            "chosen_worse_than_best_axis_by_10pct": int(sum(r > 1.1 for r in ratios)),
            "chosen_off_axis_median_signed_err": float(np.median(off_err)) if off_err else float("nan")}


def summarize(rows: list[dict]) -> dict:
    rows = [r for r in rows if r["orientation"] != CHOSEN] or rows
    ok = [r for r in rows if "error" not in r["ps"]]
    ps_s = np.array([r["ps"]["support_mm"] for r in ok])
    our_s = np.array([r["ours"]["support_mm"] for r in ok])
    big = ps_s >= 50.0
    rel = np.abs(our_s[big] - ps_s[big]) / ps_s[big]
    ps_f = np.array([r["ps"]["filament_mm"] for r in ok])
    our_f = np.array([r["ours"]["filament_mm"] for r in ok])
    ps_t = np.array([r["ps"]["time_s"] or np.nan for r in ok], dtype=float)
    our_t = np.array([r["ours"]["time_s"] for r in ok])
    return {
        "cases": len(ok), "failed": len(rows) - len(ok), "meshes": len({r["mesh"] for r in ok}),
        "spearman_support": spearman(our_s, ps_s),
        "support_cases_ge_50mm": int(big.sum()),
        "median_abs_rel_err_support": float(np.median(rel)) if len(rel) else float("nan"),
        "median_signed_rel_err_support": float(np.median((our_s[big] - ps_s[big]) / ps_s[big])) if big.any() else float("nan"),
        "median_abs_rel_err_filament": float(np.median(np.abs(our_f - ps_f) / ps_f)),
        "median_abs_rel_err_time": float(np.nanmedian(np.abs(our_t - ps_t) / ps_t)),
        "share_time_within_25pct": float(np.nanmean(np.abs(our_t - ps_t) / ps_t <= 0.25)),
        "median_wall_ours_s": float(np.median([r["ours"]["wall_s"] for r in ok])),
        "median_wall_prusaslicer_s": float(np.median([r["ps"]["wall_s"] for r in ok])),
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--meshes", default="/work/shared/data/meshes")
    ap.add_argument("--profile", default="prusaslicer-2.5-defaults")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--cache", default=None, help="folder caching PrusaSlicer results (reruns skip slicing)")
    ap.add_argument("--limit", type=int, default=0, help="first N meshes only")
    ap.add_argument("--exclude", default="", help="comma-separated mesh file names to skip")
    ap.add_argument("--orientations", default=",".join(ORIENTATIONS),
                    help="subset of +z,-z,+x,-x,+y,-y,chosen (chosen: the orientation estimate() picks)")
    ap.add_argument("--json", default=None, help="write all rows + summary here")
    args = ap.parse_args(argv)
    if shutil.which("prusa-slicer") is None:
        print("prusa-slicer not found on PATH", file=sys.stderr)
        return 1
    skip = {s for s in args.exclude.split(",") if s}
    paths = sorted(p for p in Path(args.meshes).iterdir()
                   if p.suffix.lower() in (".stl", ".obj", ".off", ".ply") and p.name not in skip)
    if args.limit:
        paths = paths[:args.limit]
    orients = [o.strip() for o in args.orientations.split(",") if o.strip()]
    bad = [o for o in orients if o not in ORIENTATIONS and o != CHOSEN]
    if bad:
        ap.error(f"unknown orientation {bad[0]!r}; valid: {', '.join(ORIENTATIONS)}, {CHOSEN}")
    tasks = [(str(p), o, args.profile, args.cache) for p in paths for o in orients]
    with ProcessPoolExecutor(max_workers=max(args.jobs, 1)) as pool:
        rows = list(pool.map(one_case, tasks))
    print("| mesh | up | scale | PS support mm | ours | err | PS filament mm | ours | PS time s | ours |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        ps, o = r["ps"], r["ours"]
        if "error" in ps:
            print(f"| {r['mesh']} | {r['orientation']} | {r['scale']:.3g} | error: {ps['error']} | | | | | | |")
            continue
        err = (o["support_mm"] - ps["support_mm"]) / ps["support_mm"] if ps["support_mm"] >= 50 else float("nan")
        print(f"| {r['mesh']} | {r['orientation']} | {r['scale']:.3g} | {ps['support_mm']:.0f} | {o['support_mm']:.0f} | "
              f"{err:+.0%} | {ps['filament_mm']:.0f} | {o['filament_mm']:.0f} | {ps['time_s']} | {o['time_s']:.0f} |")
    summary = {**summarize(rows), **chosen_vs_axes(rows)}
    print()
    print("| metric | value |\n|---|---|")
    for k, v in summary.items():
        print(f"| {k} | {v:.3f} |" if isinstance(v, float) else f"| {k} | {v} |")
    if args.json:
        Path(args.json).write_text(json.dumps({"summary": summary, "rows": rows}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
