"""BSP candidates and the support objective (issue 14 items 1-2): the best single planar cut vs the BSP cover.

Per item (the paper-like models of ``slicerplug.testing.paperlike``, about 80 mm, and meshes of
``../shared/data/meshes`` scaled as ``real_slicer_decides.scaled`` does: under 20 mm or over 150 mm -> 50 mm):

- samples and up-vectors as ``slicerplug decompose`` makes them (``shape_grid`` at ``--samples``,
  ``shape_ups`` with 64 axes), the profile's printable slope as ``reach`` (prusa-mk4-pla: 41.6°);
- **one cut**: ``solutions.planar_cuts`` (the pipeline's best single planar cuts, ``--planar-cuts 4``), each
  cut along its labels and costed (below); the least real support wins;
- **BSP**: ``bsp.bsp_solutions`` with ``--part-cost`` mm³, max 8 parts; every cover costed; reported: the
  cover with the least real support ("best") and the fewest-parts cover whose real saving is within 5
  points of the best ("pick", issue 14 item 3's rule);
- **cost**: the input mesh cut along the labels with ``export_all(mesh, labels, origin, pitch, ups, None,
  connectors="none", plate=False)`` (exact planar cuts, parts base-down), each part by
  ``costmodel.estimate(part, up=+z)``, the whole by ``costmodel.estimate`` in its best orientation;
  saving = 1 - support(parts) / support(whole);
- **calibration** (``partcost``'s proxy vs the cost model): for every costed part, the proxy
  (slope-aware support cells x pitch³ along the part's exported up) against ``estimate``'s support of its
  exact geometry; and the whole along the first 8 up-vector axes (both signs) against ``estimate(mesh, up=u)``.
  Spearman rank correlation per item and pooled.

    nice python benchmarks/bsp_candidates.py [--items table_with_legs,coat_hook.stl] [--samples 10000]
        [--part-cost 20] [--out /tmp/bsp_candidates.json]
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import trimesh

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE))

from planar_cut_baseline import scaled  # noqa: E402  (loaded like an input; under 20 / over 150 mm -> 50 mm)

DATA = HERE.parent.parent / "shared" / "data" / "meshes"
REACH_SCALES = (1.26, 1.79)  # calibration only: the proxy with a wider reach (diagonal steps printable, 2 cells)
REAL = ["coat_hook.stl", "broken_stool.stl", "castle.stl", "cow.obj", "angle_block.STL", "fertility.off"]


def item_mesh(name: str) -> trimesh.Trimesh:
    from slicerplug.testing.paperlike import MODELS

    return MODELS[name]() if name in MODELS else scaled(DATA / name)


def cost_labels(mesh, grid, labels, ups, prof):
    """Exact parts of ``labels`` (n,) / ``ups`` (l, 3): (support per part mm³, exported ups, part meshes)."""
    import costmodel
    from slicerplug.parts.export import export_all

    lab = np.full(grid.occ.shape, -1, dtype=np.int64)
    lab[tuple(grid.sample_index.T)] = labels
    res = export_all(mesh, lab, grid.origin, grid.pitch, np.asarray(ups, float), None, connectors="none",
                     plate=False)
    sup = [float(costmodel.estimate(p.mesh, prof, up=(0.0, 0.0, 1.0)).support_volume_mm3) for p in res.parts]
    bodies = int(sum(len(p.mesh.split(only_watertight=False)) for p in res.parts))
    return sup, [np.asarray(p.up, float) for p in res.parts], [p.index for p in res.parts], bodies


def run_item(name: str, args, prof) -> dict:
    import costmodel
    from slicerplug.decompose.bsp import bsp_solutions
    from slicerplug.decompose.partcost import support_cells
    from slicerplug.decompose.pipeline import shape_grid, shape_ups
    from slicerplug.decompose.slope import reach_cells
    from slicerplug.decompose.solutions import planar_cuts
    from slicerplug.geometry.grid import DirectionGrids
    from slicerplug.input.shape import shape_from_mesh

    mesh = item_mesh(name)
    shape = shape_from_mesh(mesh, name=name)
    grid = shape_grid(shape, args.samples)
    ups = shape_ups(shape, 64)
    grids = DirectionGrids(grid)
    reach = reach_cells(float(prof.effective_threshold_deg))
    cell = grid.pitch ** 3
    whole = costmodel.estimate(mesh, prof)
    w_sup = float(whole.support_volume_mm3)
    out = {"item": name, "samples": int(grid.n), "whole_mm3": w_sup, "calib": []}

    def proxy(mask, up, scale=1.0):
        return float(support_cells(grid, mask[None], np.asarray(up, float)[None], reach=reach * scale,
                                   grids=grids)[0, 0]) * cell

    def evaluate(labels, part_ups, kind):
        sup, eups, idx, bodies = cost_labels(mesh, grid, labels, part_ups, prof)
        for s, u, i in zip(sup, eups, idx):
            out["calib"].append({"kind": kind, "proxy": proxy(labels == i, u), "real": s,
                                 "alt": [proxy(labels == i, u, k) for k in REACH_SCALES]})
        total = float(sum(sup))
        return total, (1.0 - total / w_sup) if w_sup > 0 else 0.0, bodies

    t = time.perf_counter()
    cuts = planar_cuts(grid, ups, 4, reach, grids)
    out["cut_s"] = time.perf_counter() - t
    best_cut = None
    for c in cuts:
        total, saving, bodies = evaluate(c.above.astype(np.int64), c.ups, "cut")
        if best_cut is None or total < best_cut["support_mm3"]:
            best_cut = {"support_mm3": total, "saving": saving, "parts": 2, "bodies": bodies}
    out["cut"] = best_cut
    t = time.perf_counter()
    sols = bsp_solutions(grid, ups, reach=reach, grids=grids, part_cost_mm3=args.part_cost, max_parts=8,
                         time_limit_s=args.time_limit, seed=0)
    out["bsp_s"] = time.perf_counter() - t
    covers = []
    for s in sols:
        total, saving, bodies = evaluate(s.labels, np.array([p.up for p in s.parts]), "bsp")
        covers.append({"parts": s.part_count, "bodies": bodies, "support_mm3": total, "saving": saving,
                       "proxy_mm3": float(sum(proxy(p.mask, p.up) for p in s.parts))})
    out["bsp"] = covers
    # the whole along the first 8 axes, both signs: proxy vs estimate
    allm = np.ones(grid.n, dtype=bool)
    for u in ups[:16]:
        out["calib"].append({"kind": "whole_up", "proxy": proxy(allm, u),
                             "alt": [proxy(allm, u, k) for k in REACH_SCALES],
                             "real": float(costmodel.estimate(mesh, prof, up=tuple(u)).support_volume_mm3)})
    return out


def pick(covers: list, tol: float = 0.05):
    if not covers:
        return None, None
    best = min(covers, key=lambda c: (c["support_mm3"], c["parts"]))
    fewest = min((c for c in covers if c["saving"] >= best["saving"] - tol), key=lambda c: c["parts"])
    return best, fewest


def spearman(calib: list, alt: int | None = None) -> float:
    from scipy.stats import spearmanr

    if len(calib) < 3:
        return float("nan")
    px = [c["proxy"] if alt is None else c["alt"][alt] for c in calib]
    if len(set(px)) < 2 or len({c["real"] for c in calib}) < 2:
        return float("nan")  # constant (e.g. every part support-free by both): rank agreement undefined
    r = spearmanr(px, [c["real"] for c in calib])
    return float(r.statistic if hasattr(r, "statistic") else r.correlation)


def table(results: list) -> str:
    rows = ["| item | samples | whole mm³ | one cut: bodies, support, saving | "
            "BSP best: parts (bodies), support, saving | BSP pick (fewest within 5 pts): parts (bodies), saving | "
            "cut s | BSP s | Spearman proxy/real (parts; whole × 16 ups) |",
            "|---|---|---|---|---|---|---|---|---|"]
    for r in results:
        best, few = pick(r["bsp"])
        c = r["cut"]
        parts = [x for x in r["calib"] if x["kind"] != "whole_up"]
        ups_ = [x for x in r["calib"] if x["kind"] == "whole_up"]
        cut_s = f"{c['bodies']}, {c['support_mm3']:.0f}, {100 * c['saving']:.0f} %" if c else "–"
        b_s = (f"{best['parts']} ({best['bodies']}), {best['support_mm3']:.0f}, {100 * best['saving']:.0f} %"
               if best else "none")
        f_s = f"{few['parts']} ({few['bodies']}), {100 * few['saving']:.0f} %" if few else "none"
        rows.append(f"| {r['item']} | {r['samples']} | {r['whole_mm3']:.0f} | {cut_s} | {b_s} | {f_s} | "
                    f"{r['cut_s']:.1f} | {r['bsp_s']:.1f} | {spearman(parts):.2f}; {spearman(ups_):.2f} |")
    allp = [x for r in results for x in r["calib"] if x["kind"] != "whole_up"]
    allu = [x for r in results for x in r["calib"] if x["kind"] == "whole_up"]
    rows.append("")
    rows.append(f"Pooled Spearman, proxy vs cost model: parts {spearman(allp):.2f} (n = {len(allp)}), "
                f"whole along 16 ups {spearman(allu):.2f} (n = {len(allu)}); with the reach x "
                + ", x ".join(f"{k}: parts {spearman(allp, i):.2f}, ups {spearman(allu, i):.2f}"
                              for i, k in enumerate(REACH_SCALES)))
    rows.append("")
    per = []
    for r in results:
        u = [x for x in r["calib"] if x["kind"] == "whole_up"]
        per.append(f"{r['item']} " + " / ".join(f"{spearman(u, a):.2f}" for a in (None, *range(len(REACH_SCALES)))))
    rows.append("Per item, the whole along 16 ups, Spearman at reach x 1 / "
                + " / ".join(f"x {k}" for k in REACH_SCALES) + ": " + "; ".join(per))
    return "\n".join(rows)


def main(argv=None) -> int:
    from slicerplug.testing.paperlike import MODELS

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--items", default=",".join(list(MODELS) + REAL))
    ap.add_argument("--samples", type=int, default=10000)
    ap.add_argument("--part-cost", type=float, default=20.0)
    ap.add_argument("--time-limit", type=float, default=5.0)
    ap.add_argument("--out", default="/tmp/bsp_candidates.json")
    ap.add_argument("--report", action="store_true", help="only print the table from --out")
    args = ap.parse_args(argv)
    import costmodel

    prof = costmodel.load_profile(None)
    outp = Path(args.out)
    done = {r["item"]: r for r in json.loads(outp.read_text())} if outp.exists() else {}
    if not args.report:
        for name in args.items.split(","):
            if name in done:
                continue
            t = time.perf_counter()
            done[name] = run_item(name, args, prof)
            done[name]["wall_s"] = time.perf_counter() - t
            outp.write_text(json.dumps(list(done.values()), indent=1))
            print(f"{name}: {done[name]['wall_s']:.0f} s", file=sys.stderr, flush=True)
    names = args.items.split(",")
    print(table([done[n] for n in names if n in done]))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
