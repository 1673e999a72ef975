"""G2/G3 arcs (I/J centre offsets or R radius) as chains of short chords, like Marlin's
``plan_arc`` (1 mm segments), vectorised over all arcs of a chunk."""
from __future__ import annotations

import numpy as np

MM_PER_SEGMENT = 1.0
MAX_SEGMENTS = 2000


def arc_geometry(start_xy, end_xy, ij, r, clockwise):
    """Centre offset, radius and signed sweep of arcs.

    start_xy, end_xy : (k, 2) float; ij : (k, 2) float (NaN where absent); r : (k,) float (NaN where
    absent); clockwise : (k,) bool. Returns ``(offset (k, 2), radius (k,), sweep_rad (k,))``; a
    radius of 0 marks an arc that cannot be drawn (it is then a straight move).
    """
    with np.errstate(all="ignore"):
        off = np.where(np.isnan(ij), 0.0, ij)
        use_r = np.isnan(ij).all(axis=1) & ~np.isnan(r)
        d = end_xy - start_xy
        chord = np.hypot(d[:, 0], d[:, 1])
        rr = np.where(np.isnan(r), 0.0, r)
        h = np.sqrt(np.maximum(rr * rr - (chord * 0.5) ** 2, 0.0))
        e = np.where(clockwise ^ (rr < 0), -1.0, 1.0)
        inv = np.where(chord > 0, 1.0 / np.where(chord > 0, chord, 1.0), 0.0)
        sx, sy = -d[:, 1] * inv, d[:, 0] * inv
        mid = (start_xy + end_xy) * 0.5
        roff = np.stack([e * h * sx + mid[:, 0] - start_xy[:, 0], e * h * sy + mid[:, 1] - start_xy[:, 1]], axis=1)
        off = np.where(use_r[:, None], roff, off)
        rp, rq = -off[:, 0], -off[:, 1]  # centre -> start
        center = start_xy + off
        rt = end_xy - center
        radius = np.hypot(rp, rq)
        ang = np.arctan2(rp * rt[:, 1] - rq * rt[:, 0], rp * rt[:, 0] + rq * rt[:, 1])
        ang = np.where(ang < 0, ang + 2 * np.pi, ang)
        ang = np.where(clockwise, ang - 2 * np.pi, ang)
        full = (chord == 0) & (radius > 0)
        ang = np.where(full, np.where(clockwise, -2 * np.pi, 2 * np.pi), ang)
        # an arc whose end is not on its circle (within 5 %) is not drawable
        bad = ~np.isfinite(ang) | (radius <= 0) | (np.abs(np.hypot(rt[:, 0], rt[:, 1]) - radius) > 0.05 * radius + 0.01)
        bad |= use_r & (chord <= 0)
        radius = np.where(bad, 0.0, radius)
        ang = np.where(bad, 0.0, ang)
    return off, radius, ang


def expand_arcs(delta, start_xy, ij, r, clockwise, is_arc):
    """Split arc moves into chords.

    delta : (n, 4) float — X Y Z E displacement of each move; start_xy : (n, 2) float;
    ij : (n, 2), r : (n,), clockwise : (n,) bool, is_arc : (n,) bool.
    Returns ``(delta2 (m, 4), src (m,) int)``: the chords and, for each, the index of its move
    (Z and E are spread evenly over the chords of a move; non-arc moves are kept as they are).
    """
    n = delta.shape[0]
    arcs = np.flatnonzero(is_arc)
    if arcs.size == 0:
        return delta, np.arange(n)
    s = start_xy[arcs]
    e = s + delta[arcs, :2]
    off, radius, sweep = arc_geometry(s, e, ij[arcs], r[arcs], clockwise[arcs])
    length = np.abs(sweep) * radius
    nseg = np.clip(np.ceil(length / MM_PER_SEGMENT), 1, MAX_SEGMENTS).astype(np.int64)
    nseg = np.where(radius > 0, nseg, 1)
    counts = np.ones(n, np.int64)
    counts[arcs] = nseg
    src = np.repeat(np.arange(n), counts)
    out = delta[src].copy()
    # chord k of arc a goes from angle t0 + k*sweep/n to t0 + (k+1)*sweep/n
    seg_arc = np.repeat(np.arange(arcs.size), nseg)
    first = np.cumsum(counts) - counts
    k = np.arange(src.size) - first[src]
    sel = is_arc[src]
    a = seg_arc
    center = s + off
    t0 = np.arctan2(-off[:, 1], -off[:, 0])
    kk = k[sel]
    step = sweep[a] / nseg[a]
    ang0 = t0[a] + kk * step
    ang1 = ang0 + step
    p0 = center[a] + radius[a, None] * np.stack([np.cos(ang0), np.sin(ang0)], axis=1)
    p1 = center[a] + radius[a, None] * np.stack([np.cos(ang1), np.sin(ang1)], axis=1)
    last = kk == nseg[a] - 1
    p1 = np.where(last[:, None], e[a], p1)
    p0 = np.where((kk == 0)[:, None], s[a], p0)
    straight = radius[a] <= 0
    dxy = np.where(straight[:, None], delta[arcs][a, :2], p1 - p0)
    out[sel, 0:2] = dxy
    out[sel, 2:4] = delta[arcs][a, 2:4] / nseg[a, None]
    return out, src
