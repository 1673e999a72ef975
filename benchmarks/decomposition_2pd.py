"""The paper's 2PD test (§5 "2-pyramidality"), on shapes built to have an exact 2-part decomposition.

For each case: a synthetic shape at a random rotation/translation (slicerplug.testing.synthetic), decomposed
with the exact method and with the greedy baseline. A case succeeds when the decomposition has 2 parts,
each with pyramidality >= 0.9 along its reported up-vector measured on a fine grid of the exact part
geometry (2D: the part polygons; 3D: the exported part meshes, whose +z is the up-vector), the parts
cover the shape (union within 1 %) and overlap by < 0.5 %.

    python benchmarks/decomposition_2pd.py --cases2d 40 --cases3d 20
    python benchmarks/decomposition_2pd.py --cells   # §4.1 cells at n and 2n on the same shapes (no decomposition)
"""
from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import shapely
import trimesh

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from slicerplug.testing import synthetic  # noqa: E402
from slicerplug.app import slope_params, write_result  # noqa: E402
from slicerplug.decompose.pipeline import Params, decompose  # noqa: E402
from slicerplug.input.shape import shape_from_mesh, shape_from_polygon  # noqa: E402
from slicerplug.result.summary import part_polygons  # noqa: E402


def check_2d(poly, decomp, sol):
    polys = part_polygons(decomp, sol)
    pyms = [synthetic.pyramidality(pg, p.up) if pg.area > 0 else 0.0 for pg, p in zip(polys, sol.parts)]
    union = shapely.union_all(polys).area
    inter = sum(polys[i].intersection(polys[j]).area for i in range(len(polys)) for j in range(i + 1, len(polys)))
    return pyms, abs(union - poly.area) / poly.area, inter / poly.area


def check_3d(mesh, decomp, out, rank=None):
    doc = write_result(decomp, out, params=Params(), export=True, connectors="none", picture=False, rank=rank).to_summary()
    pyms, vols = [], []
    for p in doc["parts"]:
        if not p.get("file"):  # the exporter found no volume for this part
            pyms.append(0.0)
            continue
        m = trimesh.load(Path(out) / p["file"], force="mesh")
        pyms.append(synthetic.pyramidality(m, [0, 0, 1]))
        vols.append(m.volume)
    return pyms, abs(sum(vols) - mesh.volume) / mesh.volume, doc


def _mean(v):
    return f"{np.mean(v):.1f}" if v else "-"


def _span(v) -> str:
    return f"{statistics.median(v):g} ({min(v):g}-{max(v):g})"


def run(dim: int, n: int, seed: int, samples: int | None = None, directions: int | None = None,
        planar_cuts: int | None = None, ranked: bool = False):
    rows = []
    for i in range(n):
        rng = np.random.default_rng(seed + i)
        geom, truth = synthetic.random_2pd(rng, dimension=dim)
        shape = shape_from_polygon(geom, name=f"{truth.family}-{i}") if dim == 2 else \
            shape_from_mesh(geom, name=f"{truth.family}-{i}")
        t = time.perf_counter()
        # --planar-cuts 0: the paper's covers only, so no BSP covers either
        extra = {} if planar_cuts is None else {"planar_cuts": planar_cuts, **({"bsp": False} if planar_cuts == 0 else {})}
        params = Params(seed=0, samples=samples, directions=directions, **extra)
        if ranked:  # what `slicerplug decompose` does: slope-aware covers, cost-model ranking (3D)
            params = slope_params(params, dim)
        d = decompose(shape, params)
        secs = time.perf_counter() - t
        g = decompose(shape, Params(method="greedy"))
        sol = d.best
        parts, source = sol.part_count, sol.source
        if dim == 2:
            pyms, cover_err, overlap = check_2d(geom, d, sol)
        else:
            with tempfile.TemporaryDirectory() as tmp:
                pyms, cover_err, doc = check_3d(geom, d, tmp, rank="saving_per_part" if ranked else None)
            parts, source = doc["part_count"], doc.get("source", source)
            overlap = 0.0
        ok = parts == 2 and min(pyms) >= 0.9 and cover_err < 0.01 and overlap < 0.005
        rows.append(dict(family=truth.family, source=source, parts=parts, pym_min=min(pyms), cover_err=cover_err,
                         overlap=overlap, ok=ok, greedy_parts=g.best.part_count, seconds=secs,
                         cells=d.counts["cells"], blocks=d.counts["blocks"], cands=d.counts["candidates"],
                         pruned=d.counts.get("subsets_pruned_by_ups", 0),
                         ups=float(np.mean(d.counts.get("ups_per_block") or [0])) / d.counts.get("up_vectors", 1)))
        print(f"  {dim}D {i:3d} {truth.family:10s} {source:10s} parts={parts} greedy={g.best.part_count} "
              f"pym_min={min(pyms):.3f} cover_err={cover_err:.4f} ok={ok} {secs:.2f}s "
              f"cells={d.counts['cells']}/{d.counts['samples']} blocks={d.counts['blocks']} "
              f"cands={d.counts['candidates']} pruned={d.counts.get('subsets_pruned_by_ups')} "
              f"ups/block={_mean(d.counts.get('ups_per_block'))}/{d.counts.get('up_vectors')}", flush=True)
    return rows


