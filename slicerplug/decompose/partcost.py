"""Support cost of candidate parts along admissible up-vectors: the proxy the BSP cover minimises.

Not in the paper (its objective is the voxel deficit of eq. 4–5): every candidate part is costed by the
support an FDM slicer would print for it, along each of its admissible up-vectors.

The proxy is the slope-aware deficit of :mod:`.slope` (a cell of a layer overhangs when no cell of the
layer below lies within ``reach`` cells, ``reach = 1 / tan(printable slope)``; its support column runs
down to the next material or the base plane), times the voxel volume:

    support_mm3(P, u) = slope_deficit(P, u) * pitch^d

so surfaces steeper than the profile's printable slope need none. The cover then minimises

    sum over chosen parts P of  min_u support_mm3(P, u) + part_cost_mm3

(a per-part price in mm³ of support, for gluing). ``benchmarks/bsp_candidates.py`` checks the proxy's
rank agreement (Spearman) with :func:`costmodel.estimate` on the parts' exact geometry (RESULTS.md).

Vectorised: per up-vector, every mask that lists it is rasterised in one batch on the up-vector's rotated
raster (:class:`~slicerplug.geometry.grid.DirectionGrid`, cropped to the batch's bounding box) and measured by
:func:`.slope.slope_deficit_batch` at once — no Python loop over voxels or parts.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry.grid import BaseGrid, DirectionGrids
from .slope import slope_deficit_batch

__all__ = ["PartCosts", "part_costs", "support_cells"]


def support_cells(grid: BaseGrid, masks: np.ndarray, ups: np.ndarray, *, reach: float, grids: DirectionGrids,
                  use: np.ndarray | None = None, group: int = 8, chunk_cells: int = 4_000_000) -> np.ndarray:
    """Slope-aware support (cells) of every part along every up-vector it may print along.

    masks : (q, n) bool samples of each part; ups : (u, d) unit up-vectors
    use : (q, u) bool — pairs to evaluate (default all); the others are -1
    grids : rotated-raster cache (``u`` and ``-u`` share one raster, :class:`DirectionGrids`)
    group : parts per batch: per up-vector the parts are ordered by their centre on the raster and
        measured ``group`` at a time, each batch on the raster cropped to its own bounding box (two cells
        of margin: a rotated cell stands for a sample at most one cell away), within ``chunk_cells``
    Returns support : (q, u) int64 cells (-1 where not evaluated, or where the part is empty).
    """
    masks = np.asarray(masks, dtype=bool)
    ups = np.asarray(ups, dtype=float)
    if masks.ndim != 2 or masks.shape[1] != grid.n:
        raise ValueError(f"masks must be (q, {grid.n}), got {masks.shape}")
    if ups.ndim != 2 or ups.shape[1] != grid.dim:
        raise ValueError(f"ups must be (u, {grid.dim}), got {ups.shape}")
    if reach <= 0:
        raise ValueError(f"reach must be > 0, got {reach}")
    q, nu = len(masks), len(ups)
    use = np.ones((q, nu), dtype=bool) if use is None else np.asarray(use, dtype=bool)
    use = use & masks.any(axis=1)[:, None]
    out = np.full((q, nu), -1, dtype=np.int64)
    for j in range(nu):
        rows = np.flatnonzero(use[:, j])
        if len(rows) == 0:
            continue
        dg = grids(ups[j])
        cs = dg.cell_sample
        shape = np.array(cs.shape)
        # each sample's rotated cell; every cell standing for a sample lies within one cell of it
        at = np.stack(np.unravel_index(dg.sample_cell, cs.shape), axis=1)  # (n, d)
        sub = masks[rows]
        cnt = np.maximum(sub.sum(axis=1), 1)
        centre = (sub.astype(np.float32) @ at.astype(np.float32)) / cnt[:, None]  # (r, d)
        order = np.lexsort(tuple((centre // 8).T[::-1]))  # neighbouring parts batch together
        rows, sub = rows[order], sub[order]
        s = 0
        while s < len(rows):
            # grow the batch while its cropped raster stays within the cell budget
            e = min(len(rows), s + max(1, group))
            union = sub[s:e].any(axis=0)
            lo = np.maximum(at[union].min(axis=0) - 2, 0)
            hi = np.minimum(at[union].max(axis=0) + 3, shape)
            box = tuple(slice(int(a), int(b)) for a, b in zip(lo, hi))
            cb = cs[box]
            step = max(1, chunk_cells // max(cb.size, 1))
            e = min(e, s + step)
            pos = np.flatnonzero(cb >= 0)
            owner = cb.reshape(-1)[pos]
            inside = np.zeros((e - s, cb.size), dtype=bool)
            inside[:, pos] = sub[s:e][:, owner]  # (c, H, W[, D]) along +ups[j], gathered on occupied cells only
            out[rows[s:e], j] = slope_deficit_batch(inside.reshape((e - s,) + cb.shape), reach, projected=False)[0]
            s = e
    return out


@dataclass(frozen=True)
class PartCosts:
    """Per candidate part: its support proxy along each admissible up-vector and the best of them.

    support_mm3 : (q, u) float — NaN where the up-vector is not admissible for the part
    best_up : (q,) int — index into ``ups`` of the least support
    best_mm3 : (q,) float — that least support
    waste : (q,) int64 — the cover's cost in cells: best support + the per-part cost
    """

    support_mm3: np.ndarray
    best_up: np.ndarray
    best_mm3: np.ndarray
    waste: np.ndarray


def part_costs(grid: BaseGrid, masks: np.ndarray, ups: np.ndarray, *, reach: float, grids: DirectionGrids,
               part_cost_mm3: float, use: np.ndarray | None = None) -> PartCosts:
    """Support proxy (mm³) of each candidate along its admissible up-vectors, and its cover cost.

    masks : (q, n) bool; ups : (u, d); use : (q, u) bool admissible pairs (default all)
    part_cost_mm3 : price of one more part, in mm³ of support (>= 0)
    waste = round((best support + part_cost_mm3) / pitch^d) cells — what
    :func:`.cover.solve_covers` minimises ("total support plus a per-part cost").
    """
    if part_cost_mm3 < 0:
        raise ValueError(f"part_cost_mm3 must be >= 0, got {part_cost_mm3}")
    cell = grid.pitch ** grid.dim
    cells = support_cells(grid, masks, ups, reach=reach, grids=grids, use=use)
    sup = np.where(cells >= 0, cells * cell, np.nan)
    filled = np.where(np.isnan(sup), np.inf, sup)
    best_up = filled.argmin(axis=1)
    best = filled[np.arange(len(filled)), best_up]
    if not np.isfinite(best).all():
        raise ValueError("every part needs at least one admissible up-vector")
    waste = np.rint((best + part_cost_mm3) / cell).astype(np.int64)
    return PartCosts(support_mm3=sup, best_up=best_up, best_mm3=best, waste=waste)
