"""Synthetic 2PD sets (the paper's ground-truth test) for the engine benchmark, and their checks.

    python benchmarks/synthetic_sets.py [N2D] [N3D] [SEED]

Import :func:`make_2pd_set` to get the cases and :func:`score_parts` to judge a decomposition of
one against the issue's criteria (2 parts, each >= 0.9 pyramidal along its reported up-vector on a
fine grid, union within 1 % of the shape, pairwise overlap < 0.5 %). Run as a script it validates
a set (whole shape < 0.9 pyramidal along its best direction, ground-truth parts >= 0.99) and prints
a markdown table per family.
"""
from __future__ import annotations

import statistics
import sys
import time
from pathlib import Path

import numpy as np
import shapely

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from slicerplug.testing.synthetic import (FAMILIES_2D, FAMILIES_3D, best_pyramidality, candidate_ups,  # noqa: E402
                                  coverage_and_overlap, generate, pyramidality)


def make_2pd_set(n: int, dim: int, seed: int = 0, *, size_mm: float = 40.0):
    """``n`` synthetic 2PD cases in ``dim`` dimensions: a list of ``(geometry, GroundTruth)``.

    Families are taken in turn (case i is family ``i % len(families)``) and case i is drawn from
    ``numpy.random.default_rng([seed, i])``, so a case does not change when ``n`` does.
    """
    if dim not in (2, 3):
        raise ValueError(f"dim must be 2 or 3, got {dim}")
    families = FAMILIES_2D if dim == 2 else FAMILIES_3D
    return [generate(families[i % len(families)], np.random.default_rng([seed, i]), dimension=dim, size_mm=size_mm)
            for i in range(n)]


def _extent(geometry):
    if isinstance(geometry, shapely.Geometry):
        b = np.asarray(geometry.bounds).reshape(2, 2)
        return float(np.ptp(b, axis=0).max())
    return float(np.max(geometry.extents))


def score_parts(geometry, parts, ups, *, pitch: float | None = None) -> dict:
    """Judge a decomposition of ``geometry`` into ``parts`` (polygons or trimesh meshes, in the
    input frame) printed along ``ups`` (k, d).

    Returns a dict: ``part_count``, ``pyramidality`` (list, fine grid: extent/500 in 2D,
    extent/150 in 3D unless ``pitch``), ``min_pyramidality``, ``coverage_error`` (|union - shape| /
    shape, symmetric difference), ``overlap`` (largest pairwise intersection / shape) and ``passed``
    (the issue's criteria for a 2PD case).
    """
    ups = np.asarray(ups, dtype=float)
    if len(parts) != len(ups):
        raise ValueError(f"{len(parts)} parts but {len(ups)} up-vectors")
    extent = _extent(geometry)
    planar = isinstance(geometry, shapely.Geometry)
    if pitch is None:
        pitch = extent / (500 if planar else 150)
    pym = [float(pyramidality(p, u, pitch=pitch)) for p, u in zip(parts, ups)]
    # ray-based in 3D: manifold3d's union of two halves sharing a cut face can lose volume
    coverage, overlap = coverage_and_overlap(geometry, parts, pitch=None if planar else pitch)
    return dict(part_count=len(parts), pyramidality=pym, min_pyramidality=min(pym, default=0.0),
                coverage_error=float(coverage), overlap=float(overlap),
                passed=bool(len(parts) == 2 and min(pym, default=0) >= 0.9 and coverage <= 0.01 and overlap < 0.005))


def _validate(cases, dim):
    rows = {}
    for geometry, truth in cases:
        t = time.perf_counter()
        extent = _extent(geometry)
        ups = candidate_ups(geometry, n=720 if dim == 2 else 256, boundary=64)
        whole, _ = best_pyramidality(geometry, ups=ups, pitch=extent / (400 if dim == 2 else 80))
        score = score_parts(geometry, truth.parts, truth.ups)
        row = rows.setdefault(truth.family, dict(n=0, whole=[], part=[], coverage=[], overlap=[], passed=0, s=[]))
        row["n"] += 1
        row["whole"].append(whole)
        row["part"].append(score["min_pyramidality"])
        row["coverage"].append(score["coverage_error"])
        row["overlap"].append(score["overlap"])
        row["passed"] += score["passed"]
        row["s"].append(time.perf_counter() - t)
    return rows


def main(argv):
    n2 = int(argv[1]) if len(argv) > 1 else 25
    n3 = int(argv[2]) if len(argv) > 2 else 30
    seed = int(argv[3]) if len(argv) > 3 else 2014
    for dim, n in ((2, n2), (3, n3)):
        t = time.perf_counter()
        cases = make_2pd_set(n, dim, seed)
        made = time.perf_counter() - t
        rows = _validate(cases, dim)
        print(f"\n### {dim}D: {n} cases, seed {seed}, generated in {made:.2f} s\n")
        print("| family | cases | whole best pym (max / mean) | ground-truth part pym (min) | coverage error (max) "
              "| overlap (max) | criteria met | check s (median) |")
        print("|---|---|---|---|---|---|---|---|")
        for family, r in rows.items():
            print(f"| {family} | {r['n']} | {max(r['whole']):.3f} / {statistics.mean(r['whole']):.3f} | "
                  f"{min(r['part']):.4f} | {max(r['coverage']):.1e} | {max(r['overlap']):.1e} | {r['passed']}/{r['n']} | "
                  f"{statistics.median(r['s']):.2f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
