"""Print-time estimate: a firmware-like trapezoid planner with look-ahead, vectorised with numpy.

Every move is a block with a length, a nominal (cruise) speed, an acceleration and a maximum entry
speed at its junction with the previous block. The junction speed comes from one of four models
(:class:`Junction`):

- ``prusa`` — Marlin's classic jerk exactly as PrusaSlicer's ``GCodeProcessor`` implements it
  (per-axis jerk with the coasting/reversal rule, the 0.99 "not coasting" threshold, its quirk of
  replacing the acceleration by an axis maximum). This is what its "estimated printing time" uses.
- ``marlin_jerk`` — the same jerk rule, with the physical acceleration limit per axis.
- ``junction_deviation`` — Marlin 2's junction deviation (``profile.junction_deviation_mm``).
- ``klipper`` — Klipper's square_corner_velocity (junction deviation derived from it, plus the
  centripetal limit of both moves).
- ``cura`` — CuraEngine's ``TimeEstimateCalculator`` (xy jerk as a vector difference, halved jerk
  as the "safe" start speed, minimum planner speed 0.05 mm/s).

Look-ahead: Marlin's reverse pass ``v_i^2 = min(J_i^2, v_{i+1}^2 + 2 a_i d_i)`` and forward pass
``v_i^2 = min(v_i^2, v_{i-1}^2 + 2 a_{i-1} d_{i-1})`` are min-plus recurrences; with the prefix sum
``P_i = sum_{j<i} 2 a_j d_j`` they become ``min_{k>=i}(J_k^2 + P_k) - P_i`` and
``min_{k<=i}(w_k - P_k) + P_i`` — one ``np.minimum.accumulate`` each. Blocks are planned in
batches; the last ``keep_blocks`` of a batch wait for the next one (firmware-like finite look-ahead
at batch ends, unlimited inside a batch), so memory is bounded and streaming works.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..options import Choice


class Junction(Choice):
    PRUSA = "prusa"
    MARLIN_JERK = "marlin_jerk"
    JUNCTION_DEVIATION = "junction_deviation"
    KLIPPER = "klipper"
    CURA = "cura"


@dataclass
class Blocks:
    """A batch of ``n`` moves for the planner.

    delta_mm : (n, 4) float — X, Y, Z, E displacement.
    feed_mm_s : (n,) float — requested feedrate (after min-feedrate rules), > 0.
    accel_mm_s2 : (n,) float — acceleration setting for the move (print, travel or retract).
    max_feed_mm_s, max_accel_mm_s2, jerk_mm_s : (n, 4) float — machine limits per axis.
    corner : (n,) float — junction deviation (mm) or square corner velocity (mm/s), by model.
    labels : (n, k) int — caller's labels (feature, layer …) carried to the output.
    """

    delta_mm: np.ndarray
    feed_mm_s: np.ndarray
    accel_mm_s2: np.ndarray
    max_feed_mm_s: np.ndarray
    max_accel_mm_s2: np.ndarray
    jerk_mm_s: np.ndarray
    corner: np.ndarray
    labels: np.ndarray

    @property
    def n(self) -> int:
        return int(self.feed_mm_s.shape[0])


_STATIC = ("dist", "cruise", "accel", "safe", "jmax2", "labels")
_BIG = 1e300  # stands for "no limit" in the branch-free blends below (finite, so 0 * _BIG == 0)


@dataclass
class _Carry:
    """The last block seen, for the junction with the next batch."""

    feed: float = 0.0
    cruise: float = 0.0
    safe: float = 0.0
    accel: float = 0.0
    dist: float = 0.0
    vaxis: np.ndarray = field(default_factory=lambda: np.zeros(4))
    unit: np.ndarray = field(default_factory=lambda: np.zeros(3))
    present: bool = False


def _jerk_value(v_exit: np.ndarray, v_entry: np.ndarray) -> np.ndarray:
    """Marlin's per-axis jerk: ``|v_exit - v_entry|`` while the axis coasts on in one direction,
    ``max(|v_exit|, |v_entry|)`` when it reverses. Both in one expression: for equal signs the
    difference is the smaller of the two, for opposite signs the larger magnitude is."""
    return np.minimum(np.abs(v_exit - v_entry), np.maximum(np.abs(v_exit), np.abs(v_entry)))


def _column(a: np.ndarray, j: int):
    """Column ``j`` of an (n, k) limit array: a float when it is one value broadcast over the rows."""
    c = a[:, j]
    if c.shape[0] and c.strides[0] == 0:
        return float(c[0])
    return c


def _blend(mask: np.ndarray, a, b):
    """``np.where(mask, a, b)`` for finite ``a``, ``b`` without branches (exact: ``x * 1 + y * 0``)."""
    m = mask.astype(np.float64)
    return a * m + b * (1.0 - m)


def _shifted(x: np.ndarray, first) -> np.ndarray:
    """``x`` moved one row down, ``first`` in front: the previous block's value for each block."""
    out = np.empty_like(x)
    out[1:] = x[:-1]
    out[0] = first
    return out


