"""The BSP covers in the product: ``slicerplug decompose`` with ``--no-bsp``, the default (``auto``: searched
only when no other alternative is nearly support-free) and ``--bsp`` (always); issue 14 items 1-2.

Per model, both runs end to end through :func:`slicerplug.app.decompose_model` (ranking by the cost model
and export included): the answer's part count, source, the cost model's real support saving, and wall
seconds; plus the best BSP cover the ranking saw (its part count and saving), so a BSP cover that lost
to a cut is visible. Models: the paper-like ones (``slicerplug.testing.paperlike``, ~80 mm) and data meshes
of ``../shared/data/meshes`` scaled as every real-mesh benchmark (``planar_cut_baseline.scaled``).

    nice python benchmarks/bsp_in_product.py [--models helix,lamp,cow.obj] [--out /tmp/bsp_in_product.json]
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE))

DATA = HERE.parents[1] / "shared" / "data" / "meshes"
PAPERLIKE = ("helix", "lamp", "genus3", "table_with_legs", "figure_with_arms", "h_extruded")
MESHES = ("coat_hook.stl", "cow.obj", "castle.stl", "fertility.off", "spice_bracket.stl", "angle_block.STL")


def _mesh(name: str):
    from slicerplug.testing import paperlike

    if name in PAPERLIKE:
        return getattr(paperlike, name)()
    from planar_cut_baseline import scaled

    return scaled(DATA / name)


def _run(mesh, name: str, bsp: bool | None) -> dict:
    from dataclasses import replace

    from slicerplug.app import Options, decompose_model
    from slicerplug.input.shape import shape_from_mesh

    opts = Options(picture=False)
    opts = replace(opts, params=replace(opts.params, bsp=bsp))
    with tempfile.TemporaryDirectory() as tmp:
        t = time.perf_counter()
        res = decompose_model(shape_from_mesh(mesh, name=name), tmp, opts)
        secs = time.perf_counter() - t
    doc = res.to_summary()
    bsps = [a for a in doc["alternatives"] if a.get("source") == "bsp_cover"]
    best_bsp = max(bsps, key=lambda a: a.get("estimated_saving") or -9, default=None)
    return {"parts": doc["part_count"], "source": doc.get("source"), "saving": doc.get("estimated_saving"),
            "seconds": round(secs, 1), "engine_s": doc["timing_s"].get("total"),
            "bsp_searched": doc["counts"].get("bsp_searched"),
            "bsp_seen": len(bsps), "best_bsp": None if best_bsp is None else
            {"parts": best_bsp["part_count"], "saving": best_bsp.get("estimated_saving")},
            "front": doc.get("ranking", {}).get("front")}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--models", default=",".join(PAPERLIKE + MESHES))
    ap.add_argument("--modes", default="off,auto,on", help="which of off (--no-bsp), auto (default), on (--bsp)")
    ap.add_argument("--out", default="/tmp/bsp_in_product.json")
    args = ap.parse_args()
    modes = {"off": False, "auto": None, "on": True}
    chosen = args.modes.split(",")
    rows = {}
    for name in args.models.split(","):
        mesh = _mesh(name)
        rows[name] = {m: _run(mesh, name, modes[m]) for m in chosen}
        Path(args.out).write_text(json.dumps(rows, indent=1))
        print(name, " | ".join(f"{m} {r['parts']} {r['source']} {r['saving']} {r['seconds']} s"
                                 f" (searched {r['bsp_searched']})" for m, r in rows[name].items()), flush=True)
    print("| model | " + " | ".join(f"{m}: parts, source, saving, s" for m in chosen) + " |")
    print("|---|" + "---|" * len(chosen))
    for name, r in rows.items():
        print(f"| {name} | " + " | ".join(f"{r[m]['parts']}, {r[m]['source']}, {100 * r[m]['saving']:.0f} %, "
                                          f"{r[m]['seconds']}" + (" (searched)" if r[m]["bsp_searched"] else "")
                                          for m in chosen) + " |")


if __name__ == "__main__":
    main()
