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


_STATIC = ("dist", "cruise", "accel", "safe", "jmax2", "labels", "feed", "vaxis", "unit")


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
    """Marlin's per-axis jerk, distinguishing coasting from reversal."""
    up = v_exit > v_entry
    coast_up = (v_entry > 0) | (v_exit < 0)
    coast_dn = (v_entry < 0) | (v_exit > 0)
    return np.where(up, np.where(coast_up, v_exit - v_entry, np.maximum(v_exit, -v_entry)),
                    np.where(coast_dn, v_entry - v_exit, np.maximum(-v_exit, v_entry)))


def block_statics(b: Blocks, carry: _Carry, junction: Junction) -> dict[str, np.ndarray]:
    """Per-block length, cruise speed, acceleration, safe speed and squared max entry speed."""
    d = b.delta_mm
    n = b.n
    with np.errstate(all="ignore"):
        lxyz = np.sqrt(np.einsum("ij,ij->i", d[:, :3], d[:, :3]))
        e_only = lxyz <= 0
        dist = np.where(e_only, np.abs(d[:, 3]), lxyz)
        inv = np.where(dist > 0, 1.0 / dist, 0.0)
        feed = np.maximum(b.feed_mm_s, 1e-3)
        vaxis = feed[:, None] * d * inv[:, None]
        av = np.abs(vaxis)
        ratio = np.where(av > 0, b.max_feed_mm_s / np.where(av > 0, av, 1.0), np.inf)
        factor = np.minimum(1.0, ratio.min(axis=1))
        factor = np.where(np.isfinite(factor) & (factor > 0), factor, 1.0)
        cruise = feed * factor
        vaxis = vaxis * factor[:, None]
        av = av * factor[:, None]
        accel = np.maximum(b.accel_mm_s2, 1e-3)
        udir = np.abs(d) * inv[:, None]
        if junction in (Junction.PRUSA, Junction.CURA):
            for j in range(4):  # PrusaSlicer and Cura: the acceleration becomes the axis limit
                over = accel * udir[:, j] > b.max_accel_mm_s2[:, j]
                accel = np.where(over, b.max_accel_mm_s2[:, j], accel)
        else:
            lim = np.where(udir > 0, b.max_accel_mm_s2 / np.where(udir > 0, udir, 1.0), np.inf)
            accel = np.minimum(accel, lim.min(axis=1))
        accel = np.maximum(accel, 1e-3)
        unit = d[:, :3] * np.where(lxyz > 0, 1.0 / np.where(lxyz > 0, lxyz, 1.0), 0.0)[:, None]

        # previous-block arrays (shifted, with the carry in front)
        def prev(x, c):
            out = np.empty_like(x)
            out[1:] = x[:-1]
            out[0] = c
            return out

        p_feed = prev(feed, carry.feed)
        p_cruise = prev(cruise, carry.cruise)
        p_vaxis = prev(vaxis, carry.vaxis)
        p_unit = prev(unit, carry.unit)
        p_accel = prev(accel, carry.accel)
        p_dist = prev(dist, carry.dist)
        has_prev = np.ones(n, bool)
        has_prev[0] = carry.present

        jerk = b.jerk_mm_s
        if junction in (Junction.PRUSA, Junction.MARLIN_JERK):
            safe = cruise.copy()
            for j in range(4):
                safe = np.where(av[:, j] > jerk[:, j], np.minimum(safe, jerk[:, j]), safe)
            p_safe = prev(safe, carry.safe)
            prev_larger = p_feed > cruise
            ssf = np.where(prev_larger, cruise / np.where(p_feed > 0, p_feed, 1.0),
                           p_feed / np.where(cruise > 0, cruise, 1.0))
            vmax = np.where(prev_larger, cruise, p_feed)
            v_factor = np.ones(n)
            limited = np.zeros(n, bool)
            for j in range(4):
                v_exit = p_vaxis[:, j] * np.where(prev_larger, ssf, 1.0)
                v_entry = vaxis[:, j]
                v_exit = np.where(limited, v_exit * v_factor, v_exit)
                v_entry = np.where(limited, v_entry * v_factor, v_entry)
                jv = _jerk_value(v_exit, v_entry)
                over = jv > jerk[:, j]
                v_factor = np.where(over, v_factor * jerk[:, j] / np.where(over, jv, 1.0), v_factor)
                limited |= over
            vmax = np.where(limited, vmax * v_factor, vmax)
            thr = vmax * 0.99
            vmax = np.where((p_safe > thr) & (safe > thr), safe, vmax)
            vmax = np.where(has_prev & (p_feed > 1e-4), vmax, safe)
            jmax2 = vmax * vmax
        elif junction is Junction.CURA:
            half_xy = jerk[:, 0] / 2
            vj = half_xy.copy()
            vj = np.where(av[:, 2] > jerk[:, 2] / 2, np.minimum(vj, jerk[:, 2] / 2), vj)
            vj = np.where(av[:, 3] > jerk[:, 3] / 2, np.minimum(vj, jerk[:, 3] / 2), vj)
            safe = np.minimum(vj, cruise)
            dxy = np.hypot(vaxis[:, 0] - p_vaxis[:, 0], vaxis[:, 1] - p_vaxis[:, 1])
            fac = np.ones(n)
            fac = np.where(dxy > jerk[:, 0], jerk[:, 0] / np.where(dxy > 0, dxy, 1.0), fac)
            for j in (2, 3):
                dz = np.abs(vaxis[:, j] - p_vaxis[:, j])
                fac = np.where(dz > jerk[:, j], np.minimum(fac, jerk[:, j] / np.where(dz > 0, dz, 1.0)), fac)
            vmax = np.minimum(p_cruise, cruise * fac)
            vmax = np.where(has_prev & (p_cruise > 1e-4), vmax, safe)
            jmax2 = vmax * vmax
        else:
            cos_t = -np.einsum("ij,ij->i", unit, p_unit)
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
            v2 = np.where(has_prev & (lxyz > 0) & (np.einsum("ij,ij->i", p_unit, p_unit) > 0), v2, 0.0)
            safe = np.zeros(n)
            jmax2 = v2
        jmax2 = np.where(np.isfinite(jmax2), jmax2, 0.0)
    return {"dist": dist, "cruise": cruise, "accel": accel, "safe": safe, "jmax2": jmax2,
            "labels": b.labels, "feed": feed, "vaxis": vaxis, "unit": unit}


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
    """
    with np.errstate(all="ignore"):
        v0 = np.minimum(v0, cruise)
        v1 = np.minimum(v1, cruise)
        acc_d = np.maximum(0.0, (cruise ** 2 - v0 ** 2) / (2 * accel))
        dec_d = np.maximum(0.0, (cruise ** 2 - v1 ** 2) / (2 * accel))
        cruise_d = dist - acc_d - dec_d
        short = cruise_d < 0
        acc_s = np.clip((2 * accel * dist - v0 ** 2 + v1 ** 2) / (4 * accel), 0.0, dist)
        acc_d = np.where(short, acc_s, acc_d)
        cruise_d = np.where(short, 0.0, cruise_d)
        vpeak = np.where(short, np.sqrt(np.maximum(v0 ** 2 + 2 * accel * acc_d, 0.0)), cruise)
        dec_d = np.maximum(dist - acc_d - cruise_d, 0.0)
        t_acc = (np.sqrt(np.maximum(v0 ** 2 + 2 * accel * acc_d, 0.0)) - v0) / accel
        t_cru = np.where(vpeak > 0, cruise_d / np.where(vpeak > 0, vpeak, 1.0), 0.0)
        v_end = np.sqrt(np.maximum(vpeak ** 2 - 2 * accel * dec_d, 0.0))
        t_dec = (vpeak - v_end) / accel
        t = t_acc + t_cru + t_dec
    return np.where(np.isfinite(t), t, 0.0)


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
            c = self._carry
            c.feed, c.cruise, c.safe = float(st["feed"][-1]), float(st["cruise"][-1]), float(st["safe"][-1])
            c.accel, c.dist = float(st["accel"][-1]), float(st["dist"][-1])
            c.vaxis, c.unit, c.present = st["vaxis"][-1].copy(), st["unit"][-1].copy(), True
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
