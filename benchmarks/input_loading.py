"""Load every shape in ../shared/data with slicerplug.input.shape.load_shape; time it; list failures.

    python benchmarks/input_loading.py [DATA_DIR]

Prints a markdown table per group (meshes, planar, kimia99, mpeg7) and a synthetic 100k-triangle /
512x512-image timing. Needs /work/shared/data (or DATA_DIR); never used by the tests.
"""
from __future__ import annotations

import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import trimesh
from PIL import Image

from slicerplug.errors import InputError
from slicerplug.input.shape import load_shape
from slicerplug.input.silhouette import trace_mask

DEFAULT = Path(__file__).resolve().parents[1] / ".." / "shared" / "data"


def _time(fn, repeat=5):
    times = []
    out = None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times), out


def _parse_only(path):
    loaded = trimesh.load(str(path), process=False)
    return loaded.to_mesh() if isinstance(loaded, trimesh.Scene) else loaded


def synthetic_timings(tmp):
    """Median seconds: trimesh's parse of an STL, and load_shape (parse + merge + validate)."""
    rows = []
    two = trimesh.util.concatenate([trimesh.creation.icosphere(subdivisions=6),
                                    trimesh.creation.icosphere(subdivisions=4).apply_translation((3, 0, 0))])
    sphere = trimesh.creation.uv_sphere(count=[160, 158])
    for label, mesh in (("icosphere, 81,920 triangles", trimesh.creation.icosphere(subdivisions=6)),
                        (f"UV sphere, {len(sphere.faces):,} triangles", sphere),
                        ("two spheres, 87,040 triangles, 2 bodies", two),
                        ("icosphere, 327,680 triangles", trimesh.creation.icosphere(subdivisions=7))):
        path = Path(tmp) / "bench.stl"
        mesh.export(path)
        parse, _ = _time(lambda: _parse_only(path), repeat=5)
        total, shape = _time(lambda: load_shape(path), repeat=5)
        rows.append((f"binary STL: {label}", f"{parse:.3f}", f"{total:.3f}", f"{total - parse:.3f}",
                     f"bodies {shape.bodies}, volume {shape.size:.4f}"))
    yy, xx = np.mgrid[:512, :512]
    mask = ((xx - 256) ** 2 + (yy - 256) ** 2 < 200**2) & ((xx - 300) ** 2 + (yy - 200) ** 2 > 60**2)
    mask |= (np.abs(xx - 60) < 30) & (np.abs(yy - 450) < 40)
    t, (poly, _) = _time(lambda: trace_mask(mask), repeat=9)
    rows.append(("trace a 512x512 mask (2 bodies, 1 hole)", "", f"{t:.4f}", "",
                 f"area {poly.area:.0f} px^2 for {mask.sum()} pixels"))
    img = Path(tmp) / "bench.png"
    Image.fromarray(np.where(mask, 0, 255).astype(np.uint8)).save(img)
    t, _ = _time(lambda: load_shape(img), repeat=9)
    rows.append(("load_shape of that mask as a 512x512 PNG", "", f"{t:.4f}", "", ""))
    return rows


def main(argv):
    root = Path(argv[1]) if len(argv) > 1 else DEFAULT
    print("## Timings (median of 5-9 runs)\n\n| case | trimesh parse s | load_shape s | validate s | result |"
          "\n|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for row in synthetic_timings(tmp):
            print("| " + " | ".join(row) + " |")
    groups = [("meshes", sorted((root / "meshes").glob("*"))),
              ("planar", sorted((root / "shapes2d" / "planar").glob("*"))),
              ("kimia99", sorted((root / "shapes2d" / "kimia99").glob("*"))),
              ("mpeg7", sorted((root / "shapes2d" / "mpeg7").glob("*")))]
    if not (root / "meshes").is_dir():
        print(f"\n(no data in {root}: skipped the real shapes)")
        return 0
    for group, files in groups:
        ok, failed, seconds = 0, [], []
        detail = []
        for f in files:
            parse = 0.0
            if group in ("meshes", "planar"):
                t = time.perf_counter()
                _parse_only(f)
                parse = time.perf_counter() - t
            t = time.perf_counter()
            try:
                shape = load_shape(f)
            except InputError as exc:
                failed.append((f.name, str(exc).replace(str(f), f.name)))
                continue
            seconds.append(time.perf_counter() - t)
            ok += 1
            if group in ("meshes", "planar") or shape.bodies > 1 or len(shape.notes) > 2:
                detail.append((f.name, shape.dimension, f"{shape.size:.4g}", shape.bodies,
                               f"{parse:.3f}" if parse else "", f"{seconds[-1]:.3f}", "; ".join(shape.notes)))
        print(f"\n## {group}: {ok}/{len(files)} loaded, median {statistics.median(seconds) if seconds else 0:.3f} s,"
              f" max {max(seconds) if seconds else 0:.3f} s\n")
        if detail:
            print("| file | dim | size | bodies | parse s | load_shape s | notes |\n|---|---|---|---|---|---|---|")
            for row in detail:
                print("| " + " | ".join(str(v) for v in row) + " |")
        if failed:
            print("\n| failed | error |\n|---|---|")
            for fname, msg in failed:
                print(f"| {fname} | {msg} |")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
