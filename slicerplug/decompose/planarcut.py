"""The best single planar cuts: a strong simple alternative to a pyramidal decomposition (issue 5).

Not part of the paper's pipeline; its results compete with the covers as alternatives. A plane
``normal . x = offset`` splits the shape in two and each half prints along ``+normal`` or
``-normal``, whichever leaves less deficit (a half above the plane standing on its cut face has up
``+normal``; printed upside down, on its far face, ``-normal``). Two criteria:

- ``strict``: the paper's deficit (eq. 4) of both halves: a cut with two pyramidal halves is an exact
  2-part pyramidal decomposition (§5's 2PD shapes). Scanned over the §4.1 base directions at 9
  heights, then refined around the best cuts at a third of a pitch;
- ``slope``: the slope-aware deficit (:mod:`.slope`), the support an FDM slicer would print, over the
  axis-normal planes of the input frame (the strong simple baseline: whole-model axes
  are what a person would cut along) at 17 heights, refined the same way.

The best few distinct cuts are returned best first; the cost model then ranks them with the covers
(:mod:`slicerplug.result.ranking`).

``within`` restricts a scan to a subset of the samples (one half of an earlier cut): the cut plane then
splits only that subset, and its heights run over the subset's extent. :func:`best_cut_pairs` uses it
for the pairs of cuts (three sides): each half of the best single cuts cut again by its own best plane.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from costmodel.options import Choice

from ..geometry.grid import BaseGrid, DirectionGrid, DirectionGrids, direction_grid
from .pyramidality import occupied_box, strict_deficit_batch
from .partcost import support_cells
from .slope import slope_deficit_batch


class CutCriterion(Choice):
    STRICT = "strict"
    SLOPE = "slope"


@dataclass(frozen=True)
class PlanarCut:
    """``normal . x = offset``: below is part 0 (up ``ups[0]``), above is part 1 (up ``ups[1]``)."""

    normal: np.ndarray  # (d,)
    offset: float
    above: np.ndarray  # (n,) bool
    ups: np.ndarray  # (2, d)
    deficit: int  # cells, by the criterion the cut was found with
    within: np.ndarray | None = None  # (n,) bool: the samples the plane splits (None: all)
    criterion: str = "slope"  # the CutCriterion value it was found with

    @property
    def below(self) -> np.ndarray:
        """(n,) bool: the samples below the plane (of ``within``)."""
        return ~self.above if self.within is None else self.within & ~self.above


def best_planar_cuts(grid: BaseGrid, *, criterion: str = "slope", top: int = 2, reach: float | None = None,
                     normals: np.ndarray | None = None, grids=None, min_fraction: float = 0.02,
                     within: np.ndarray | None = None) -> list[PlanarCut]:
    """The ``top`` cuts with the least deficit by ``criterion``, best first, on distinct planes (a plane of a
    direction already kept lies 2 pitches from it); by the slope criterion the best of each scanned direction
    comes before a second of one direction.

    normals : (q, d) plane normals to scan (default: the axes of the input frame)
    reach : printable slope step per layer in cells (:func:`.slope.reach_cells`); needed for ``slope``
    grids : optional :class:`~slicerplug.geometry.grid.DirectionGrids` cache
    min_fraction : halves smaller than this share of the (``within``) samples are not a cut
    within : (n,) bool — cut only these samples (default: all); ``above`` is then a subset of them
    """
    crit = CutCriterion.parse(criterion, what="cut criterion")
    if top < 0:
        raise ValueError(f"top must be >= 0, got {top}")
    if crit is CutCriterion.SLOPE and (reach is None or reach <= 0):
        raise ValueError(f"the slope criterion needs a reach > 0, got {reach}")
    normals = np.eye(grid.dim) if normals is None else np.asarray(normals, dtype=float)
    if normals.ndim != 2 or normals.shape[1] != grid.dim:
        raise ValueError(f"normals must be (q, {grid.dim}), got {normals.shape}")
    if within is not None:
        within = np.asarray(within, dtype=bool)
        if within.shape != (grid.n,):
            raise ValueError(f"within must be ({grid.n},) bool, got {within.shape}")
        if not within.any():
            return []
    if top == 0 or len(normals) == 0:
        return []
    return _best_impl(grid, crit, top, reach, normals, grids, min_fraction, within)


def _best_impl(grid, crit, top, reach, normals, grids, min_fraction, within) -> list[PlanarCut]:
    x, p = grid.samples, grid.pitch
    sub = slice(None) if within is None else within
    heights = np.linspace(0.1, 0.9, 17 if crit is CutCriterion.SLOPE else 9)
    scored: list[tuple[int, int, float, np.ndarray]] = []  # (deficit, direction, offset, ups)
    dgs = []
    for q, n in enumerate(normals):
        dg = grids(n) if grids is not None else direction_grid(grid, n)
        dgs.append(dg)
        h = x @ dg.up
        lo, hi = float(h[sub].min()), float(h[sub].max())
        scored += [(d, q, off, ups) for d, off, ups in _scan(dg, h, lo + heights * (hi - lo), crit, reach,
                                                             min_fraction, within)]
    scored.sort(key=lambda t: (t[0], t[1], t[2]))
    # refine the best few coarse cuts at a third of a pitch within one coarse step
    refined = []
    seen: set[tuple[int, int]] = set()
    for d, q, off, ups in scored[:2 * top]:
        if (q, int(round(off / p))) in seen:
            continue
        seen.add((q, int(round(off / p))))
        h = x @ dgs[q].up
        step = float(heights[1] - heights[0]) * float(np.ptp(h[sub]))
        fine = off + np.arange(-step, step + 1e-9, p / 3.0)
        refined += [(d2, q, o2, u2) for d2, o2, u2 in _scan(dgs[q], h, fine, crit, reach, min_fraction, within)]
    scored = sorted(scored + refined, key=lambda t: (t[0], t[1], t[2]))
    kept: list[tuple[int, int, float, np.ndarray]] = []
    # slope criterion (the axes, for the cost model): the best cut of each direction first (the deficit only
    # approximates the support, so a second axis is worth more to the cost model than a third height on the
    # first); then distinct planes: another direction, or 2 pitches away. Not for the strict criterion: its
    # directions are the many base directions, neighbours of one another, and its cuts are judged by the
    # deficit itself (a slightly turned copy of the best cut beat the next height of it on a 2PD dumbbell)
    firsts = {}
    for t in scored if crit is CutCriterion.SLOPE else ():
        firsts.setdefault(t[1], t)
    for d, q, off, ups in [*sorted(firsts.values(), key=lambda t: (t[0], t[1], t[2])), *scored]:
        if len(kept) == top:
            break
        if all(q != kq or abs(off - koff) > 2.0 * p for _, kq, koff, _ in kept):
            kept.append((d, q, off, ups))
    kept.sort(key=lambda t: (t[0], t[1], t[2]))
    return [PlanarCut(normal=dgs[q].up, offset=float(off),
                      above=((x @ dgs[q].up) > off) & (True if within is None else within), ups=ups, deficit=int(d),
                      within=within, criterion=crit.value)
            for d, q, off, ups in kept]


def _scan(dg: DirectionGrid, h: np.ndarray, offsets: np.ndarray, crit, reach, min_fraction, within=None):
    """(deficit, offset, ups (2, d)) for the cuts at ``offsets`` along ``dg.up``; h : (n,) sample heights;
    within : (n,) bool or None, the samples cut (the deficit is of their two halves only)."""
    above = h[None, :] > offsets[:, None]  # (c, n)
    if within is not None:
        above &= within
        share = above.sum(axis=1) / max(int(within.sum()), 1)
    else:
        share = above.mean(axis=1)
    ok = (share >= min_fraction) & (share <= 1.0 - min_fraction)
    offsets, above = offsets[ok], above[ok]
    if len(offsets) == 0:
        return []
    cs = dg.cell_sample
    cs = cs[tuple(occupied_box(cs >= 0))]
    occ = cs >= 0
    idx = np.maximum(cs, 0)
    measure = strict_deficit_batch if crit is CutCriterion.STRICT else \
        (lambda a: slope_deficit_batch(a, reach, projected=False))
    best = []
    halves = ((~above if within is None else within & ~above), above)  # below (part 0), above (part 1)
    for half, face_down in zip(halves, (-1.0, 1.0)):
        union = half.any(axis=0)[idx] & occ  # (H, ...) the cells of the half at any of the offsets
        # crop to the batch's cells (empty rows and columns add nothing, deficits are shift-free) and gather
        # inside that box only: the whole raster per offset, gathered and reduced, was a fifth of the
        # helix's scans
        box = tuple(occupied_box(union)) if union.any() else (slice(None),) * union.ndim
        cells = half[:, idx[box]] & occ[box]  # (c, H', ...) rows along +up
        d_up, _ = measure(cells)
        d_dn, _ = measure(cells[:, ::-1])
        # ties: the half stands on its cut face (flat, all on the bed), not on its far side
        sign = np.where(d_up < d_dn, 1.0, np.where(d_dn < d_up, -1.0, face_down))
        best.append((np.minimum(d_up, d_dn), sign))
    total = best[0][0] + best[1][0]
    u = dg.up
    return [(int(total[i]), float(offsets[i]), np.stack([best[0][1][i] * u, best[1][1][i] * u]))
            for i in range(len(offsets))]


@dataclass(frozen=True)
class CutPair:
    """Two planar cuts, three sides: ``first`` splits the samples, ``second`` splits one of its halves.

    labels : (n,) int32 — 0 the half of ``first`` left whole, 1 / 2 below / above ``second``
    ups : (3, d) — part 0 along the axis direction (±) with the least slope deficit, parts 1 and 2 as
        ``second`` found them
    deficit : slope-deficit cells of the three sides along ``ups``

    Each side becomes one part per solid piece (:func:`slicerplug.decompose.solutions.cut_pair_solution`).
    """

    first: PlanarCut
    second: PlanarCut
    labels: np.ndarray
    ups: np.ndarray
    deficit: int


def best_cut_pairs(grid: BaseGrid, first: list[PlanarCut], *, reach: float, top: int = 2, normals=None,
                   grids=None, min_fraction: float = 0.02) -> list[CutPair]:
    """The ``top`` best pairs of cuts (three sides) by the slope criterion, best first: each half of each cut of
    ``first`` cut again by its own best plane over ``normals`` (default: the input frame's axes).

    Not in the paper: the recursive planar cut (Chopper, Luo et al. 2012) at depth two, the step a person
    takes when one cut leaves one half still overhanging. A pair is kept only when its three sides need
    less support (by the proxy) than the first cut's two; halves below ``min_fraction`` of all samples
    are not parts.
    """
    if reach is None or reach <= 0:
        raise ValueError(f"cut pairs need a reach > 0, got {reach}")
    if top < 0:
        raise ValueError(f"top must be >= 0, got {top}")
    normals = np.eye(grid.dim) if normals is None else np.asarray(normals, dtype=float)
    if top == 0 or not first:
        return []
    signed = np.concatenate([normals, -normals])
    grids = grids if grids is not None else DirectionGrids(grid)
    pairs: list[CutPair] = []
    for cut in first:
        # cut ``side`` again; ``keep`` is left whole, on the first cut's face when that is a tie (up ``face_down``)
        for side, keep, face_down in ((cut.below, cut.above, cut.normal), (cut.above, cut.below, -cut.normal)):
            n_side = int(side.sum())
            if n_side < 2 * min_fraction * grid.n:
                continue
            seconds = best_planar_cuts(grid, criterion="slope", top=1, reach=reach, normals=normals, grids=grids,
                                       min_fraction=min_fraction * grid.n / n_side, within=side)
            if not seconds:
                continue
            sec = seconds[0]
            kept = support_cells(grid, keep[None], signed, reach=reach, grids=grids)[0]  # the half left whole
            j = min(range(len(signed)), key=lambda i: (kept[i], float(signed[i] @ face_down) < 0.9999, i))
            total = int(kept[j]) + sec.deficit
            if total >= cut.deficit:
                continue
            labels = np.where(keep, 0, np.where(sec.above, 2, 1)).astype(np.int32)
            pairs.append(CutPair(first=cut, second=sec, labels=labels,
                                 ups=np.stack([signed[j], sec.ups[0], sec.ups[1]]), deficit=total))
    pairs.sort(key=lambda c: c.deficit)
    out: list[CutPair] = []
    for c in pairs:  # distinct partitions only
        if not any(np.array_equal(c.labels, o.labels) for o in out):
            out.append(c)
        if len(out) == top:
            break
    return out
