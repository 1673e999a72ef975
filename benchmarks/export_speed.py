"""Export speed and quality: a 5-part decomposition of a ~50k-triangle mesh (issue 5).

Builds a smooth "cross on a pedestal" (union of a disc, a cube and four capped arms, refined to about
50k triangles), labels a voxel grid with five parts (pedestal, four quadrants: a tilted plane and
two vertical planes), exports with and without pins, and prints a markdown table of the median wall
time (5 runs) and the judged quality figures. Optionally the same on meshes from /work/shared/data
with ``--meshes a.stl b.obj`` (labelled with a simple 2-part cut).

    python benchmarks/export_speed.py

``--results OUT1 OUT2 ...`` exports every alternative of existing ``slicerplug decompose`` results (the
best and each of summary.json ``alternatives``; connectors none, nothing written, as the ranking
does), prints the seconds per result and, with ``--fingerprint FILE``, stores each part's volume,
face count and interfaces; ``--compare FILE`` checks a later run part for part against it.

    python benchmarks/export_speed.py --results /tmp/o_arm /tmp/o_cow --fingerprint before.json
    python benchmarks/export_speed.py --results /tmp/o_arm /tmp/o_cow --compare before.json
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import trimesh
from manifold3d import Manifold

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from slicerplug.testing.containment import points_inside  # noqa: E402
from slicerplug.parts.cutting import to_manifold, to_trimesh  # noqa: E402
from slicerplug.parts.export import export_all  # noqa: E402


def cross_mesh(target_tris: int = 50_000) -> trimesh.Trimesh:
    base = Manifold.cylinder(12, 45, 45, 128)
    core = Manifold.cube((30, 30, 40), center=True).translate((0, 0, 32))
    arms = [Manifold.cylinder(40, 8, 8, 64).rotate((0, 90, 0)).translate((0, 0, 40)).rotate((0, 0, a))
            for a in (0, 90, 180, 270)]
    tips = [Manifold.sphere(8, 64).translate((40, 0, 40)).rotate((0, 0, a)) for a in (0, 90, 180, 270)]
    solid = Manifold.batch_boolean([base, core, *arms, *tips], _add())
    lo = 1.0
    hi = 20.0
    for _ in range(30):  # bisect the edge length giving ~target_tris
        mid = 0.5 * (lo + hi)
        n = solid.refine_to_length(mid).num_tri()
        lo, hi = (mid, hi) if n > target_tris else (lo, mid)
    return to_trimesh(solid.refine_to_length(hi))


def _add():
    from manifold3d import OpType

    return OpType.Add


def cross_labels(mesh: trimesh.Trimesh, pitch: float):
    lo, hi = mesh.bounds
    axes = [np.arange(a + pitch / 2, b, pitch) for a, b in zip(lo, hi)]
    origin = np.array([a[0] for a in axes])
    g = np.stack(np.meshgrid(*axes, indexing="ij"), -1)
    inside = points_inside(mesh.vertices, mesh.faces, g.reshape(-1, 3)).reshape(g.shape[:3])
    x, y, z = g[..., 0], g[..., 1], g[..., 2]
    tilt = z - 0.1 * x  # slanted pedestal/arms boundary
    lab = np.where((tilt < 14) | (z < 12), 0, 1 + (x + y > 0) * 1 + (x - y > 0) * 2)  # 0 base, 1..4 quadrants
    lab = np.where(inside, lab, -1).astype(np.int16)
    return lab, origin


def _grid_labels(mesh, pitch, rule):
    lo, hi = mesh.bounds
    axes = [np.arange(a + pitch / 2, b, pitch) for a, b in zip(lo, hi)]
    origin = np.array([a[0] for a in axes])
    g = np.stack(np.meshgrid(*axes, indexing="ij"), -1)
    inside = points_inside(mesh.vertices, mesh.faces, g.reshape(-1, 3)).reshape(g.shape[:3])
    return np.where(inside, rule(g), -1).astype(np.int16), origin


def synthetic_cases():
    """(name, mesh, labels, origin, pitch, ups): the shapes of tests/test_export.py."""
    out = []
    stem = Manifold.cylinder(20, 6, 6, 64)
    cap = Manifold.sphere(15, 96).trim_by_plane((0, 0, 1), 0).translate((0, 0, 20))
    m = to_trimesh(stem + cap)
    lab, o = _grid_labels(m, 1.0, lambda g: (g[..., 2] > 20).astype(np.int16))
    out.append(("mushroom (cut z=20)", m, lab, o, 1.0, np.array([[0.03, 0, -1.0], [0, 0.05, 1.0]])))
    m = to_trimesh(Manifold.cube((60, 20, 4)).translate((0, 0, 26)) + Manifold.cube((60, 4, 26)).translate((0, 8, 0)))
    n = np.array([1.0, 0.0, 0.5]) / np.linalg.norm([1.0, 0.0, 0.5])
    lab, o = _grid_labels(m, 1.0, lambda g: (g @ n > 25).astype(np.int16))
    out.append(("T-beam (slanted plane)", m, lab, o, 1.0, np.array([-n, n])))
    m = to_trimesh(Manifold.cube((60, 30, 5)).translate((0, 0, 20)) + Manifold.cube((10, 30, 20))
                   + Manifold.cube((10, 30, 20)).translate((50, 0, 0)))
    lab, o = _grid_labels(m, 1.0, lambda g: np.where(g[..., 2] > 20, 2, np.where(g[..., 0] < 30, 0, 1)))
    out.append(("table (3 parts)", m, lab, o, 1.0, np.array([[0, 0, 1.0], [0, 0, 1.0], [0, 0, -1.0]])))
    m = to_trimesh(Manifold.cube((40, 20, 6)) + Manifold.cube((6, 20, 30)).translate((34, 0, 0)))
    rng = np.random.default_rng(3)
    lab, o = _grid_labels(m, 1.0, lambda g: (g[..., 0] + rng.integers(-1, 2, size=g.shape[:3]) > 20).astype(np.int16))
    out.append(("L-bracket (jittered labels)", m, lab, o, 1.0, np.array([[1.0, 0, 0], [-1.0, 0, 0]])))
    return out


def judge(mesh, result) -> dict:
    vin = float(mesh.volume)
    parts = result.parts
    back = []
    for p in parts:
        q = p.mesh.copy()
        q.apply_transform(np.linalg.inv(np.asarray(p.to_print_frame)))
        back.append(to_manifold(q, what=p.file))
    inter = sum((back[i] ^ back[j]).volume() for i in range(len(back)) for j in range(i + 1, len(back)))
    worst = 0.0
    for p in parts:
        size = float(np.linalg.norm(np.ptp(p.mesh.vertices, axis=0)))
        for f in p.interfaces:
            worst = max(worst, f["max_dev_mm"] / size)
    return {"parts": len(parts), "watertight": all(p.mesh.is_watertight for p in parts),
            "volume_err_pct": 100 * (sum(p.volume_mm3 for p in parts) - vin) / vin,
            "overlap_pct": 100 * inter / vin, "interface_dev_pct": 100 * worst,
            "z0": all(abs(p.mesh.vertices[:, 2].min()) < 1e-9 for p in parts)}


def run(mesh, labels, origin, pitch, ups, connectors, repeats=5):
    times, cpu, res = [], [], None
    for _ in range(repeats):
        with tempfile.TemporaryDirectory() as tmp:
            t, c = time.perf_counter(), time.process_time()
            res = export_all(mesh, labels, origin, pitch, ups, Path(tmp), connectors=connectors)
            times.append(time.perf_counter() - t)
            cpu.append(time.process_time() - c)
    return statistics.median(times), statistics.median(cpu), res


def real_meshes(paths, *, max_parts: int) -> int:
    """Decompose each mesh with the engine, export the best and every alternative, judge them."""
    from slicerplug.decompose.pipeline import Params, decompose
    from slicerplug.input.shape import load_shape
    from slicerplug.result.summary import label_grid

    print("| mesh | triangles | solution | labels | parts | export time (s) | watertight | volume error % | "
          "overlap % | max interface dev % of part | interfaces > 1 % | lowest face z=0 |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    from slicerplug.errors import SlicerplugError

    for path in paths:
        try:
            shape = load_shape(path)
            decomp = decompose(shape, Params(max_parts=max_parts))
        except SlicerplugError as exc:
            print(f"| {Path(path).name} | | engine failed: {str(exc).splitlines()[0]} | | | | | | | | | |", flush=True)
            continue
        for ai, sol in enumerate(decomp.alternatives):
            labels = label_grid(decomp, sol)
            ups = np.array([p.up for p in sol.parts], dtype=np.float64)
            t = time.perf_counter()
            try:
                res = export_all(shape.mesh, labels, decomp.grid.origin, decomp.grid.pitch, ups, None,
                                 connectors="none")
            except SlicerplugError as exc:
                print(f"| {Path(path).name} | | export failed: {exc} | | | | | | | | | |", flush=True)
                continue
            dt = time.perf_counter() - t
            j = judge(shape.mesh, res)
            bad = sum(1 for p in res.parts for f in p.interfaces
                      if f["max_dev_mm"] > 0.01 * np.linalg.norm(np.ptp(p.mesh.vertices, axis=0)))
            total = sum(len(p.interfaces) for p in res.parts)
            name = "best" if ai == 0 else f"alt {ai - 1}"
            print(f"| {Path(path).name} | {len(shape.mesh.faces)} | {name} | {int(labels.max()) + 1} | {j['parts']} | "
                  f"{dt:.2f} | {j['watertight']} | {j['volume_err_pct']:.2g} | {j['overlap_pct']:.2g} | "
                  f"{j['interface_dev_pct']:.2g} | {bad}/{total} | {j['z0']} |", flush=True)
    return 0


def _fingerprint(res) -> list[dict]:
    """Per exported part: index, volume, face and vertex counts, interfaces (rounded for JSON)."""
    out = []
    for p in res.parts:
        out.append({"index": p.index, "volume_mm3": p.volume_mm3, "faces": len(p.mesh.faces),
                    "vertices": len(p.mesh.vertices),
                    "bounds": np.round(p.mesh.bounds, 9).tolist(),
                    "interfaces": [{"other": f["other"], "area_mm2": f["area_mm2"], "max_dev_mm": f["max_dev_mm"],
                                    "normal": f["normal"], "point": f["point"]} for f in p.interfaces]})
    return out


def _same(a, b, path="", rel=1e-9) -> list[str]:
    """Differences between two fingerprints (floats to ``rel``, everything else exactly)."""
    if isinstance(a, dict) and isinstance(b, dict):
        if a.keys() != b.keys():
            return [f"{path}: keys {sorted(a)} != {sorted(b)}"]
        return [d for k in a for d in _same(a[k], b[k], f"{path}.{k}", rel)]
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return [f"{path}: {len(a)} items != {len(b)}"]
        return [d for i, (x, y) in enumerate(zip(a, b)) for d in _same(x, y, f"{path}[{i}]", rel)]
    if isinstance(a, float) or isinstance(b, float):
        ok = abs(a - b) <= rel * max(1.0, abs(a), abs(b))
        return [] if ok else [f"{path}: {a!r} != {b!r}"]
    return [] if a == b else [f"{path}: {a!r} != {b!r}"]


def result_folders(folders, *, fingerprint: str | None, compare: str | None) -> int:
    """Export every alternative of each result folder; time it; store or compare the parts."""
    import json

    from slicerplug.input.shape import load_shape
    from slicerplug.result.files import read_result

    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"(load average at start: {load:.1f} on {os.cpu_count()} cores)\n")
    print("| result | triangles | alternatives | parts (per alternative) | export all (s) | CPU (s) | cut (s) |")
    print("|---|---|---|---|---|---|---|")
    prints: dict = {}
    total = total_cpu = 0.0
    for folder in folders:
        result = read_result(folder)
        cands = [Path(result.input), Path(folder) / result.input, Path(folder).parent / result.input]
        mesh = load_shape(next((c for c in cands if c.exists()), cands[0])).mesh
        per_alt, t_all, t_cut = [], 0.0, 0.0
        c0 = time.process_time()
        for alt in result.alternatives:
            t = time.perf_counter()
            res = export_all(mesh, alt.labels, result.origin, result.pitch, alt.ups, None, connectors="none",
                             plate=False)
            t_all += time.perf_counter() - t
            t_cut += res.stats["timing_s"]["cut"]
            per_alt.append(_fingerprint(res))
        cpu = time.process_time() - c0
        total += t_all
        total_cpu += cpu
        prints[str(folder)] = per_alt
        counts = "/".join(f"{len(p)}({alt.part_count})" for p, alt in zip(per_alt, result.alternatives))
        print(f"| {Path(folder).name} | {len(mesh.faces)} | {len(result.alternatives)} | {counts} | {t_all:.2f} | "
              f"{cpu:.2f} | {t_cut:.2f} |", flush=True)
    print(f"\ntotal export of all alternatives: {total:.2f} s (CPU {total_cpu:.2f} s)")
    if fingerprint:
        Path(fingerprint).write_text(json.dumps(prints, indent=1))
    if compare:
        old = json.loads(Path(compare).read_text())
        bad = 0
        for key, per_alt in prints.items():
            diffs = _same(old.get(key), json.loads(json.dumps(per_alt)), key)
            bad += len(diffs)
            print(f"{Path(key).name}: {'identical' if not diffs else f'{len(diffs)} differences'}")
            for d in diffs[:10]:
                print("   ", d)
        return 1 if bad else 0
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--results", nargs="*", default=None, help="result folders of `slicerplug decompose`: export "
                    "every alternative, time it (see the module docstring)")
    ap.add_argument("--fingerprint", default=None, help="--results: write the parts' figures to this JSON file")
    ap.add_argument("--compare", default=None, help="--results: compare the parts with this fingerprint JSON file")
    ap.add_argument("--repair-budget", type=float, default=None, help="--results: the planarity repair's time "
                    "budget, s (default: the code's own, 3 s per cut; a large value makes the parts independent of "
                    "the machine's speed, for --compare)")
    ap.add_argument("--pitch", type=float, default=1.5)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--meshes", nargs="*", default=None,
                    help="also decompose these meshes with the engine and judge the export of every solution")
    ap.add_argument("--max-parts", type=int, default=6)
    args = ap.parse_args(argv)
    if args.results:
        if args.repair_budget is not None:
            from slicerplug.parts import cutting

            cutting._repair_planarity.__kwdefaults__["budget_s"] = args.repair_budget
        return result_folders(args.results, fingerprint=args.fingerprint, compare=args.compare)
    if args.meshes:
        return real_meshes(args.meshes, max_parts=args.max_parts)
    mesh = cross_mesh()
    labels, origin = cross_labels(mesh, args.pitch)
    k = int(labels.max()) + 1
    ups = np.tile([0.0, 0.0, 1.0], (k, 1))
    print(f"mesh: {len(mesh.faces)} triangles, volume {mesh.volume:.0f} mm3; grid {labels.shape}, "
          f"{int((labels >= 0).sum())} labelled voxels, {k} parts, pitch {args.pitch} mm\n")
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"(load average at start: {load:.1f} on {os.cpu_count()} cores; wall time suffers from other work, CPU time "
          f"much less)\n")
    print("| connectors | median wall time (s) | median CPU time (s) | parts | fragments | cut planes | watertight | volume error % | "
          "overlap % | max interface dev % of part | lowest face z=0 | pins |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for conn in ("none", "pins"):
        t, c, res = run(mesh, labels, origin, args.pitch, ups, conn, args.repeats)
        j = judge(mesh, res)
        print(f"| {conn} | {t:.2f} | {c:.2f} | {j['parts']} | {res.stats['fragments']} | {res.stats['cut_planes']} | "
              f"{j['watertight']} | {j['volume_err_pct']:.4f} | {j['overlap_pct']:.5f} | {j['interface_dev_pct']:.2g} | "
              f"{j['z0']} | {len(res.pins)} |")
    print("\nJudged on the labelled synthetic shapes of tests/test_export.py (connectors none):\n")
    print("| shape | parts | watertight | volume error % | overlap % | max interface dev % of part | lowest face z=0 | "
          "up refined |")
    print("|---|---|---|---|---|---|---|---|")
    for name, m, lab, o, pitch, ups in synthetic_cases():
        with tempfile.TemporaryDirectory() as tmp:
            res = export_all(m, lab, o, pitch, ups, Path(tmp), connectors="none")
        j = judge(m, res)
        refined = sum(1 for p in res.parts if p.up_source != "input")
        print(f"| {name} | {j['parts']} | {j['watertight']} | {j['volume_err_pct']:.2g} | {j['overlap_pct']:.2g} | "
              f"{j['interface_dev_pct']:.2g} | {j['z0']} | {refined}/{j['parts']} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
