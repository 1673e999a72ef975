"""Per-layer operations on layer rasters (L, ny, nx) bool: in-plane dilation, connected components by
row runs, counts and outline lengths. Shared by the support model (:mod:`costmodel.mesh.support`) and the
model-material model (:mod:`costmodel.mesh.material`); no slicer semantics here.
"""
from __future__ import annotations

import numpy as np

__all__ = ["boundary_length_mm", "dilate_layers", "islands_per_layer", "layer_counts", "plane_components",
           "run_components", "run_of", "run_outlines"]


def _disk_rectangles(radius_px: float) -> tuple[tuple[int, int], ...]:
    """Half-sizes ``(ry, rx)`` (pixels) of the three rectangles whose union approximates a disk of
    ``radius_px`` (radius_px >= 2): a wide, a tall and a square one inscribed in it."""
    r = int(np.floor(radius_px))
    s = int(np.floor(radius_px / np.sqrt(2.0)))
    w = int(np.floor(np.sqrt(max(radius_px * radius_px - r * r, 0.0))))
    return (w, r), (r, w), (s, s)


_BLOCK_VOXELS = 1 << 20  # voxels per flat work buffer of :func:`dilate_layers` (~8 buffers stay in cache)


def _window_ors(src: np.ndarray, halves, stride: int, outs, scratch) -> None:
    """Window ORs of a flat bool array by doubling shifted ORs, one chain shared by all windows.

    For each ``k`` of ``halves`` (ascending ints) and its ``out`` of ``outs``:
    ``out[i] = any(src[i + t * stride], -k <= t <= k)``, exact where ``i - k * stride >= 0`` and
    ``i + k * stride < n`` or ``src`` is zero from there on (the caller's zero margins); ``out[:k * stride]``
    is set False. src, every out and the two ``scratch`` arrays : (n,) bool, distinct.
    """
    n = len(src)
    cur = src  # cur[i] = any(src[i + t * stride], 0 <= t < span), zero past the end
    span = 1
    flip = 0
    for k, out in zip(halves, outs):
        length = 2 * k + 1
        while 2 * span <= length:
            nxt = scratch[flip]
            flip ^= 1
            sh = span * stride
            np.logical_or(cur[:n - sh], cur[sh:], out=nxt[:n - sh])
            nxt[n - sh:] = cur[n - sh:]
            cur = nxt
            span *= 2
        lo = k * stride  # out[i] = cur[i - lo] | cur[i - lo + second], second <= lo
        second = (length - span) * stride
        out[:lo] = False
        np.logical_or(cur[:n - lo], cur[second:second + n - lo], out=out[lo:])


