"""Interface refinement of the final parts: each cut plane slid to where the two parts are most pyramidal.

The paper (§6, "Further limitations") names this as a remedy it left for future work: block boundaries
come from clustering and are rarely exactly where a part's base should be, and a cut one voxel off
leaves a rim that needs support. For every interface plane between parts ``a`` and ``b`` (normal
``n`` from ``a`` to ``b``) we try offsets within a few grid pitches, give the samples of ``a ∪ b`` near
the patch to ``a`` or ``b`` by their side of the plane, and keep the offset with the least combined
deficit (eq. 4) of ``a`` and ``b`` along their up-vectors. Deficits are read off one rotated raster
per part up-vector, so each trial is a few vectorised passes.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from ..geometry.grid import BaseGrid, direction_grid
from .blocks import Interface
from .pyramidality import raster_measures


def tune_interfaces(grid: BaseGrid, labels: np.ndarray, planes: list[Interface], ups: np.ndarray, *,
                    reach: float, span: float = 3.0, step: float = 0.5,
                    grids=None) -> tuple[np.ndarray, list[Interface]]:
    """Slide each plane along its normal by up to ``span`` pitches (``step`` pitch apart).

    labels : (n,) int part of each sample; ups : (L, d) up-vector of each part.
    Returns the new labels and the planes with their tuned offsets.
    """
    labels = labels.copy()
    dgs = {i: (grids(ups[i]) if grids is not None else direction_grid(grid, ups[i])) for i in range(len(ups))}
    x = grid.samples
    out = []
    for p in planes:
        a, b = p.a, p.b
        tree = cKDTree(p.points)
        dist, _ = tree.query(x, k=1)
        zone = ((labels == a) | (labels == b)) & (dist <= reach + span * grid.pitch)
        h = x[zone] @ p.normal
        best = None
        for off in p.offset + grid.pitch * np.arange(-span, span + 1e-9, step):
            trial = labels.copy()
            trial[zone] = np.where(h < off, a, b)
            ma, mb = trial == a, trial == b
            if not ma.any() or not mb.any():
                continue
            cost = raster_measures(dgs[a], ma)[1] + raster_measures(dgs[b], mb)[1]
            if best is None or cost < best[0] - 1e-9 or (cost == best[0] and abs(off - p.offset) < abs(best[1] - p.offset)):
                best = (cost, off, trial)
        if best is not None:
            labels = best[2]
            out.append(Interface(a=a, b=b, normal=p.normal, offset=float(best[1]), points=p.points))
        else:
            out.append(p)
    return labels, out
