"""Slope-aware pyramidality: a deficit that counts only the support an FDM slicer would print.

The paper's pyramidality (eq. 3–4) counts every empty cell under a part, so a 45° chamfer on the
underside is as bad as a flat overhang of the same volume. An FDM printer bridges neither, but it
prints a slope that steps out by at most ``reach`` layer widths per layer without support (the paper's
own future work, §6). On the rotated raster of an up-vector (axis 0 = up, one row
per layer) a cell in row ``h`` overhangs when no cell of row ``h - 1`` lies within ``reach`` cells of
it horizontally; the support it needs is the empty column below it down to the next material or to
the base plane. The slope deficit is the number of those support cells, and

    pym_slope(P, u) = 1 - slope_deficit(P, u) / |projected region of P along u|

with the same projected region as eq. (4), so ``pym_slope >= pym``. The two raster artefacts that
eq. (4) forgives (a column starting one row above the base, one-cell gaps inside a column) are
forgiven here too.
"""
from __future__ import annotations

import math

import numpy as np

from ..geometry.grid import DirectionGrid
from .pyramidality import gap_filled, mask_cells, occupied_box, projection_batch

__all__ = ["candidate_slope_pym", "reach_cells", "slope_deficit_batch", "slope_measures"]


def reach_cells(threshold_deg: float) -> float:
    """Horizontal step per layer (in cells) of the shallowest printable slope.

    threshold_deg : surfaces at least this steep from the horizontal print without support
    (PrusaSlicer's ``support_material_threshold``); one layer is one cell, so a slope at angle
    ``a`` steps ``1 / tan(a)`` cells per layer.
    """
    if not 0.0 < threshold_deg < 90.0:
        raise ValueError(f"slope threshold must be in (0, 90) degrees, got {threshold_deg}")
    return 1.0 / math.tan(math.radians(threshold_deg))


SWEEP_MIN_CELLS = 4096  # cells per row (all parts of a batch) from which the row-by-row sweep is faster


def _offsets(ndim_base: int, reach: float) -> list[tuple[int, ...]]:
    """Integer offsets within ``reach`` (Euclidean) in the base plane, the origin excluded."""
    r = int(math.floor(reach + 1e-9))
    rng = range(-r, r + 1)
    if ndim_base == 1:
        return [(i,) for i in rng if i != 0 and abs(i) <= reach + 1e-9]
    return [(i, j) for i in rng for j in rng if (i or j) and math.hypot(i, j) <= reach + 1e-9]


def _shift_or(a: np.ndarray, offsets) -> np.ndarray:
    """a | a shifted by every offset over the trailing axes (no wrap-around). a : (..., H, W[, D])."""
    out = a.copy()
    nb = len(offsets[0]) if offsets else 0
    for off in offsets:
        dst = [slice(None)] * (a.ndim - nb)
        src = [slice(None)] * (a.ndim - nb)
        for o in off:
            dst.append(slice(o, None) if o > 0 else slice(None, o if o < 0 else None))
            src.append(slice(None, -o) if o > 0 else slice(-o, None))
        out[tuple(dst)] |= a[tuple(src)]
    return out


def slope_deficit_batch(inside: np.ndarray, reach: float, *, projected: bool = True
                        ) -> tuple[np.ndarray, np.ndarray | None]:
    """Slope deficit and projected region of a batch of parts on one rotated raster.

    inside : (q, H, W[, D]) bool — cells of each part (axis 1 = up, row 0 at the bottom)
    projected : also the projected region (two arg-max passes over the batch); callers that need the
        support only (part costs, cut scans) pass False and get None for it
    Returns deficit : (q,) int support cells and proj : (q,) int projected-region cells (eq. 4) or None.
    """
    if projected:
        inside, h0, proj = projection_batch(inside)
    else:
        (inside, h0), proj = gap_filled(inside), None
    q, H = inside.shape[:2]
    if H < 2:
        return np.zeros(q, dtype=np.int64), proj
    # overhang: a cell with no cell of the row below within reach (rows h0, h0 + 1 stand on the bed);
    # its support runs down its column to the next material or to the base row h0; like eq. 4's
    # projected region it stops one row above h0, so pym_slope >= pym. The top-down sweep
    #     carry[r] = (carry[r + 1] | over[r + 1]) & ~inside[r]
    # unrolls (over is a subset of inside) to: an empty cell is support iff the first cell of material
    # above it in its column is an overhang; small batches compute that for all rows at once
    # (_support_closed_form), large ones sweep row by row (the same cells; the faster one by size).
    offsets = _offsets(inside.ndim - 2, reach)
    rows = np.arange(H).reshape((1, H) + (1,) * (inside.ndim - 2))  # broadcast against (q, H, ...)
    h0b = h0.reshape((q, 1) + (1,) * (inside.ndim - 2))
    over = np.zeros_like(inside)
    over[:, 1:] = inside[:, 1:] & ~_shift_or(inside[:, :-1], offsets)
    over &= rows > h0b + 1
    if q * inside[0, 0].size <= SWEEP_MIN_CELLS:  # small rows: whole-volume passes beat a Python loop
        return _support_closed_form(inside, over, rows, h0b), proj
    deficit = np.zeros(q, dtype=np.int64)
    carry = np.zeros_like(inside[:, 0])
    for h in range(H - 1, 0, -1):  # top-down sweep, one row at a time (large rows: cache-friendly)
        carry = (carry | over[:, h]) & ~inside[:, h - 1]
        carry[h - 1 <= h0] = False  # the base row: forgiven as in eq. 4 (one-row base grace)
        deficit += carry.reshape(q, -1).sum(axis=1)
    return deficit, proj


