"""Logical positions from sparse words: each axis's value after every motion row of a chunk.

Absolute axes keep the last value given (a forward fill); relative axes add up their words (a
running sum). ``G92`` sets the position without moving, ``G28`` homes the axes it names (all of
X, Y, Z when it names none) to 0. With those resets the running sum restarts at the set value:

    p_i = v_r + sum_{r < j <= i} d_j     for the last reset row r <= i   (p_i = start + sum d_j before any)

All arrays are (4, n): rows X, Y, Z, E over the chunk's n motion rows, in file order.
"""
from __future__ import annotations

import numpy as np


def ffill(values: np.ndarray, mask: np.ndarray, start: float) -> np.ndarray:
    """``values`` where ``mask``, else the last masked value before (``start`` before the first).

    values : (n,) float; mask : (n,) bool. Returns (n,) float.
    """
    n = values.shape[0]
    holes = np.flatnonzero(~mask)
    if holes.size * 3 < n:  # mostly given (X, Y, E words): fill the holes from the row before each run
        out = values.copy()
        if holes.size:
            run = np.ones(holes.size, bool)
            np.not_equal(holes[1:], holes[:-1] + 1, out=run[1:])
            src = holes.compress(run)  # the first hole of each run ...
            src -= 1  # ... is filled from the row before it (-1: from start)
            src = src.take(np.cumsum(run) - 1)
            fill = out.take(np.maximum(src, 0))
            if src[0] < 0:
                fill[src < 0] = start
            out[holes] = fill
        return out
    if holes.size * 3 > 2 * n:  # mostly absent (Z words): each given value repeated up to the next
        given = np.flatnonzero(mask)
        vals = np.empty(given.size + 1)
        vals[0] = start
        vals[1:] = values.take(given)
        counts = np.empty(given.size + 1, np.int64)
        counts[0] = given[0] if given.size else n
        if given.size:
            np.subtract(given[1:], given[:-1], out=counts[1:-1])
            counts[-1] = n - given[-1]
        return np.repeat(vals, counts)
    padded = np.empty(n + 1)
    padded[0] = start
    padded[1:] = values
    idx = np.arange(1, n + 1) * mask
    np.maximum.accumulate(idx, out=idx)
    return padded.take(idx)


def _running_sum_with_resets(d: np.ndarray, reset_rows: np.ndarray, reset_vals: np.ndarray, start: float):
    """``start + cumsum(d)``, restarting at ``reset_vals[k]`` on row ``reset_rows[k]`` (sorted, few)."""
    c = np.cumsum(d)
    if reset_rows.size == 0:
        return c + start
    offsets = np.empty(reset_rows.size + 1)
    offsets[0] = start
    offsets[1:] = reset_vals - c[reset_rows]
    bounds = np.empty(reset_rows.size + 2, np.int64)
    bounds[0], bounds[-1] = 0, d.size
    bounds[1:-1] = reset_rows
    return c + np.repeat(offsets, np.diff(bounds))


def rebuild_positions(values: np.ndarray, is92: np.ndarray, is28: np.ndarray, *, rel_xyz, rel_e,
                      start: np.ndarray, none_given: np.ndarray | None, axes=range(4)):
    """Positions and displacements of the motion rows of a chunk.

    values : (4, n) float — X, Y, Z, E words (NaN where absent), already in mm.
    is92, is28 : (n,) bool — the ``G92`` and ``G28`` rows.
    rel_xyz, rel_e : bool, or (n,) bool when a G90/G91/M82/M83 switches inside the chunk.
    start : (4,) float — the position before the first row.
    none_given : (n,) bool — rows that name no axis (needed when a G92 or G28 is present).
    axes : the axes to rebuild (the others stay 0).
    Returns ``(pos (4, n), delta (4, n))``; a G92 row has no displacement.
    """
    n = values.shape[1]
    pos = np.zeros((4, n))
    delta = np.zeros((4, n))
    any92, any28 = bool(is92.any()), bool(is28.any())
    r92 = np.flatnonzero(is92)
    r28 = np.flatnonzero(is28)
    scalar_modes = np.ndim(rel_xyz) == 0 and np.ndim(rel_e) == 0
    for k in axes:
        val = values[k]
        given = ~np.isnan(val)
        rel = rel_e if k == 3 else rel_xyz
        s0 = float(start[k])
        if scalar_modes:
            # rows that set this axis: G28 homes it to 0 (X Y Z only), G92 sets the value given (0 bare)
            home = r28[given[r28] | none_given[r28]] if any28 and k < 3 else r28[:0]
            set92 = r92[given[r92] | none_given[r92]] if any92 else r92
            if not rel:  # absolute: the last value given
                if home.size or any92:
                    bare = set92[~given[set92]]
                    if home.size or bare.size:
                        val, given = val.copy(), given.copy()
                        val[home] = 0.0
                        val[bare] = 0.0
                        given[home] = True
                        given[bare] = True
                p = ffill(val, given, s0)
            else:  # relative: a running sum that G92 and G28 restart
                d = val.copy()
                d[~given] = 0.0
                d[r92] = 0.0
                d[r28] = 0.0
                rows = np.concatenate((home, set92))
                rvals = np.concatenate((np.zeros(home.size), np.where(given[set92], val[set92], 0.0)))
                if home.size and set92.size:
                    order = np.argsort(rows, kind="stable")
                    rows, rvals = rows[order], rvals[order]
                p = _running_sum_with_resets(d, rows, rvals, s0)
        else:
            p = _general(val, given, rel, is92, is28, none_given, s0, e_axis=k == 3)
        pos[k] = p
        dd = delta[k]
        dd[0] = p[0] - s0
        np.subtract(p[1:], p[:-1], out=dd[1:])
        if any92:
            dd[r92] = 0.0
    return pos, delta


def _general(val, given, rel, is92, is28, none_given, start, *, e_axis):
    """Any mix of modes, homing and resets: the running sum restarts wherever a value is set."""
    ismove = ~is92
    if e_axis or not is28.any():
        home = np.zeros(val.shape[0], bool)
    else:
        home = is28 & (given | none_given)
        val = np.where(home, 0.0, val)
        given = given | home
    reset = (given & ~rel) | home
    if none_given is not None:
        reset = reset | (is92 & (given | none_given))
    rval = np.where(given, val, 0.0)
    d = np.where(given & rel & ismove & ~is28, rval, 0.0)
    rows = np.flatnonzero(reset)
    c = np.cumsum(d)
    if rows.size == 0:
        return c + start
    offsets = np.empty(rows.size + 1)
    offsets[0] = start
    offsets[1:] = rval[rows] - c[rows]
    bounds = np.concatenate([[0], rows, [d.size]])
    return c + np.repeat(offsets, np.diff(bounds))