def block_statics(b: Blocks, carry: _Carry, junction: Junction) -> dict[str, np.ndarray]:
    """Per-block length, cruise speed, acceleration, safe speed and squared max entry speed.

    All (n,) float: ``dist`` (XYZ length, or |E| for an E-only move), ``cruise`` (the feedrate scaled
    down so no axis exceeds its limit), ``accel``, ``safe`` (the jerk-limited speed from and to rest),
    ``jmax2`` (squared junction speed with the previous block). Work is done column by column on
    contiguous (n,) arrays, with ``np.minimum``/``np.maximum`` and arithmetic blends instead of
    ``np.where`` on data-dependent masks (branch-free, several times faster).
    """
    d = b.delta_mm
    n = b.n
    cols = [np.ascontiguousarray(d[:, j]) for j in range(4)]
    with np.errstate(all="ignore"):
        lxyz = np.sqrt(cols[0] * cols[0] + cols[1] * cols[1] + cols[2] * cols[2])
        e_only = lxyz <= 0
        dist = lxyz.copy()
        if e_only.any():
            dist[e_only] = np.abs(cols[3][e_only])
        inv = 1.0 / dist
        inv[~(dist > 0)] = 0.0
        feed = np.maximum(b.feed_mm_s, 1e-3)
        fi = feed * inv
        ad = [np.abs(c) for c in cols]
        factor = np.ones(n)
        for j in range(4):  # no axis above its feedrate limit (an idle axis, 0/0, is ignored by fmin)
            np.fmin(factor, _column(b.max_feed_mm_s, j) / (ad[j] * fi), out=factor)
        factor[~(factor > 0) | ~np.isfinite(factor)] = 1.0
        cruise = feed * factor
        g = fi * factor  # axis speed per mm of axis displacement
        vaxis = [c * g for c in cols]
        av = [a * g for a in ad]
        accel = np.maximum(b.accel_mm_s2, 1e-3)
        udir = [a * inv for a in ad]
        if junction in (Junction.PRUSA, Junction.CURA):
            for j in range(4):  # PrusaSlicer and Cura: the acceleration becomes the axis limit
                lim = _column(b.max_accel_mm_s2, j)
                over = accel * udir[j] > lim
                if over.any():
                    accel[over] = lim if np.ndim(lim) == 0 else lim[over]
        else:
            for j in range(4):
                np.fmin(accel, _column(b.max_accel_mm_s2, j) / udir[j], out=accel)
        accel = np.maximum(accel, 1e-3)
        has_prev = np.ones(n, bool)
        has_prev[0] = carry.present  # (the first block of a file has no junction)
        p_vaxis = [_shifted(vaxis[j], carry.vaxis[j]) for j in range(4)]
        jerk = [_column(b.jerk_mm_s, j) for j in range(4)]
        unit = None
        if junction in (Junction.PRUSA, Junction.MARLIN_JERK):
            safe = cruise.copy()
            for j in range(4):  # safe = min(safe, jerk_j) on the axes moving faster than their jerk
                np.minimum(safe, np.maximum(jerk[j], (av[j] <= jerk[j]) * _BIG), out=safe)
            p_feed = _shifted(feed, carry.feed)
            p_safe = _shifted(safe, carry.safe)
            # a faster previous block (p_feed > cruise): its exit speeds scale by cruise / p_feed and the
            # junction starts from cruise; else from p_feed
            vmax = np.minimum(p_feed, cruise)
            scale = np.minimum(1.0, cruise / np.maximum(p_feed, 1e-300))
            v_factor = np.ones(n)
            for j in range(4):
                v_exit = p_vaxis[j] * scale * v_factor
                jv = _jerk_value(v_exit, vaxis[j] * v_factor)
                np.multiply(v_factor, np.fmin(1.0, jerk[j] / jv), out=v_factor)
            vmax = vmax * v_factor
            thr = vmax * 0.99
            vmax = _blend((p_safe > thr) & (safe > thr), safe, vmax)
            first = ~(p_feed > 1e-4)
            first[0] |= not carry.present
            if first.any():
                vmax[first] = safe[first]
            jmax2 = vmax * vmax
        elif junction is Junction.CURA:
            vj = np.full(n, 1.0) * (jerk[0] / 2)
            for j in (2, 3):
                np.minimum(vj, np.maximum(jerk[j] / 2, (av[j] <= jerk[j] / 2) * _BIG), out=vj)
            safe = np.minimum(vj, cruise)
            dxy = np.hypot(vaxis[0] - p_vaxis[0], vaxis[1] - p_vaxis[1])
            fac = np.fmin(1.0, jerk[0] / dxy)
            for j in (2, 3):
                np.fmin(fac, jerk[j] / np.abs(vaxis[j] - p_vaxis[j]), out=fac)
            p_cruise = _shifted(cruise, carry.cruise)
            vmax = np.minimum(p_cruise, cruise * fac)
            first = ~(p_cruise > 1e-4)
            first[0] |= not carry.present
            if first.any():
                vmax[first] = safe[first]
            jmax2 = vmax * vmax
        else:
            unit = [c * np.where(lxyz > 0, 1.0 / np.where(lxyz > 0, lxyz, 1.0), 0.0) for c in cols[:3]]
            p_unit = [_shifted(unit[j], carry.unit[j]) for j in range(3)]
            p_accel = _shifted(accel, carry.accel)
            p_dist = _shifted(dist, carry.dist)
            p_cruise = _shifted(cruise, carry.cruise)
            cos_t = -(unit[0] * p_unit[0] + unit[1] * p_unit[1] + unit[2] * p_unit[2])
            cos_t = np.clip(cos_t, -1.0, 1.0)
            sin_d2 = np.sqrt(np.maximum(0.5 * (1.0 - cos_t), 0.0))
            if junction is Junction.KLIPPER:
                scv = b.corner
                jd = scv * scv * (np.sqrt(2.0) - 1.0) / accel
                r = sin_d2 / np.maximum(1.0 - sin_d2, 1e-12)
                v2 = np.minimum(r * jd * accel, r * jd * p_accel)
                tan_d2 = sin_d2 / np.sqrt(np.maximum(0.5 * (1.0 + cos_t), 1e-12))
                v2 = np.minimum(v2, np.minimum(0.5 * dist * tan_d2 * accel, 0.5 * p_dist * tan_d2 * p_accel))
            else:
                jd = b.corner
                r = sin_d2 / np.maximum(1.0 - sin_d2, 1e-12)
                v2 = accel * jd * r
            v2 = np.where(cos_t > 0.999999, 0.0, v2)
            v2 = np.minimum(v2, np.minimum(cruise, p_cruise) ** 2)
            p_len2 = p_unit[0] * p_unit[0] + p_unit[1] * p_unit[1] + p_unit[2] * p_unit[2]
            v2 = np.where(has_prev & (lxyz > 0) & (p_len2 > 0), v2, 0.0)
            safe = np.zeros(n)
            jmax2 = v2
        jmax2[~np.isfinite(jmax2)] = 0.0
    if n:
        carry.feed, carry.cruise, carry.safe = float(feed[-1]), float(cruise[-1]), float(safe[-1])
        carry.accel, carry.dist, carry.present = float(accel[-1]), float(dist[-1]), True
        carry.vaxis = np.array([v[-1] for v in vaxis])
        if unit is None:
            ln = float(lxyz[-1])
            carry.unit = np.array([c[-1] / ln if ln > 0 else 0.0 for c in cols[:3]])
        else:
            carry.unit = np.array([u[-1] for u in unit])
    return {"dist": dist, "cruise": cruise, "accel": accel, "safe": safe, "jmax2": jmax2, "labels": b.labels}


