"""Draw ``decomposition.png`` again from finished result folders, and time the renderer.

    python benchmarks/picture_gallery.py OUT [OUT ...] [--name picture.png] [--repeat 3]

Each OUT is a ``slicerplug decompose`` result folder: 3D from ``summary.json`` + the part files and
their ``to_print_frame``, 2D from the parts' ``polygon_wkt`` and ``up``. The picture is written to
``OUT/<name>`` (default ``picture.png``, so the one decompose wrote stays for comparison) with the
title decompose uses (the summary's own ``estimated_saving``). Prints a markdown table: model,
parts, triangles, best render time of ``--repeat`` runs.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from slicerplug.report.picture import decomposition_picture, parts_from_print_frame, polygon_picture  # noqa: E402


def picture_of(folder: Path) -> tuple[bytes, int, int, float]:
    """(png, parts, triangles, seconds of the render call) of one result folder."""
    import shapely
    import trimesh

    doc = json.loads((folder / "summary.json").read_text())
    title = (f"{Path(doc['input']).name}: {doc['part_count']} part(s), "
             f"estimated saving {doc['estimated_saving']:.1%}")
    if doc["dimension"] == 2:
        polys = [shapely.from_wkt(p["polygon_wkt"]) for p in doc["parts"]]
        ups = [p["up"] for p in doc["parts"]]
        t0 = time.perf_counter()
        png = polygon_picture(polys, ups, title=title)
        return png, len(polys), 0, time.perf_counter() - t0
    meshes = [trimesh.load(folder / p["file"], force="mesh") if p.get("file") else None for p in doc["parts"]]
    frames = [p.get("to_print_frame") for p in doc["parts"]]
    t0 = time.perf_counter()
    parts = parts_from_print_frame([(m.vertices, m.faces) if m else None for m in meshes], frames)
    png = decomposition_picture(parts, title=title)
    return png, len(parts), sum(len(m.faces) for m in meshes if m), time.perf_counter() - t0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folders", nargs="+", type=Path)
    ap.add_argument("--name", default="picture.png")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    print("| model | parts | triangles | render s |\n| --- | ---: | ---: | ---: |")
    for folder in args.folders:
        runs = [picture_of(folder) for _ in range(max(1, args.repeat))]
        png, n, tris, _ = runs[0]
        (folder / args.name).write_bytes(png)
        print(f"| {folder.name} | {n} | {tris} | {min(r[3] for r in runs):.2f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
