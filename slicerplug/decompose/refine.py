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
from .pyramidality import masks_deficit


def tune_interfaces(grid: BaseGrid, labels: np.ndarray, planes: list[Interface], ups: np.ndarray, *,
                    reach: float, span: float = 3.0, step: float = 0.5,
                    grids=None) -> tuple[np.ndarray, list[Interface]]:
    """Slide each plane along its normal by up to ``span`` pitches (``step`` pitch apart).

    labels : (n,) int part of each sample; ups : (L, d) up-vector of each part.
    Returns the new labels and the planes with their tuned offsets.
    """
    dgs = {i: (grids(ups[i]) if grids is not None else direction_grid(grid, ups[i])) for i in range(len(ups))}
    x = grid.samples
    out = []
    for p in planes:
        a, b = p.a, p.b
        tree = cKDTree(p.points)
        dist, _ = tree.query(x, k=1)
        zone = ((labels == a) | (labels == b)) & (dist <= reach + span * grid.pitch)
        h = x[zone] @ p.normal
        offsets = p.offset + grid.pitch * np.arange(-span, span + 1e-9, step)
        below = h[None, :] < offsets[:, None]  # (c, z): the zone's samples given to a
        ma = np.repeat((labels == a)[None], len(offsets), axis=0)
        mb = np.repeat((labels == b)[None], len(offsets), axis=0)
        ma[:, zone], mb[:, zone] = below, ~below
        ok = np.flatnonzero(ma.any(axis=1) & mb.any(axis=1))
        if len(ok) == 0:
            out.append(p)
            continue
        cost = masks_deficit(dgs[a], ma[ok]) + masks_deficit(dgs[b], mb[ok])  # both parts' eq.-4 deficit
        i = ok[np.lexsort((np.abs(offsets[ok] - p.offset), cost))[0]]  # least deficit, then the least move
        labels = labels.copy()
        labels[zone] = np.where(below[i], a, b)
        out.append(Interface(a=a, b=b, normal=p.normal, offset=float(offsets[i]), points=p.points))
    return labels, out
