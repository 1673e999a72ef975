"""Which alternatives are worth costing: the part-count / support Pareto front.

The exact cover returns one cover per part count (§4.4), the slope-aware covers and the planar cuts
add more; costing each with the cost model (:mod:`slicerplug.ranking`) means cutting and slicing every
part. An alternative with more parts *and* at least as much support as one with fewer parts loses
under every cost criterion, so only the Pareto front in (part count, support) is kept. Support is
read off the voxels: the slope-aware deficit (:mod:`.slope`) of each part along its up-vector.
"""
from __future__ import annotations

import numpy as np

from ..grid import direction_grid
from .slope import reach_cells, slope_measures


def support_cells(decomp, solution, *, slope_deg: float | None = None) -> int:
    """Slope-aware deficit (support voxels) of ``solution``'s parts along their up-vectors.

    slope_deg : printable slope from the horizontal (default: the run's, else 45°).
    """
    reach = reach_cells(slope_deg or decomp.slope_deg or 45.0)
    grid, grids = decomp.grid, decomp.grids
    total = 0
    for part in solution.parts:
        dg = grids(part.up) if grids is not None else direction_grid(grid, part.up)
        total += slope_measures(dg, part.mask, reach)[1]
    return int(total)


def pareto_alternatives(decomp, *, max_count: int = 6, slope_deg: float | None = None) -> list:
    """``decomp.alternatives`` on the (part count, support) Pareto front, at most ``max_count``.

    Kept in their input order. The one-part whole (the cost reference) and the planar cuts are always
    kept: a cut is an exact plane on the voxels and its parts are exactly what gets printed, whereas a
    cover's exported parts can differ from its voxels where a ragged label boundary is cut by one plane,
    so the voxel support of a cover is the less reliable figure and must not push a cut out.
    """
    if max_count < 1:
        raise ValueError(f"max_count must be >= 1, got {max_count}")
    sols = decomp.alternatives
    sup = np.array([support_cells(decomp, s, slope_deg=slope_deg) for s in sols])
    order = sorted(range(len(sols)), key=lambda i: (sols[i].part_count, sup[i], i))
    keep, best = [], np.inf
    for i in order:
        always = sols[i].part_count == 1 or sols[i].source == "planar_cut"
        if always or sup[i] < best:
            keep.append(i)
            if not always or sols[i].part_count == 1:
                best = min(best, sup[i])
    if len(keep) > max_count:  # fewest parts first, the whole among them
        keep = keep[:max_count]
    return [sols[i] for i in sorted(keep)]