def _support_closed_form(inside: np.ndarray, over: np.ndarray, rows: np.ndarray, h0b: np.ndarray) -> np.ndarray:
    """:func:`slope_deficit_batch`'s sweep for all rows at once: an empty cell is support iff the first
    cell of material above it in its column is an overhang. inside, over : (q, H, ...) bool; rows, h0b :
    the row index and each part's base row, shaped to broadcast against them."""
    q, H = inside.shape[:2]
    # key of a material cell: 2 (H - row) + over, so the largest key at or above a cell is the lowest
    # material above it, and its last bit says whether that one overhangs
    dt = np.int16 if 2 * H + 1 < 32767 else np.int32
    key = np.where(inside, (2 * (H - rows) + over).astype(dt), dt(0))
    key = np.maximum.accumulate(key[:, ::-1], axis=1)[:, ::-1]
    carry = np.zeros_like(inside)
    carry[:, :-1] = (key[:, 1:] & 1).astype(bool)  # the first material strictly above overhangs
    carry &= ~inside & (rows > h0b)  # the base row forgiven
    return carry.reshape(q, -1).sum(axis=1).astype(np.int64)


def slope_measures(dg: DirectionGrid, mask: np.ndarray, reach: float) -> tuple[float, int, int]:
    """(pym_slope, slope deficit cells, projected cells) of the samples ``mask`` : (n,) bool."""
    inside = mask_cells(dg, mask)
    if inside is None:
        return 0.0, 0, 0
    d, p = slope_deficit_batch(inside[None], reach)
    d, p = int(d[0]), int(p[0])
    return 1.0 - d / max(p, 1), d, p


def candidate_slope_pym(dgrids: list[DirectionGrid], block_of_sample: np.ndarray, members: np.ndarray,
                        pym_all: np.ndarray, *, reach: float, top: int = 2, floor: float = 0.6,
                        ceiling: float = 0.95, chunk_cells: int = 4_000_000) -> tuple[np.ndarray, np.ndarray]:
    """Slope-aware pyramidality of candidate parts along their most promising up-vectors.

    members : (p, B) bool blocks of each candidate; pym_all : (p, 2m) strict pym (NaN: not a
    candidate up-vector; column 2j is ``+u_j`` of ``dgrids[j]``, 2j+1 is ``-u_j``).
    Only candidates with ``floor <= strict pym < ceiling`` are evaluated (above ``ceiling`` a part
    passes the first threshold y* anyway), each along its ``top`` best strict up-vectors (a part that
    is far from pyramidal along every up-vector does not become printable by a slope).
    Returns pym_slope : (p, 2m) (NaN where not evaluated) and deficit : (p, 2m) int (-1 there).
    """
    p, B = members.shape
    filled = np.where(np.isnan(pym_all), -np.inf, pym_all)
    best = filled.max(axis=1)
    todo = np.flatnonzero((best >= floor) & (best < ceiling))
    out_pym = np.full(pym_all.shape, np.nan)
    out_def = np.full(pym_all.shape, -1, dtype=np.int64)
    if len(todo) == 0:
        return out_pym, out_def
    order = np.argsort(-filled[todo], axis=1)[:, :top]
    cand = np.repeat(todo, order.shape[1])
    col = order.ravel()
    keep = np.isfinite(filled[cand, col]) & (filled[cand, col] >= floor)
    cand, col = cand[keep], col[keep]
    lut = np.zeros((p, B + 1), dtype=bool)
    lut[:, :B] = members
    for j, dg in enumerate(dgrids):
        sel = (col // 2) == j
        if not sel.any():
            continue
        cs = dg.cell_sample
        boc = np.where(cs >= 0, block_of_sample[np.maximum(cs, 0)], B)
        boc = boc[tuple(occupied_box(cs >= 0))]
        step = max(1, chunk_cells // boc.size)
        for sign in (0, 1):
            rows = np.flatnonzero(sel & (col % 2 == sign))
            grid_j = boc if sign == 0 else boc[::-1]
            for s in range(0, len(rows), step):
                r = rows[s:s + step]
                inside = lut[cand[r]][:, grid_j]
                d, pr = slope_deficit_batch(inside, reach)
                out_def[cand[r], col[r]] = d
                out_pym[cand[r], col[r]] = 1.0 - d / np.maximum(pr, 1)
    return out_pym, out_def
