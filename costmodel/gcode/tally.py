"""Accumulators of the G-code evaluator (filament and time per feature bucket and per layer) and
the array helpers that rebuild modal values from sparse words: running sums with resets, forward
fills by row and by marker line."""
from __future__ import annotations

import numpy as np

from .features import CUSTOM, N_BUCKETS, SUPPORT_IDS


class Tally:
    """Accumulators: per feature and per layer filament (mm) and time (s)."""

    def __init__(self) -> None:
        nf = N_BUCKETS
        self.fil = np.zeros(nf)
        self.time = np.zeros(nf)
        self.layer_fil = np.zeros(0)
        self.layer_sup = np.zeros(0)
        self.layer_time = np.zeros(0)
        self.layer_z = np.zeros(0)
        self.count_custom_time = True
        self.custom_time = 0.0  # time of custom G-code left out of the totals

    def _grow(self, n: int) -> None:
        if n > self.layer_fil.size:
            m = max(n, 2 * self.layer_fil.size, 64)
            for name in ("layer_fil", "layer_sup", "layer_time"):
                old = getattr(self, name)
                new = np.zeros(m)
                new[: old.size] = old
                setattr(self, name, new)
            z = np.full(m, np.nan)
            z[: self.layer_z.size] = self.layer_z
            self.layer_z = z

    def add_extrusion(self, feat, layer, extr, z) -> None:
        nf = N_BUCKETS
        self.fil += np.bincount(feat, weights=extr, minlength=nf)[:nf]
        if layer.size:
            self._grow(int(layer.max()) + 1)
            m = self.layer_fil.size
            extr = np.where(feat == CUSTOM, 0.0, extr)  # like the totals, layers leave purges out
            self.layer_fil += np.bincount(layer, weights=extr, minlength=m)[:m]
            sup = (feat == SUPPORT_IDS[0]) | (feat == SUPPORT_IDS[1])
            self.layer_sup += np.bincount(layer, weights=np.where(sup, extr, 0.0), minlength=m)[:m]
            ex = extr > 0
            if ex.any():
                lz, zz = layer[ex], z[ex]
                first = np.unique(lz, return_index=True)
                sel = np.isnan(self.layer_z[first[0]])
                self.layer_z[first[0][sel]] = zz[first[1][sel]]

    def add_time(self, t, labels) -> None:
        if t.size == 0:
            return
        if not self.count_custom_time:
            custom = labels[:, 0] == CUSTOM
            self.custom_time += float(t[custom].sum())
            t, labels = t[~custom], labels[~custom]
            if t.size == 0:
                return
        nf = N_BUCKETS
        self.time += np.bincount(labels[:, 0], weights=t, minlength=nf)[:nf]
        self._grow(int(labels[:, 1].max()) + 1)
        m = self.layer_time.size
        self.layer_time += np.bincount(labels[:, 1], weights=t, minlength=m)[:m]


def cumsum_reset(delta, reset_val, is_reset, start):
    """Positions after each row: a running sum of ``delta`` restarting at ``reset_val`` where
    ``is_reset``. All (n,) float; ``start`` is the position before the first row."""
    c = np.cumsum(delta)
    off = np.where(is_reset, reset_val - c, np.nan)
    # forward fill the offset (start offset before any reset)
    idx = np.where(is_reset, np.arange(c.size), 0)
    np.maximum.accumulate(idx, out=idx)
    anyr = np.maximum.accumulate(is_reset)
    offs = np.where(anyr, off[idx], start)
    return c + offs


def ffill(values, mask, start):
    """Forward fill ``values`` where ``mask`` (others take the last masked value, or ``start``)."""
    n = values.shape[0]
    if n == 0:
        return values
    idx = np.where(mask, np.arange(n), -1)
    np.maximum.accumulate(idx, out=idx)
    out = values[np.maximum(idx, 0)]
    return np.where(idx >= 0, out, start)


def line_ffill(n_lines: int, marker_lines: np.ndarray, marker_vals: np.ndarray, start, rows: np.ndarray):
    """Value in force at each of ``rows`` (line indices) given markers at ``marker_lines``."""
    if marker_lines.size == 0:
        return np.full(rows.size, start, dtype=np.asarray(marker_vals).dtype if marker_vals.size else None)
    k = np.searchsorted(marker_lines, rows, side="right") - 1
    return np.where(k >= 0, marker_vals[np.maximum(k, 0)], start)
