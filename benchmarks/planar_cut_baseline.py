"""The strong simple baseline of issue 5: the best single planar cut, against our decomposition.

For each mesh: axis-normal planes (x, y, z) at 7 heights (10 %..90 % of the extent); each half is
laid cut-face down (the half below the plane prints upside down, the half above upright) and costed
by the cost model; the cut with the least total support wins. Ours: `decompose_model` with the default
cost-model ranking. Both are compared with the whole model in its best orientation (cost model).
Meshes smaller than 20 mm or larger than 150 mm are scaled to 50 mm (as in verify_meshes.py).

    python benchmarks/planar_cut_baseline.py [--meshes a.stl,b.obj,...] [--profile prusa-mk4-pla]
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import trimesh

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import costmodel  # noqa: E402
from costmodel.mesh.cost import place  # noqa: E402
from slicerplug.app import Options, decompose_model  # noqa: E402
from slicerplug.parts.cutting import to_manifold, to_trimesh  # noqa: E402
from slicerplug.input.shape import shape_from_mesh  # noqa: E402

DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "meshes"
DEFAULT = ("over_t.stl,mushroom.off,f_shape.stl,hook.stl,coat_hook.stl,angle_block.STL,overhang.obj,bridge.obj,"
           "spice_bracket.stl,umbrella.ply,clamp.stl,castle.stl,ipadstand.obj,cow.obj,duck.ply,broken_stool.stl")


def scaled(path: Path) -> trimesh.Trimesh:
    """A benchmark mesh loaded and repaired like an input; under 20 mm or over 150 mm it is scaled to 50 mm
    (the one scaling every real-mesh benchmark uses)."""
    mesh = shape_from_mesh(trimesh.load(path, force="mesh"), name=path.name).mesh
    ext = float(np.max(mesh.extents))
    if ext < 20 or ext > 150:
        mesh = mesh.copy()
        mesh.apply_scale(50.0 / ext)
    return mesh


def support(mesh: trimesh.Trimesh, up, profile) -> float:
    placed = trimesh.Trimesh(place(np.asarray(mesh.vertices), up), mesh.faces, process=False)
    return float(costmodel.estimate(placed, profile, up=(0.0, 0.0, 1.0)).support_volume_mm3)


def best_planar_cut(mesh: trimesh.Trimesh, profile) -> tuple[float, str]:
    solid = to_manifold(mesh)
    lo, hi = mesh.bounds
    best = (np.inf, "")
    for axis in range(3):
        n = np.eye(3)[axis]
        for f in np.linspace(0.1, 0.9, 7):
            off = float(lo[axis] + f * (hi[axis] - lo[axis]))
            above, below = solid.split_by_plane(tuple(n), off)
            if above.is_empty() or below.is_empty():
                continue
            total = support(to_trimesh(above), n, profile) + support(to_trimesh(below), -n, profile)
            if total < best[0]:
                best = (total, f"{'xyz'[axis]} at {f:.0%}")
    return best


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--meshes", default=DEFAULT)
    ap.add_argument("--profile", default=None)
    args = ap.parse_args()
    profile = costmodel.load_profile(args.profile)
    print(f"profile {profile.name}; support volumes in mm3 (cost model)\n")
    print("| mesh | whole (best orientation) | best single planar cut | cut | its saving | ours: parts | ours: support "
          "| ours: saving | s |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name in args.meshes.split(","):
        t = time.perf_counter()
        mesh = scaled(DATA / name)
        whole = costmodel.estimate(mesh, profile)
        w = float(whole.support_volume_mm3)
        cut_sup, cut = best_planar_cut(mesh, profile)
        with tempfile.TemporaryDirectory() as tmp:
            src = Path(tmp) / "model.stl"
            mesh.export(src)
            doc = decompose_model(src, Path(tmp) / "out", Options(profile=profile, rank="saving_per_part",
                                                                 picture=False, connectors="none")).to_summary()
        ours = doc.get("cost", {}).get("totals", {}).get("support_volume_mm3")

        def sav(x):
            return "n/a" if w < 5 or x is None else f"{1 - x / w:.0%}"

        print(f"| {name} | {w:.0f} | {cut_sup:.0f} | {cut} | {sav(cut_sup)} | {doc['part_count']} | "
              f"{'-' if ours is None else f'{ours:.0f}'} | {sav(ours)} | {time.perf_counter() - t:.0f} |", flush=True)


if __name__ == "__main__":
    main()