def _passes(dist, accel, jmax2, first_cap2, last_exit2):
    """Entry speeds squared after the reverse and forward passes (see the module docstring)."""
    c = 2.0 * accel * dist
    n = dist.size
    P = np.zeros(n + 1)
    np.cumsum(c, out=P[1:])
    j = jmax2.copy()
    j[0] = min(j[0], first_cap2)
    j[-1] = min(j[-1], last_exit2 + c[-1])
    w = np.minimum.accumulate((j + P[:-1])[::-1])[::-1] - P[:-1]
    u = np.minimum.accumulate(w - P[:-1]) + P[:-1]
    return np.maximum(u, 0.0)


def trapezoid_time(dist, cruise, accel, v0, v1):
    """Time of blocks run as trapezoids (PrusaSlicer/Marlin ``calculate_trapezoid``).

    All arguments (n,) float; v0, v1 entry and exit speeds (mm/s). Returns (n,) seconds.
    Accelerate from ``v0`` over ``acc_d``, cruise over ``cruise_d``, decelerate to ``v1``; a block too
    short to reach ``cruise`` (``cruise_d < 0``) meets at the peak of a triangle, accelerating over
    ``(2 a d - v0^2 + v1^2) / 4a``.
    """
    with np.errstate(all="ignore"):
        v0 = np.minimum(v0, cruise)
        v1 = np.minimum(v1, cruise)
        v0s = v0 * v0
        c2 = cruise * cruise
        two_a = 2.0 * accel
        acc_d = np.maximum(0.0, (c2 - v0s) / two_a)
        dec_d = np.maximum(0.0, (c2 - v1 * v1) / two_a)
        cruise_d = dist - acc_d - dec_d
        if (cruise_d < 0).any():
            # the triangle's acceleration distance is below acc_d exactly when the block is short
            acc_s = np.minimum(np.maximum((two_a * dist - v0s + v1 * v1) / (2.0 * two_a), 0.0), dist)
            np.minimum(acc_d, acc_s, out=acc_d)
            np.maximum(cruise_d, 0.0, out=cruise_d)
        v_acc = np.sqrt(np.maximum(v0s + two_a * acc_d, 0.0))  # the speed reached after accelerating
        vpeak = np.minimum(v_acc, cruise)  # cruise, or the peak of a short block's triangle
        dec_d = np.maximum(dist - acc_d - cruise_d, 0.0)
        v_end = np.sqrt(np.maximum(vpeak * vpeak - two_a * dec_d, 0.0))
        t = (v_acc - v0) / accel + cruise_d / vpeak + (vpeak - v_end) / accel
    t[~np.isfinite(t)] = 0.0
    return t