def dilate_layers(mask: np.ndarray, radius_px: float, *, square: bool = False) -> np.ndarray:
    """Grow every layer of ``mask`` (L, ny, nx) by ~a disk of ``radius_px`` (in-plane only), or with
    ``square`` by the square of half-width ``floor(radius_px)`` (at least 1).

    The disk is approximated by the union of three rectangles (a wide, a tall and a square one
    inscribed in it, :func:`_disk_rectangles`; radius under 2: the 4-neighbour cross), each a separable
    pair of window ORs (the running maximum of a bool mask, pixels beyond the edges empty). The ORs are
    doubling shifted ORs (:func:`_window_ors`, O(voxels log r)) on groups of layers laid out flat in
    cache-sized buffers with zero margins: ``r`` empty columns after each row, ``r`` empty rows after each
    layer and an empty layer in front, so an x shift is a flat shift by 1 and a y shift one by the row
    pitch. Returns (L, ny, nx) bool.
    """
    if radius_px < 0.5:
        return mask.copy()
    r = max(int(np.floor(radius_px)), 1)
    n_layers, ny, nx = mask.shape
    out = np.empty_like(mask)
    if out.size == 0:
        return out
    if square:
        rects = ((r, r),)
    else:
        rects = ((0, 1), (1, 0)) if r == 1 else _disk_rectangles(radius_px)  # r <= 1: the 4-neighbour cross
    pitch = nx + r  # row pitch of the flat layout
    rows = ny + r  # rows per layer block
    block = rows * pitch
    group = max(1, min(n_layers, _BLOCK_VOXELS // block))
    n_max = (group + 1) * block
    pad = np.zeros(n_max, dtype=bool)  # margins stay zero: only the data window is ever written
    scratch = (np.empty(n_max, dtype=bool), np.empty(n_max, dtype=bool))
    x_halves = sorted({rx for _, rx in rects if rx})
    x_win = {k: np.empty(n_max, dtype=bool) for k in x_halves}
    y_win = np.empty(n_max, dtype=bool)
    acc = np.empty(n_max, dtype=bool)
    for k0 in range(0, n_layers, group):
        g = min(group, n_layers - k0)
        n = (g + 1) * block
        src = pad[:n]
        src.reshape(g + 1, rows, pitch)[1:, :ny, :nx] = mask[k0:k0 + g]
        x = {0: src}
        _window_ors(src, x_halves, 1, [x_win[k][:n] for k in x_halves], [a[:n] for a in scratch])
        x.update({k: x_win[k][:n] for k in x_halves})
        a = acc[:n]
        for i, (ry, rx) in enumerate(rects):
            t = x[rx]
            if ry:
                _window_ors(t, [ry], pitch, [y_win[:n]], [b[:n] for b in scratch])
                t = y_win[:n]
            if i == 0:
                a[:] = t
            else:
                np.logical_or(a, t, out=a)
        out[k0:k0 + g] = a.reshape(g + 1, rows, pitch)[1:, :ny, :nx]
    return out


def _plane_runs(mask: np.ndarray):
    """Row runs of ``mask`` (L, ny, nx) bool: ``(start, end)``, each (R,) int64, the flat indices of the
    first and last voxel of every maximal run of True along x, in C order. From the flat changes, split
    where a run would wrap from one row's end into the next row's start."""
    n_layers, ny, nx = mask.shape
    flat = mask.reshape(-1)
    change = np.flatnonzero(flat[1:] != flat[:-1])  # between change and change + 1
    rising = flat[change + 1]
    row_start = np.arange(nx, flat.size, nx)  # rows after the first
    wrap = row_start[flat[row_start] & flat[row_start - 1]]  # a run continues across a row end
    start = np.concatenate([change[rising] + 1, wrap, [0] if flat[0] else []]).astype(np.int64)
    end = np.concatenate([change[~rising], wrap - 1, [flat.size - 1] if flat[-1] else []]).astype(np.int64)
    start.sort()
    end.sort()
    return start, end


def plane_components(mask: np.ndarray, *, diagonal: bool):
    """Connected components of each layer of ``mask`` (L, ny, nx) bool, in-plane only (4-neighbour, or
    8-neighbour with ``diagonal``; the components of ``ndimage.label`` with that 2D structure), found on
    the row runs (:func:`run_components`).

    Returns ``(start, length, layer, label, n)``: per run (R,) int64 its first voxel's flat index, its
    length (voxels) and layer, its component (R,) int32 in ``0 .. n - 1``; ``n`` the number of components.
    """
    n_layers, ny, nx = mask.shape
    start, end = _plane_runs(mask) if mask.size else (np.zeros(0, np.int64), np.zeros(0, np.int64))
    label, n = run_components(start, end, ny, nx, diagonal=diagonal)
    return start, end - start + 1, start // max(ny * nx, 1), label, n


def _run_rows(start: np.ndarray, end: np.ndarray, nx: int):
    """Row index (layer * ny + y), first and last column of each run; and the sort keys ``row * key + x``
    of its last and first voxel (runs are in C order, so both keys increase)."""
    row = start // nx
    x0 = start - row * nx
    x1 = end - row * nx
    key = nx + 2
    return row, x0, x1, row * key + x1, row * key + x0


def _row_neighbours(rows, drow: int, ny: int, nx: int, d: int = 0):
    """For each run, the range ``[lo, hi)`` of the runs of row ``row + drow`` (same layer) that overlap it,
    or (``d = 1``) touch it at a corner; a contiguous range since runs are sorted. rows : :func:`_run_rows`."""
    row, x0, x1, end_key, start_key = rows
    key = nx + 2
    lo = np.searchsorted(end_key, (row + drow) * key + x0 - d, side="left")
    hi = np.searchsorted(start_key, (row + drow) * key + x1 + d, side="right")
    y = row % ny
    same_layer = (y != ny - 1) if drow > 0 else (y != 0)
    return lo, np.where(same_layer, np.maximum(hi, lo), lo)


def _pairs(lo: np.ndarray, hi: np.ndarray):
    """The pairs ``(i, j)`` with ``lo[i] <= j < hi[i]``, as two (P,) int64 arrays."""
    cnt = hi - lo
    i = np.repeat(np.arange(len(lo)), cnt)
    j = np.repeat(lo - np.cumsum(cnt) + cnt, cnt) + np.arange(int(cnt.sum()))
    return i, j


def run_components(start: np.ndarray, end: np.ndarray, ny: int, nx: int, *, diagonal: bool):
    """Components of row runs (``start``, ``end`` : (R,) int64 flat indices of the first and last voxel,
    increasing, in a (L, ny, nx) raster): runs in neighbouring rows of a layer that overlap (``diagonal``:
    or touch at a corner) are joined, with scipy csgraph. Returns ``(label (R,) int32, n)``."""
    if len(start) == 0:
        return np.zeros(0, dtype=np.int32), 0
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    i, j = _pairs(*_row_neighbours(_run_rows(start, end, nx), 1, ny, nx, 1 if diagonal else 0))
    graph = coo_matrix((np.ones(len(i), dtype=np.int8), (i, j)), shape=(len(start),) * 2).tocsr()
    n, label = connected_components(graph, directed=False)
    return label, int(n)


def run_outlines(start: np.ndarray, end: np.ndarray, ny: int, nx: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per row run (``start``, ``end`` : (R,) int64 flat indices of its first and last pixel, increasing, in a
    (L, ny, nx) raster): its pixel edges facing outside the runs (the raster's border is outside) and its
    boundary pixels (a 4-neighbour outside). A run has its two end edges; along y, each of its pixels not
    covered by a run of the row above (below) has a top (bottom) edge; its end pixels are boundary pixels,
    and so is an inner pixel unless covered both above and below. Runs of one row are disjoint, so coverage
    is a sum of interval overlaps. Returns ``(edges, rim, overlap_next)``, each (R,) int64 (the last: the
    longest overlap with a run of the next row)."""
    rows = _run_rows(start, end, nx)
    _row, x0, x1, _, _ = rows
    length = x1 - x0 + 1
    nxt_lo, nxt_hi = _row_neighbours(rows, 1, ny, nx)
    prv_lo, prv_hi = _row_neighbours(rows, -1, ny, nx)

    def overlap(a0, a1, b0, b1):
        return np.maximum(np.minimum(a1, b1) - np.maximum(a0, b0) + 1, 0)

    covered = np.zeros(len(start), dtype=np.int64)
    overlap_next = np.zeros(len(start), dtype=np.int64)
    for lo, hi, nxt in ((nxt_lo, nxt_hi, True), (prv_lo, prv_hi, False)):
        i, j = _pairs(lo, hi)
        ov = overlap(x0[i], x1[i], x0[j], x1[j])
        np.add.at(covered, i, ov)
        if nxt:
            np.maximum.at(overlap_next, i, ov)
    edges = 2 + 2 * length - covered
    # inner pixels covered above and below: overlaps of (above x below) run pairs within x0 + 1 .. x1 - 1
    na, nb = prv_hi - prv_lo, nxt_hi - nxt_lo
    combos = na * nb
    i = np.repeat(np.arange(len(start)), combos)
    k = np.arange(int(combos.sum())) - np.repeat(np.cumsum(combos) - combos, combos)
    a = prv_lo[i] + k // np.maximum(nb[i], 1)
    b = nxt_lo[i] + k % np.maximum(nb[i], 1)
    inner = np.zeros(len(start), dtype=np.int64)
    lo = np.maximum(np.maximum(x0[a], x0[b]), x0[i] + 1)
    hi = np.minimum(np.minimum(x1[a], x1[b]), x1[i] - 1)
    np.add.at(inner, i, np.maximum(hi - lo + 1, 0))
    return edges, length - inner, overlap_next


def run_of(start: np.ndarray, pixels: np.ndarray) -> np.ndarray:
    """The run holding each of ``pixels`` (P,) int64 flat indices (pixels of the runs): (P,) int64."""
    return np.searchsorted(start, pixels, side="right") - 1


def layer_counts(mask: np.ndarray) -> np.ndarray:
    """True voxels of each layer of ``mask`` (L, ny, nx) bool: (L,) int64, ``mask.sum(axis=(1, 2))``
    (a count per layer is several times faster than numpy's axis reduction)."""
    return np.array([np.count_nonzero(layer) for layer in mask], dtype=np.int64).reshape(len(mask))


def islands_per_layer(mask: np.ndarray, *, diagonal: bool) -> np.ndarray:
    """In-plane connected components of each layer of ``mask`` (L, ny, nx) bool (:func:`plane_components`).
    Returns (L,) float64 counts."""
    _start, _length, layer, label, n = plane_components(mask, diagonal=diagonal)
    layer_of = np.zeros(n, dtype=np.int64)
    layer_of[label] = layer
    return np.bincount(layer_of, minlength=mask.shape[0]).astype(np.float64)




def boundary_length_mm(mask: np.ndarray, pixel_mm: float) -> np.ndarray:
    """Outline length of each layer of ``mask`` (L, ny, nx): the mean of the pixel-edge count (exact on
    axis-parallel outlines, +41% on diagonals) and the boundary-pixel count (-29% on diagonals)."""
    edges = (np.count_nonzero(mask[:, 1:, :] != mask[:, :-1, :], axis=(1, 2))
             + np.count_nonzero(mask[:, :, 1:] != mask[:, :, :-1], axis=(1, 2)))
    inner = mask.copy()
    inner[:, 1:, :] &= mask[:, :-1, :]
    inner[:, :-1, :] &= mask[:, 1:, :]
    inner[:, :, 1:] &= mask[:, :, :-1]
    inner[:, :, :-1] &= mask[:, :, 1:]
    rim = np.count_nonzero(mask & ~inner, axis=(1, 2))
    return 0.5 * (edges + rim) * pixel_mm
