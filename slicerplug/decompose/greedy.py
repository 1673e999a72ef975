"""§5 The paper's greedy baseline, for comparison.

"Using the same set of sampled base directions, the greedy scheme searches, along any direction, for
the pyramidal part with the largest area. The found part is removed and the process repeats until all
the connected parts of the remaining shape pass a pyramidality threshold or become too small."

The largest pyramidal part along ``u`` on base ``g`` is the up-part of §4.1: in every column run that
crosses ``g``, the cells from ``g`` up to the run's top. Leftover pieces smaller than ``min_fraction``
of the shape join the part they touch most, so the parts still cover the shape.
"""
from __future__ import annotations

import time

import numpy as np
from scipy import sparse

from ..geometry.grid import DirectionGrids
from .blocks import neighbour_pairs
from .capacity import column_runs, slice_components
from .pyramidality import best_up


def _largest_part(grid, ups, remaining, grids):
    """(size, samples mask) of the largest maximal pyramidal part over all ups and bases."""
    best = (0, None)
    for j in range(0, len(ups), 2):
        dg = grids(ups[j])
        cs = dg.cell_sample
        occ = cs >= 0
        occ[occ] = remaining[cs[occ]]
        if not occ.any():
            continue
        cell_run, run_bottom, run_top = column_runs(occ)
        cell_base, base_row = slice_components(occ)
        nr = len(run_bottom)
        pair = np.unique(cell_base[occ].astype(np.int64) * nr + cell_run[occ])
        pb, pr = pair // nr, pair % nr
        for sign in (1, -1):
            length = (run_top[pr] - base_row[pb] + 1) if sign > 0 else (base_row[pb] - run_bottom[pr] + 1)
            size = np.bincount(pb, weights=length, minlength=len(base_row))
            b = int(size.argmax())
            if size[b] > best[0]:
                runs = np.zeros(nr, dtype=bool)
                runs[pr[pb == b]] = True
                rows = np.broadcast_to(np.arange(occ.shape[0]).reshape((-1,) + (1,) * (occ.ndim - 1)), occ.shape)
                sel = occ & runs[np.maximum(cell_run, 0)]
                sel &= (rows >= base_row[b]) if sign > 0 else (rows <= base_row[b])
                mask = np.zeros(grid.n, dtype=bool)
                mask[dg.cell_sample[sel]] = True
                mask &= remaining
                best = (float(size[b]), mask)
    return best


def _components(pairs, mask, n):
    e = pairs[mask[pairs[:, 0]] & mask[pairs[:, 1]]]
    g = sparse.coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n))
    _, comp = sparse.csgraph.connected_components(g, directed=False)
    return [np.flatnonzero((comp == c) & mask) for c in np.unique(comp[mask])]


def greedy_decompose(shape, params, *, progress=None, min_fraction: float = 0.01):
    """Greedy baseline -> :class:`Decomposition` with a single solution."""
    from .sampling import Decomposition, shape_grid, shape_ups
    from .solutions import Part, Solution

    t0 = time.perf_counter()
    grid = shape_grid(shape, params.samples)
    m = params.directions or (36 if shape.dimension == 2 else 64)
    ups = shape_ups(shape, m)
    y = params.threshold or 0.95
    n = grid.n
    pairs = neighbour_pairs(grid.sample_id)
    labels = np.full(n, -1, dtype=np.int32)
    remaining = np.ones(n, dtype=bool)
    n_parts = 0
    grids = DirectionGrids(grid)
    whole_up, whole_pym, whole_def = best_up(grid, remaining, ups, grids=grids)
    for _ in range(4 * params.max_parts):
        pending = []
        for comp in _components(pairs, remaining, n):
            msk = np.zeros(n, dtype=bool)
            msk[comp] = True
            if len(comp) < min_fraction * n:
                continue
            if best_up(grid, msk, ups, grids=grids)[1] >= y:
                labels[comp] = n_parts
                n_parts += 1
                remaining[comp] = False
            else:
                pending.append(comp)
        if not pending or not remaining.any():
            break
        size, part = _largest_part(grid, ups, remaining, grids)
        if part is None or not part.any():
            break
        labels[part] = n_parts
        n_parts += 1
        remaining &= ~part
    # leftovers (too small, or past the iteration cap) join the part they touch most
    for _ in range(64):
        left = labels < 0
        if not left.any():
            break
        a, b = labels[pairs[:, 0]], labels[pairs[:, 1]]
        fix = (a < 0) & (b >= 0)
        labels[pairs[fix, 0]] = b[fix]
        fix = (b < 0) & (a >= 0)
        labels[pairs[fix, 1]] = a[fix]
    if (labels < 0).any():
        labels[labels < 0] = max(n_parts, 1) - 1
    _, labels = np.unique(labels, return_inverse=True)
    cell_vol = grid.pitch ** grid.dim
    parts, total = [], 0.0
    for i in range(labels.max() + 1):
        msk = labels == i
        u, pym, deficit = best_up(grid, msk, ups, grids=grids)
        total += deficit
        parts.append(Part(index=i, mask=msk, up=u, pyramidality=pym, size=float(msk.sum() * cell_vol),
                          waste=float(deficit * cell_vol)))
    saving = 1.0 - total / whole_def if whole_def > 0 else 0.0
    sol = Solution(part_count=len(parts), parts=parts, labels=labels.astype(np.int32), saving=float(saving),
                   pd_score=float(saving / len(parts)), k=None, threshold=y, status="greedy")
    counts = {"samples": int(n), "directions": int(m), "cells": 0, "blocks": 0, "candidates": 0}
    return Decomposition(shape=shape, grid=grid, ups=ups, best=sol, alternatives=[sol], counts=counts,
                         timing_s={"total": round(time.perf_counter() - t0, 4)},
                         whole_pyramidality=float(whole_pym), whole_waste=float(whole_def * cell_vol),
                         whole_up=whole_up)
