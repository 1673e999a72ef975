"""Accumulators of the G-code evaluator (filament and time per feature bucket and per layer) and
the forward fill of marker values (feature type) by line."""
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
        """Add filament ``extr`` (n,) mm of rows with feature ids ``feat`` and layer indices ``layer``
        (n,) int, non-decreasing) at heights ``z`` (n,) mm."""
        nf = N_BUCKETS
        self.fil += np.bincount(feat, weights=extr, minlength=nf)[:nf]
        if layer.size:
            lo, hi = int(layer[0]), int(layer[-1]) + 1
            self._grow(hi)
            rel = layer - lo
            extr = extr * (feat != CUSTOM)  # like the totals, layers leave purges out
            self.layer_fil[lo:hi] += np.bincount(rel, weights=extr, minlength=hi - lo)
            sup = (feat == SUPPORT_IDS[0]) | (feat == SUPPORT_IDS[1])
            if sup.any():
                self.layer_sup[lo:hi] += np.bincount(rel, weights=extr * sup, minlength=hi - lo)
            ex = np.flatnonzero(extr > 0)
            if ex.size:  # the height of each layer's first extrusion
                lz = layer[ex]
                first = np.flatnonzero(np.concatenate(([True], lz[1:] != lz[:-1])))
                lf = lz[first]
                sel = np.isnan(self.layer_z[lf])
                self.layer_z[lf[sel]] = z[ex[first[sel]]]

    def add_time(self, t, labels) -> None:
        """Add block times ``t`` (n,) s with ``labels`` (n, 2) int: feature id, layer index."""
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
        lay = labels[:, 1]
        lo, hi = int(lay.min()), int(lay.max()) + 1
        self._grow(hi)
        self.layer_time[lo:hi] += np.bincount(lay - lo, weights=t, minlength=hi - lo)


def markers_before(marker_lines: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """``np.searchsorted(marker_lines, rows, side="right")`` for sorted ``rows`` (n,): how many
    markers are at or before each row, by one search per marker (markers are few) and a repeat."""
    if marker_lines.size == 0:
        return np.zeros(rows.size, np.int64)
    bounds = np.empty(marker_lines.size + 2, np.int64)
    bounds[0], bounds[-1] = 0, rows.size
    bounds[1:-1] = np.searchsorted(rows, marker_lines, side="left")  # first row at or after each marker
    return np.repeat(np.arange(marker_lines.size + 1), np.diff(bounds))


def line_ffill(n_lines: int, marker_lines: np.ndarray, marker_vals: np.ndarray, start, rows: np.ndarray):
    """Value in force at each of ``rows`` (sorted line indices) given markers at ``marker_lines``."""
    if marker_lines.size == 0:
        return np.full(rows.size, start, dtype=np.asarray(marker_vals).dtype if marker_vals.size else None)
    vals = np.empty(marker_vals.size + 1, np.result_type(marker_vals, np.asarray(start)))
    vals[0] = start
    vals[1:] = marker_vals
    return vals[markers_before(marker_lines, rows)]
