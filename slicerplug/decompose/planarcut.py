"""The best single planar cuts: a strong simple alternative to a pyramidal decomposition (issue 5).

Not part of the paper. An axis-normal plane splits the shape in two; the half above the plane prints
standing on its cut face (up = +normal), the half below upside down on its cut face (up = -normal).
Planes are tried along every axis of the input frame at ``heights`` fractions of the extent, on the
boundaries between sample rows (so the cut is exact on the voxel grid), and scored by the summed
slope-aware deficit (:mod:`.slope`) of the two halves: the support an FDM slicer would print. The
best few, on distinct planes, are returned best first; the cost model then ranks them with the
covers (:mod:`slicerplug.ranking`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..grid import BaseGrid
from .slope import occupied_box, slope_deficit_batch


@dataclass(frozen=True)
class PlanarCut:
    """``normal . x = offset`` splits samples into below (part 0, up -normal) and above (part 1, up +normal)."""

    axis: int
    normal: np.ndarray  # (d,)
    offset: float
    above: np.ndarray  # (n,) bool
    deficit: int  # slope-aware support cells of both halves


def best_planar_cuts(grid: BaseGrid, *, reach: float, top: int = 2, grids=None,
                     heights: np.ndarray | None = None, min_fraction: float = 0.02) -> list[PlanarCut]:
    """The ``top`` axis-normal cuts with the least slope-aware deficit, best first.

    reach : printable slope step per layer in cells (:func:`.slope.reach_cells`)
    heights : fractions of the extent to cut at (default 10 %..90 % in 17 steps)
    min_fraction : halves smaller than this share of the samples are not a cut
    grids : optional :class:`~slicerplug.grid.DirectionGrids` cache
    """
    if top < 0:
        raise ValueError(f"top must be >= 0, got {top}")
    if reach <= 0:
        raise ValueError(f"reach must be > 0, got {reach}")
    heights = np.linspace(0.1, 0.9, 17) if heights is None else np.asarray(heights, float)
    if top == 0:
        return []
    return _best_impl(grid, reach, top, grids, heights, min_fraction)


def _best_impl(grid, reach, top, grids, heights, min_fraction) -> list[PlanarCut]:
    from ..grid import direction_grid

    x = grid.samples
    p = grid.pitch
    found: list[PlanarCut] = []
    for axis in range(grid.dim):
        n = np.eye(grid.dim)[axis]
        lo, hi = float(x[:, axis].min()), float(x[:, axis].max())
        # plane offsets on the boundaries between sample rows (sample centres are a pitch apart)
        base = x[0, axis]
        offs = np.unique(base + p * (np.round((lo + heights * (hi - lo) - base) / p - 0.5) + 0.5))
        above = x[:, axis][None, :] > offs[:, None]  # (c, n)
        share = above.mean(axis=1)
        ok = (share >= min_fraction) & (share <= 1.0 - min_fraction)
        offs, above = offs[ok], above[ok]
        if len(offs) == 0:
            continue
        dg = grids(n) if grids is not None else direction_grid(grid, n)
        cs = dg.cell_sample
        box = tuple(occupied_box(cs >= 0))
        cs = cs[box]
        occ = cs >= 0
        idx = np.maximum(cs, 0)
        up_half = above[:, idx] & occ  # (c, H, ...) rows along +n
        dn_half = (~above)[:, idx] & occ
        d_up, _ = slope_deficit_batch(up_half, reach)
        d_dn, _ = slope_deficit_batch(dn_half[:, ::-1], reach)  # printed upside down: rows along -n
        for off, ab, d in zip(offs, above, d_up + d_dn):
            found.append(PlanarCut(axis=axis, normal=n, offset=float(off), above=ab, deficit=int(d)))
    found.sort(key=lambda c: (c.deficit, c.axis, c.offset))
    out: list[PlanarCut] = []
    for c in found:  # distinct planes: not the same axis within two pitches of a kept one
        if all(c.axis != o.axis or abs(c.offset - o.offset) > 2.0 * p for o in out):
            out.append(c)
        if len(out) == top:
            break
    return out