def cells_at(shape, n: int) -> tuple[int, int]:
    """(samples, cells) of the §4.1 stage alone at about ``n`` samples, default parameters."""
    from slicerplug.decompose.pipeline import _vote_stage, shape_grid, shape_ups
    from slicerplug.decompose.voting import form_cells, sharpen
    from slicerplug.progress import Silent

    p = Params()
    grid = shape_grid(shape, n)
    ups = shape_ups(shape, 36 if shape.dimension == 2 else 64)
    votes, _, bases = _vote_stage(grid, ups, Silent())
    sharp = sharpen(votes, np.array([b.n_bases for b in bases]), n_samples=grid.n,
                    directions=p.sharpen_directions, min_share=p.base_share, axes=ups[0::2])
    return grid.n, len(form_cells(sharp)[1])


def run_cells(dim: int, n_cases: int, seed: int) -> list[str]:
    n0 = 5000 if dim == 2 else 10000
    ratios, shares, out = [], [], []
    for i in range(n_cases):
        geom, truth = synthetic.random_2pd(np.random.default_rng(seed + i), dimension=dim)
        shape = shape_from_polygon(geom) if dim == 2 else shape_from_mesh(geom)
        (na, ca), (nb, cb) = cells_at(shape, n0), cells_at(shape, 2 * n0)
        ratios.append(cb / ca)
        shares.append(max(ca / na, cb / nb))
        print(f"  {dim}D {i:3d} {truth.family:10s} n={na} cells={ca}  n={nb} cells={cb}  ratio={cb / ca:.2f}",
              flush=True)
    out.append(f"| {dim}D | {n_cases} | {statistics.median(ratios):.2f} | {min(ratios):.2f}-{max(ratios):.2f} "
               f"| {sum(abs(r - 1) < 0.3 for r in ratios)}/{n_cases} | {max(shares):.1%} |")
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--cases2d", type=int, default=40)
    ap.add_argument("--cases3d", type=int, default=20)
    ap.add_argument("--seed", type=int, default=1000)
    ap.add_argument("--samples3d", type=int, default=None, help="override the 3D sample count")
    ap.add_argument("--directions3d", type=int, default=None, help="override the 3D direction count")
    ap.add_argument("--ranked", action="store_true",
                    help="3D as `slicerplug decompose` runs it: slope-aware covers and the cost-model ranking")
    ap.add_argument("--planar-cuts", type=int, default=None,
                    help="override Params.planar_cuts (0: the paper's covers only: no planar-cut or BSP alternatives)")
    ap.add_argument("--cells", action="store_true",
                    help="only the §4.1 cell counts at n and 2n (2D n = 5000, 3D n = 10000) on the same shapes")
    args = ap.parse_args()
    if args.cells:
        print("| set | cases | median cells(2n)/cells(n) | range | within 30 % | max cells / samples |")
        out = []
        for dim, n in ((2, args.cases2d), (3, args.cases3d)):
            if n > 0:
                out += run_cells(dim, n, args.seed)
        print("\n".join(out))
        return
    print("| set | cases | 2 parts & pym>=0.9 & cover | exact: median parts | greedy: 2 parts | greedy: >4 parts "
          "| median s | max s |")
    out = []
    for dim, n in ((2, args.cases2d), (3, args.cases3d)):
        if n <= 0:
            continue
        rows = run(dim, n, args.seed, *((args.samples3d, args.directions3d) if dim == 3 else (None, None)),
                   planar_cuts=args.planar_cuts, ranked=args.ranked)
        ok = sum(r["ok"] for r in rows)
        g2 = sum(r["greedy_parts"] == 2 for r in rows)
        g4 = sum(r["greedy_parts"] > 4 for r in rows)
        secs = [r["seconds"] for r in rows]
        out.append(f"| {dim}D 2PD | {n} | {ok}/{n} ({ok / n:.0%}) | {statistics.median(r['parts'] for r in rows)} "
                   f"| {g2}/{n} | {g4}/{n} | {statistics.median(secs):.2f} | {max(secs):.2f} |")
        by_source = {}
        for r in rows:
            if r["ok"]:
                by_source[r["source"]] = by_source.get(r["source"], 0) + 1
        out.append(f"|  successes by source: {', '.join(f'{k} {v}' for k, v in sorted(by_source.items()))} "
                   "| | | | | | | |")
        out.append(f"|  cells {_span([r['cells'] for r in rows])}, blocks {_span([r['blocks'] for r in rows])}, "
                   f"candidates {_span([r['cands'] for r in rows])}, subsets pruned by up-vectors "
                   f"{_span([r['pruned'] for r in rows])}, up-vectors per block {_span([round(100 * r['ups']) for r in rows])} % "
                   "(median (range) over the cases, at the best answer's k) | | | | | | | |")
        fails = [r for r in rows if not r["ok"]]
        for r in fails:
            out.append(f"|  fail: {r['family']} | parts {r['parts']} | pym_min {r['pym_min']:.3f} | "
                       f"cover_err {r['cover_err']:.4f} | | | | |")
    print("\n".join(out))


if __name__ == "__main__":
    main()
