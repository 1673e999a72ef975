"""Speed of ``costmodel.estimate`` (slicing included) vs PrusaSlicer 2.5 on the same meshes, side by side,
and vs an earlier commit of the cost model's own mesh code.

    python benchmarks/costmodel_speed.py [--repeat 3] [--meshes DIR] [--baseline COMMIT] [--no-prusaslicer]

Meshes: the umbrella (91 k triangles) with 3 000 faces subdivided to make exactly 100 036 triangles (same
geometry), the 225 k-triangle #3DBenchy, and the 86 k armadillo scaled to 60 mm. Settings: the
``prusaslicer-2.5-defaults`` profile at 0.2 mm layers (first layer 0.2 mm), supports on (auto, grid),
one orientation (+z). PrusaSlicer gets the same settings via ``to_prusaslicer_ini`` and the mesh already
placed as estimate() places it; its time is the whole ``prusa-slicer --export-gcode`` run.
Reported: median wall-clock and CPU seconds (ours: this process; PrusaSlicer: child CPU time -- the
machine is shared, so CPU time is the steadier figure).

``--baseline COMMIT`` (default 8d1f04e, the mesh code before the speed work) also times that commit's
``costmodel/mesh/*.py``, taken with ``git show`` into a temporary package (the rest of ``costmodel`` is
shared), interleaved run by run with the current code, on the meshes above plus the 80 mm armadillo of
``slicerplug decompose`` (the +z estimate, a tilted one and the ranking's best-orientation search) with the
default profile; it checks that both give the same PrintCost, bit for bit. ``--baseline none`` skips it.
"""
from __future__ import annotations

import argparse
import importlib
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
MESH_MODULES = ("slicer", "support", "material", "cost")


def _baseline_estimate(commit: str, tmp: str):
    """``estimate`` of ``costmodel/mesh`` at ``commit`` (git show into ``tmp``; its imports of
    ``costmodel.mesh.*`` renamed to the temporary package, everything else shared)."""
    pkg = "costmodel_mesh_baseline"
    folder = Path(tmp) / pkg
    folder.mkdir()
    (folder / "__init__.py").write_text("")
    for name in MESH_MODULES:
        src = subprocess.run(["git", "show", f"{commit}:costmodel/mesh/{name}.py"], cwd=ROOT, check=True,
                             capture_output=True, text=True).stdout
        (folder / f"{name}.py").write_text(src.replace("costmodel.mesh.", f"{pkg}."))
    sys.path.insert(0, tmp)
    return importlib.import_module(f"{pkg}.cost").estimate


def _same_cost(a, b) -> bool:
    """Every field of two PrintCosts equal, arrays bit for bit (dtype included)."""
    for k, x in vars(a).items():
        y = getattr(b, k)
        if isinstance(x, np.ndarray):
            if x.dtype != y.dtype or x.shape != y.shape or not np.array_equal(x, y):
                return False
        elif x != y:
            return False
    return True


def _versus_baseline(meshes, commit: str, repeat: int) -> None:
    """Median seconds per call, current vs ``commit``, interleaved (one of each per round)."""
    import trimesh

    from costmodel import estimate, load_profile

    ps = load_profile("prusaslicer-2.5-defaults", overrides=["layer_height_mm=0.2", "first_layer_height_mm=0.2"])
    mk4 = load_profile("prusa-mk4-pla")
    arm = trimesh.load(Path(meshes[0][2]) / "armadillo.obj", force="mesh")
    arm.apply_scale(80.0 / float(np.max(arm.extents)))
    cases = [(name, mesh, ps, (0, 0, 1)) for name, mesh, _ in meshes]
    cases += [("armadillo (80 mm), +z", arm, mk4, (0, 0, 1)),
              ("armadillo (80 mm), tilted", arm, mk4, (0.3, -0.5, -0.8)),
              ("armadillo (80 mm), best orientation", arm, mk4, None)]
    with tempfile.TemporaryDirectory() as tmp:
        old = _baseline_estimate(commit, tmp)
        print(f"\n| case | profile | estimates per call | {commit} wall s | now wall s | {commit} CPU s | now CPU s | "
              "speed-up (wall) | speed-up (CPU) | identical |")
        print("|---|---|---|---|---|---|---|---|---|---|")
        for name, mesh, prof, up in cases:
            calls = {"old": old, "new": estimate}
            res = {k: fn(mesh, prof, up=up) for k, fn in calls.items()}  # warm-up, and the results
            same = _same_cost(res["old"], res["new"]) and all(
                (u0, s0, t0) == (u1, s1, t1) for (u0, s0, t0), (u1, s1, t1)
                in zip(res["old"].candidates, res["new"].candidates))
            walls = {k: [] for k in calls}
            cpus = {k: [] for k in calls}
            for _ in range(repeat):
                for k, fn in calls.items():
                    t0, c0 = time.perf_counter(), time.process_time()
                    fn(mesh, prof, up=up)
                    walls[k].append(time.perf_counter() - t0)
                    cpus[k].append(time.process_time() - c0)
            w = {k: float(np.median(v)) for k, v in walls.items()}
            c = {k: float(np.median(v)) for k, v in cpus.items()}
            n_est = max(len(res["new"].candidates), 1)
            print(f"| {name} | {prof.name} | {n_est} | {w['old']:.2f} | {w['new']:.2f} | {c['old']:.2f} | "
                  f"{c['new']:.2f} | {w['old'] / w['new']:.1f}x | {c['old'] / c['new']:.1f}x | "
                  f"{'yes' if same else 'NO'} |", flush=True)