class Planner:
    """Streaming planner: :meth:`add` batches of :class:`Blocks`, then :meth:`finish`.

    Both return ``(times_s (m,), labels (m, k))`` for the blocks whose time is final.
    """

    def __init__(self, *, junction: Junction | str = Junction.PRUSA, keep_blocks: int = 512,
                 flush_blocks: int = 65536):
        self.junction = Junction.parse(junction, what="junction model")
        self.keep_blocks = int(keep_blocks)
        self.flush_blocks = int(flush_blocks)
        self._carry = _Carry()
        self._pending: dict[str, list[np.ndarray]] = {k: [] for k in _STATIC}
        self._npending = 0
        self._first_cap2 = np.inf  # squared exit speed of the last finalised block (none yet)

    def add(self, blocks: Blocks):
        if blocks.n:
            st = block_statics(blocks, self._carry, self.junction)
            for k in _STATIC:
                self._pending[k].append(st[k])
            self._npending += blocks.n
        if self._npending >= self.flush_blocks:
            return self._flush(final=False)
        return self._empty(blocks.labels.shape[1] if blocks.labels.ndim == 2 else 1)

    def finish(self):
        return self._flush(final=True)

    def _empty(self, k):
        return np.zeros(0), np.zeros((0, k), np.int64)

    def _flush(self, *, final: bool):
        if not self._npending:
            return np.zeros(0), np.zeros((0, 1), np.int64)
        arr = {k: (np.concatenate(v) if len(v) > 1 else v[0]) for k, v in self._pending.items()}
        n = self._npending
        safe_last = float(arr["safe"][-1])
        u = _passes(arr["dist"], arr["accel"], arr["jmax2"], self._first_cap2, safe_last ** 2)
        v0 = np.sqrt(u)
        v1 = np.empty(n)
        v1[:-1] = v0[1:]
        v1[-1] = safe_last
        m = n if final else max(n - self.keep_blocks, 0)
        t = trapezoid_time(arr["dist"][:m], arr["cruise"][:m], arr["accel"][:m], v0[:m], v1[:m])
        labels = arr["labels"][:m]
        if m < n:
            self._first_cap2 = float(u[m])
            for k in _STATIC:
                self._pending[k] = [arr[k][m:]]
            self._npending = n - m
            # the kept blocks restart from their own junction limit next time
        else:
            self._pending = {k: [] for k in _STATIC}
            self._npending = 0
            self._first_cap2 = np.inf
        return t, labels


def plan_time(blocks: Blocks, *, junction: Junction | str = Junction.PRUSA) -> np.ndarray:
    """Seconds for each block of one batch planned as a whole (see :class:`Planner`).

    Returns (n,) float64 in the order of ``blocks``.
    """
    n = blocks.n
    if n == 0:
        return np.zeros(0)
    order = np.arange(n)[:, None]
    b = Blocks(blocks.delta_mm, blocks.feed_mm_s, blocks.accel_mm_s2, blocks.max_feed_mm_s,
               blocks.max_accel_mm_s2, blocks.jerk_mm_s, blocks.corner, order)
    p = Planner(junction=junction, flush_blocks=1 << 62)
    p.add(b)
    t, lab = p.finish()
    out = np.zeros(n)
    out[lab[:, 0]] = t
    return out
