"""Speed of ``costmodel.estimate`` (slicing included) vs PrusaSlicer 2.5 on the same meshes, side by side.

    python benchmarks/costmodel_speed.py [--repeat 3] [--meshes DIR]

Meshes: the umbrella (91 k triangles) with 3 000 faces subdivided to make exactly 100 036 triangles (same
geometry), the 225 k-triangle #3DBenchy, and the 86 k armadillo scaled to 60 mm. Settings: the
``prusaslicer-2.5-defaults`` profile at 0.2 mm layers (first layer 0.2 mm), supports on (auto, grid),
one orientation (+z). PrusaSlicer gets the same settings via ``to_prusaslicer_ini`` and the mesh already
placed as estimate() places it; its time is the whole ``prusa-slicer --export-gcode`` run.
Reported: median wall-clock and CPU seconds (ours: this process; PrusaSlicer: child CPU time -- the
machine is shared, so CPU time is the steadier figure).
"""
from __future__ import annotations

import argparse
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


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
    args = ap.parse_args(argv)
    import trimesh

    from costmodel import estimate, load_profile
    from costmodel.mesh.cost import place
    from costmodel.profiles.slicer_settings import to_prusaslicer_ini

    prof = load_profile("prusaslicer-2.5-defaults", overrides=["layer_height_mm=0.2", "first_layer_height_mm=0.2"])
    have_ps = shutil.which("prusa-slicer") is not None
    print("| mesh | triangles | layers | ours wall s | ours CPU s | PrusaSlicer wall s | PrusaSlicer CPU s | "
          "speed-up (wall) | speed-up (CPU) |")
    print("|---|---|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        ini = os.path.join(tmp, "p.ini")
        Path(ini).write_text(to_prusaslicer_ini(prof))
        for name, mesh in _meshes(Path(args.meshes)):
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
    print(f"\nload average at the end: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