def _meshes(folder: Path):
    import trimesh

    out = []
    umb = trimesh.load(folder / "umbrella.ply", force="mesh")
    umb = umb.subdivide(face_index=np.arange(3000))
    out.append(("umbrella (subdivided)", umb))
    benchy = trimesh.load(folder / "3DBenchy.ply", force="mesh")
    out.append(("3DBenchy", benchy))
    arm = trimesh.load(folder / "armadillo.obj", force="mesh")
    arm.apply_scale(60.0 / float(np.max(arm.extents)))
    out.append(("armadillo (60 mm)", arm))
    return out


def _child_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--meshes", default="/work/shared/data/meshes")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--baseline", default="8d1f04e",
                    help="also time costmodel/mesh at this commit against the current code ('none': skip)")
    ap.add_argument("--no-prusaslicer", action="store_true", help="skip the PrusaSlicer comparison")
    args = ap.parse_args(argv)
    import trimesh

    from costmodel import estimate, load_profile
    from costmodel.mesh.cost import place
    from costmodel.profiles.slicer_settings import to_prusaslicer_ini

    prof = load_profile("prusaslicer-2.5-defaults", overrides=["layer_height_mm=0.2", "first_layer_height_mm=0.2"])
    have_ps = shutil.which("prusa-slicer") is not None and not args.no_prusaslicer
    meshes = [(name, mesh, args.meshes) for name, mesh in _meshes(Path(args.meshes))]
    print("| mesh | triangles | layers | ours wall s | ours CPU s | PrusaSlicer wall s | PrusaSlicer CPU s | "
          "speed-up (wall) | speed-up (CPU) |")
    print("|---|---|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        ini = os.path.join(tmp, "p.ini")
        Path(ini).write_text(to_prusaslicer_ini(prof))
        for name, mesh, _ in meshes:
            estimate(mesh, prof, up=(0, 0, 1))  # warm-up (imports, caches)
            walls, cpus = [], []
            for _ in range(args.repeat):
                t0, c0 = time.perf_counter(), time.process_time()
                cost = estimate(mesh, prof, up=(0, 0, 1))
                walls.append(time.perf_counter() - t0)
                cpus.append(time.process_time() - c0)
            ps_w, ps_c = [], []
            if have_ps:
                stl = os.path.join(tmp, "m.stl")
                trimesh.Trimesh(place(np.asarray(mesh.vertices), (0, 0, 1)), mesh.faces, process=False).export(stl)
                for _ in range(args.repeat):
                    c0, t0 = _child_cpu(), time.perf_counter()
                    subprocess.run(["prusa-slicer", "--export-gcode", "--load", ini, stl, "-o",
                                    os.path.join(tmp, "m.gcode")], capture_output=True, check=True)
                    ps_w.append(time.perf_counter() - t0)
                    ps_c.append(_child_cpu() - c0)
            w, c = float(np.median(walls)), float(np.median(cpus))
            pw = float(np.median(ps_w)) if ps_w else float("nan")
            pc = float(np.median(ps_c)) if ps_c else float("nan")
            print(f"| {name} | {len(mesh.faces)} | {cost.layers} | {w:.2f} | {c:.2f} | {pw:.2f} | {pc:.2f} | "
                  f"{pw / w:.1f}x | {pc / c:.1f}x |", flush=True)
    if args.baseline.lower() != "none":
        _versus_baseline(meshes, args.baseline, args.repeat)
    print(f"\nload average at the end: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
