"""Pyramidality (eq. 3–4) and waste (eq. 5) of an arbitrary set of samples along any up-vector.

Measured on the rotated raster of the up-vector (:class:`~slicerplug.geometry.grid.DirectionGrid`). A planar cut
through the axis-aligned sample grid looks jagged by about one cell in a rotated raster, so two raster
artefacts are not counted as deficit: a column starting one row above the base plane (the base grace)
and single-cell gaps inside a column (filled, like a one-cell closing along the up axis).
"""
from __future__ import annotations

import numpy as np

from ..geometry.grid import BaseGrid, DirectionGrid, direction_grid


def raster_measures(dg: DirectionGrid, mask: np.ndarray) -> tuple[float, int, int]:
    """(pym, deficit cells, projected cells) of the samples ``mask`` : (n,) bool in raster ``dg``."""
    inside = mask_cells(dg, mask)
    if inside is None:
        return 0.0, 0, 0
    d, p = strict_deficit_batch(inside[None])
    d, p = int(d[0]), int(p[0])
    return 1.0 - d / max(p, 1), d, p


def masks_deficit(dg: DirectionGrid, masks: np.ndarray) -> np.ndarray:
    """The deficit cells (eq. 4) of each of ``masks`` : (q, n) bool in raster ``dg``, as (q,) int64 —
    :func:`raster_measures`' deficit in one batched pass (empty masks: 0)."""
    cs = dg.cell_sample
    occ = cs >= 0
    occ[occ] = masks.any(axis=0)[cs[occ]]  # cells of any of the masks
    if not occ.any() or len(masks) == 0:
        return np.zeros(len(masks), dtype=np.int64)
    box = tuple(occupied_box(occ))  # empty rows and columns add nothing to a deficit (it is shift-free)
    cs, occ = cs[box], occ[box]
    cells = masks[:, np.maximum(cs, 0)] & occ  # (q, H, ...)
    return strict_deficit_batch(cells)[0].astype(np.int64)


def mask_cells(dg: DirectionGrid, mask: np.ndarray) -> np.ndarray | None:
    """Cells of raster ``dg`` whose sample is in ``mask`` : (n,) bool, cropped to their bounding box in
    the base-plane axes (rows kept); None when there are none."""
    cs = dg.cell_sample
    inside = cs >= 0
    inside[inside] = mask[cs[inside]]
    if not inside.any():
        return None
    return inside[tuple([slice(None)] + occupied_box(inside)[1:])]


def occupied_box(a: np.ndarray) -> list[slice]:
    """Per axis, the slice spanning the True cells of ``a`` (which must have one)."""
    sl = []
    for ax in range(a.ndim):
        other = tuple(i for i in range(a.ndim) if i != ax)
        nz = np.flatnonzero(a.any(axis=other))
        sl.append(slice(nz[0], nz[-1] + 1))
    return sl


def gap_filled(inside: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Gap-filled cells (a copy) and lowest row h0 : (q,) of a batch (q, H, ...) — eq. 4's raster grace."""
    inside = inside.copy()
    q, H = inside.shape[:2]
    if H > 2:  # one-cell gaps inside a column are raster noise
        inside[:, 1:-1] |= inside[:, :-2] & inside[:, 2:]
    any_row = inside.reshape(q, H, -1).any(axis=2)  # (q, H)
    h0 = np.where(any_row.any(axis=1), any_row.argmax(axis=1), H)  # lowest occupied row of each part
    return inside, h0


def projection_batch(inside: np.ndarray):
    """Gap-filled cells, lowest row h0 : (q,) and projected region : (q,) of a batch (eq. 4)."""
    inside, h0 = gap_filled(inside)
    q, H = inside.shape[:2]
    flat = inside.reshape(q, H, -1)
    col_any = flat.any(axis=1)  # (q, C)
    # projected region from the base plane (with the one-row grace) to each column's top cell
    bot = flat.argmax(axis=1)
    top = H - 1 - flat[:, ::-1].argmax(axis=1)
    base = np.minimum(bot, h0[:, None] + 1)
    proj = np.where(col_any, top - base + 1, 0).sum(axis=1)
    return inside, h0, proj


def strict_deficit_batch(inside: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The paper's deficit (eq. 4) of a batch of parts: projected region minus the part's cells.

    inside : (q, H, W[, D]) bool (axis 1 = up). Returns deficit : (q,) int and proj : (q,) int.
    """
    filled, _, proj = projection_batch(inside)
    count = filled.reshape(len(filled), -1).sum(axis=1)
    return np.maximum(proj - count, 0), proj


def mask_deficit(grid: BaseGrid, mask: np.ndarray, up: np.ndarray, *, grids=None) -> tuple[float, int, int]:
    """(pym, deficit cells, projected cells) of the samples ``mask`` : (n,) bool along ``up``.

    grids : optional :class:`~slicerplug.geometry.grid.DirectionGrids` cache of rotated rasters.
    """
    return raster_measures(grids(up) if grids is not None else direction_grid(grid, up), mask)


def best_up(grid: BaseGrid, mask: np.ndarray, ups: np.ndarray, *, grids=None) -> tuple[np.ndarray, float, int]:
    """The up-vector of ``ups`` : (q, d) with the highest pyramidality; returns (up, pym, deficit)."""
    best = (ups[0], -1.0, 0)
    for u in ups:
        pym, deficit, _ = mask_deficit(grid, mask, u, grids=grids)
        if pym > best[1]:
            best = (np.asarray(u, float), pym, deficit)
    return best
