"""Which alternatives are worth costing: the part-count / support Pareto front.

The exact cover returns one cover per part count (§4.4), the slope-aware covers and the planar cuts
add more; costing each with the cost model (:mod:`slicerplug.result.ranking`) means cutting and slicing every
part. An alternative with more parts *and* at least as much support as one with fewer parts loses
under every cost criterion, so only the Pareto front in (part count, support) is kept. Support is
read off the voxels: the slope-aware deficit (:mod:`.slope`) of each part along its up-vector.
"""
from __future__ import annotations

import numpy as np

from ..geometry.grid import direction_grid
from .slope import reach_cells, slope_measures


def support_cells(decomp, solution, *, slope_deg: float | None = None) -> int:
    """Slope-aware deficit (support voxels) of ``solution``'s parts along their up-vectors.

    slope_deg : printable slope from the horizontal (default: the run's, else 45°).
    """
    return parts_support_cells(decomp.grid, decomp.grids, solution,
                               reach_cells(slope_deg or decomp.slope_deg or 45.0))


def parts_support_cells(grid, grids, solution, reach: float) -> int:
    """:func:`support_cells` on the pieces of a run: ``grids`` the rotated-raster cache (or None),
    ``reach`` in cells (:func:`.slope.reach_cells`)."""
    total = 0
    for part in solution.parts:
        dg = grids(part.up) if grids is not None else direction_grid(grid, part.up)
        total += slope_measures(dg, part.mask, reach)[1]
    return int(total)


def _per_direction_first(cuts: list[int], sols, promising) -> list[int]:
    """``cuts`` (indices into ``sols``, best first) reordered: the best ``promising`` cut of each plane
    direction (the normal of its first interface, up to sign), then the others, each group in the given
    order. promising : (len(sols),) bool."""
    firsts: dict[tuple, int] = {}
    for i in (i for i in cuts if promising[i]):
        planes = sols[i].planes
        n = np.asarray(planes[0].normal, dtype=float) if planes else np.zeros(1)
        n = n * (1.0 if n[np.argmax(np.abs(n))] >= 0 else -1.0)
        firsts.setdefault(tuple(np.round(n, 3)), i)
    head = [i for i in cuts if i in firsts.values()]
    return head + [i for i in cuts if i not in head]


def pareto_alternatives(decomp, *, max_covers: int = 3, max_cuts: int = 3, slope_deg: float | None = None) -> list:
    """The alternatives of ``decomp`` worth costing, in their input order.

    - the one-part whole (the cost reference), always;
    - the covers on the (part count, support) Pareto front, at most ``max_covers``, fewest parts first,
      one front each for the paper's covers, the slope-aware covers and the BSP covers (the voxel
      support is only a proxy of the real cost, so one kind must not push another out);
    - the ``max_cuts`` planar cuts with the least support, the best of each plane direction with less
      support than the whole first, judged apart from the covers: a cut is an
      exact plane on the voxels and its parts are exactly what gets printed, whereas a cover's exported
      parts can differ from its voxels where a ragged label boundary is cut by one plane, so the voxel
      support of a cover is the less reliable figure and must not push a cut out;
    - the pairs of cuts (three sides, exact planes like the cuts) with less support than every kept cut and
      the whole, at most ``max_cuts``, least support first.
    """
    if max_covers < 0 or max_cuts < 0:
        raise ValueError(f"max_covers and max_cuts must be >= 0, got {max_covers}, {max_cuts}")
    sols = decomp.alternatives
    sup = np.array([support_cells(decomp, s, slope_deg=slope_deg) for s in sols])
    order = sorted(range(len(sols)), key=lambda i: (sols[i].part_count, sup[i], i))
    whole = [i for i in order if sols[i].part_count == 1][:1]
    cuts = [i for i in order if sols[i].source == "planar_cut" and i not in whole]
    # another direction first where it needs less support than the whole
    cuts = _per_direction_first(sorted(cuts, key=lambda i: (sup[i], i)), sols,
                                sup < (sup[whole[0]] if whole else np.inf))[:max_cuts]
    beat = min([sup[i] for i in cuts + whole] or [np.inf])
    pairs = sorted((i for i in order if sols[i].source == "cut_pair" and sup[i] < beat), key=lambda i: (sup[i], i))
    cuts += pairs[:max_cuts]
    covers = []
    for source in ("cover", "slope_cover", "bsp_cover"):  # a front each: no kind may hide another
        best, n = (sup[whole[0]] if whole else np.inf), 0
        for i in order:
            if sols[i].source == source and i not in whole and sup[i] < best and n < max_covers:
                covers.append(i)
                best, n = sup[i], n + 1
    return [sols[i] for i in sorted(whole + cuts + covers)]
