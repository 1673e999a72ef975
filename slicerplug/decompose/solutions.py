"""Solutions from covers, cuts and the whole: parts with their up-vectors and scores (§4.4–§4.5).

A cover (a set of candidate parts, §4.4) becomes a :class:`Solution`: samples labelled by part, the
interfaces between parts refined to one plane per patch and slid to the least deficit (§4.2, §4.5,
:mod:`.refine`), slivers merged, and each part printed along the most pyramidal of its candidate
up-vector and its flat cut faces. The best single planar cuts and pairs of cuts (:mod:`.planarcut`,
not in the paper) and the whole model become solutions the same way, so that every alternative carries
the same scores: saving (eq. 5) and pd_score (eq. 6).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..geometry.grid import BaseGrid, direction_grid
from . import blocks as blk
from .pieces import split_components
from .planarcut import CutPair, best_cut_pairs, best_planar_cuts
from .pyramidality import raster_measures
from .refine import tune_interfaces
from .slope import reach_cells, slope_measures


@dataclass
class Part:
    """One part: its samples, print direction and scores (size in input units: area / volume)."""

    index: int
    mask: np.ndarray  # (n,) bool
    up: np.ndarray  # (d,)
    pyramidality: float
    size: float
    waste: float  # deficit area / volume along ``up``


@dataclass
class Solution:
    part_count: int
    parts: list[Part]
    labels: np.ndarray  # (n,) int part index of each sample
    saving: float  # eq. (5)
    pd_score: float  # eq. (6)
    k: int | None
    threshold: float | None
    status: str
    planes: list = field(default_factory=list)  # Interface between parts (one plane per patch)
    # cover (strict, §4.4), overlap_cover, slope_cover (slope-aware), planar_cut, cut_pair, bsp_cover, whole
    source: str = "cover"
    overlap: int = 0  # samples that the chosen (overlapping) candidates covered more than once


def solution(grid, ups, cov, labels, cands, *, k, y, whole_waste, cell_vol, status, grids=None,
              tune=True, reach: float | None = None) -> Solution:
    n = grid.n
    part_of = np.full(n, -1, dtype=np.int32)
    parts: list[Part] = []
    masks = []
    for c in cov.chosen:
        members = np.flatnonzero(cands.members[c])
        masks.append(np.isin(labels, members))
    for i, msk in enumerate(masks):
        if (part_of[msk] >= 0).any():  # overlapping candidates are resolved first (overlap.resolve_overlap)
            raise ValueError("solution() needs disjoint candidate parts")
        part_of[msk] = i
    shared = int(np.isin(labels, np.flatnonzero(cov.shared)).sum()) if cov.shared is not None else 0
    # refine the interfaces between final parts: one plane per patch (§4.2 / §4.5)
    planes = []
    hints = np.array([ups[int(cands.up_index[c])] for c in cov.chosen])
    if len(masks) > 1:
        planes = blk.interfaces(part_of, grid.samples, grid.sample_id, hints=hints)
        refined = blk.refine_by_planes(part_of, grid.samples, planes, reach=3.0 * grid.pitch)
        if np.bincount(refined, minlength=len(masks)).min() > 0:
            part_of = refined  # keep the refinement unless it swallowed a whole part
        planes = blk.interfaces(part_of, grid.samples, grid.sample_id, hints=hints)
        if tune:
            part_of, planes = tune_interfaces(grid, part_of, planes, hints, reach=2.0 * grid.pitch, grids=grids)
        part_of, keep = _merge_small_parts(part_of, grid, min_fraction=0.005)
        if len(keep) < len(hints):  # a sliver part was absorbed: fewer parts, new interfaces
            hints = hints[keep]
            planes = blk.interfaces(part_of, grid.samples, grid.sample_id, hints=hints)
    total_waste = 0.0
    for i in range(len(hints)):
        msk = part_of == i
        options = [hints[i]]
        for p in planes:  # a flat cut face as the base: up = the face's inward normal
            if p.a == i:  # normal points a -> b, so into a is -normal
                options.append(-p.normal)
            if p.b == i:
                options.append(p.normal)
        parts.append(_best_part(grid, i, msk, _unique_dirs(options), cell_vol=cell_vol, grids=grids, reach=reach))
        total_waste += parts[-1].waste / cell_vol
    l = len(parts)
    # one part is the model printed whole: nothing saved, by definition
    saving = 1.0 - total_waste / whole_waste if whole_waste > 0 and l > 1 else 0.0
    return Solution(part_count=l, parts=parts, labels=part_of, saving=float(saving),
                    pd_score=float(saving / l), k=int(k), threshold=y, status=status, planes=planes,
                    source="overlap_cover" if shared else "cover", overlap=shared)


def _best_part(grid, index: int, msk: np.ndarray, options, *, cell_vol, grids, reach) -> Part:
    """The part ``msk`` along the most pyramidal of ``options`` (slope-aware when ``reach`` is set)."""
    best = None
    for u in options:
        dg = grids(u) if grids is not None else direction_grid(grid, u)
        pym, deficit, _ = raster_measures(dg, msk)
        key = pym if reach is None else slope_measures(dg, msk, reach)[0]
        if best is None or key > best[0] + 1e-9:
            best = (key, u, pym, deficit)
    _, u, pym, deficit = best
    return Part(index=index, mask=msk, up=np.asarray(u, float), pyramidality=float(pym),
                size=float(msk.sum() * cell_vol), waste=float(deficit * cell_vol))


def planar_cuts(grid, ups, top: int, reach, grids) -> list:
    """The best single cuts: by the paper's deficit over the base directions (2 of them) and, in 3D
    where the cost model ranks the alternatives, by the slope-aware deficit over the axes (``top``);
    distinct planes only."""
    axes = np.eye(grid.dim)
    strict = best_planar_cuts(grid, criterion="strict", top=min(top, 2), normals=np.concatenate([ups[0::2], axes]),
                              grids=grids)
    slope = [] if grid.dim != 3 else best_planar_cuts(grid, criterion="slope", top=top, reach=reach or reach_cells(45.0),
                                                      normals=axes, grids=grids)
    out = []
    for c in strict + slope:
        if not any(abs(float(c.normal @ o.normal)) > 0.9999 and abs(c.offset - o.offset * float(c.normal @ o.normal))
                   <= grid.pitch for o in out):
            out.append(c)
    return out


def cut_solution(grid, cut, *, whole_waste, cell_vol, grids) -> Solution:
    """A :class:`~.planarcut.PlanarCut` as a solution: below the plane (up ``cut.ups[0]``) and above it
    (``cut.ups[1]``), each side one part per solid piece (:func:`plane_solution`)."""
    return plane_solution(grid, cut.above.astype(np.int32), cut.ups, lambda a, b: cut, whole_waste=whole_waste,
                          cell_vol=cell_vol, grids=grids, source="planar_cut")


def cut_pairs(grid, cuts: list, reach, grids, *, top: int = 2) -> list[CutPair]:
    """The best pairs of cuts (three sides, 3D): each half of the two best slope-criterion cuts of ``cuts``
    (:func:`planar_cuts`) cut again by its own best axis plane (:func:`.planarcut.best_cut_pairs`)."""
    if grid.dim != 3 or top == 0:
        return []
    first = [c for c in cuts if c.criterion == "slope"][:2]
    return best_cut_pairs(grid, first, reach=reach or reach_cells(45.0), top=top, grids=grids)


def cut_pair_solution(grid, pair: CutPair, *, whole_waste, cell_vol, grids) -> Solution:
    """A :class:`~.planarcut.CutPair` as a solution (``source = "cut_pair"``): the half left whole and the
    two sides of the second cut, each one part per solid piece; interfaces on the two exact planes (the
    first between the half left whole and the rest, the second between its sides)."""
    return plane_solution(grid, pair.labels, pair.ups, lambda a, b: pair.second if {a, b} == {1, 2} else pair.first,
                          whole_waste=whole_waste, cell_vol=cell_vol, grids=grids, source="cut_pair")


def plane_solution(grid, sides: np.ndarray, ups: np.ndarray, plane_of, *, whole_waste, cell_vol, grids,
                   source: str) -> Solution:
    """Samples split by exact planes into ``sides`` (n,) int, side i printed along ``ups[i]``, as a
    :class:`Solution` whose parts are the sides' solid pieces (:func:`.pieces.split_components`): the part
    count is the count of pieces to print and glue. ``plane_of(i, j)`` is the cut (``normal``, ``offset``)
    between sides i and j; every interface lies on it, its normal pointing from part a to part b."""
    labels = split_components(grid, sides)
    L = int(labels.max()) + 1
    S = int(sides.max()) + 1
    side_of = np.bincount(labels * S + sides, minlength=L * S).reshape(L, S).argmax(axis=1)  # (L,) a piece's side
    labels = _home_strays(grid, labels, sides, side_of)
    parts = [_best_part(grid, i, labels == i, [ups[side_of[i]]], cell_vol=cell_vol, grids=grids, reach=None)
             for i in range(L)]
    waste = sum(p.waste for p in parts) / cell_vol
    saving = 1.0 - waste / whole_waste if whole_waste > 0 else 0.0
    planes = []
    for itf in blk.interfaces(labels, grid.samples, grid.sample_id):
        if side_of[itf.a] == side_of[itf.b]:
            continue  # pieces of one side never touch (their contact would make them one piece)
        cut = plane_of(int(side_of[itf.a]), int(side_of[itf.b]))
        sign = 1.0 if float(np.mean(grid.samples[labels == itf.b] @ cut.normal)) > cut.offset else -1.0  # a -> b
        near = itf.points
        planes.append(blk.Interface(a=itf.a, b=itf.b, normal=sign * cut.normal, offset=sign * cut.offset,
                                    points=near - np.outer(near @ cut.normal - cut.offset, cut.normal)))
    return Solution(part_count=L, parts=parts, labels=labels, saving=float(saving), pd_score=float(saving / L),
                    k=None, threshold=None, status="optimal", planes=planes, source=source)


def _home_strays(grid, labels: np.ndarray, sides: np.ndarray, side_of: np.ndarray) -> np.ndarray:
    """``labels`` (n,) int with every sample on a piece of its own side: the samples of a voxel island
    that :func:`.pieces.split_components` joined to a piece across a plane (a sliver too small to be a
    part, such as the tip of a bump poking a row past the plane) go to the nearest piece of their side.

    Left across the plane, the sliver is printed with the other side: the exact cut leaves the tip a
    separate solid in that part's file, below its cut face, and the part stands on the tip with its cut
    face in the air (cheburashka's best cut: 3 voxels of deficit on the sides, 2319 on the parts, a 1 %
    saving in the cost model where the plane saves 94 %). On its own side the tip lies on the plane and
    stands on the bed beside its part. sides : (n,) int; side_of : (L,) int, the side of each piece."""
    stray = sides != side_of[labels]
    if not stray.any():
        return labels
    from scipy.spatial import cKDTree

    labels = labels.copy()
    for s in np.unique(sides[stray]):
        home = np.flatnonzero(~stray & (sides == s))
        if len(home) == 0:
            continue
        lost = np.flatnonzero(stray & (sides == s))
        _, j = cKDTree(grid.samples[home]).query(grid.samples[lost], k=1)
        labels[lost] = labels[home[j]]
    return labels


def _merge_small_parts(labels: np.ndarray, grid: BaseGrid, *, min_fraction: float):
    """Parts below ``min_fraction`` of the samples join the part they touch most.

    Returns the relabelled (0..L'-1) labels and the indices of the surviving parts (in order).
    """
    labels = labels.copy()
    pairs = blk.neighbour_pairs(grid.sample_id)
    L = int(labels.max()) + 1
    while True:
        size = np.bincount(labels, minlength=L)
        alive = np.flatnonzero(size > 0)
        small = [i for i in alive if size[i] < min_fraction * len(labels)]
        if not small or len(alive) <= 1:
            break
        i = min(small, key=lambda j: size[j])
        a, b = labels[pairs[:, 0]], labels[pairs[:, 1]]
        touch = np.concatenate([b[(a == i) & (b != i)], a[(b == i) & (a != i)]])
        if len(touch) == 0:  # only diagonal neighbours: take the part of the nearest other sample
            from scipy.spatial import cKDTree

            others = np.flatnonzero(labels != i)
            _, j = cKDTree(grid.samples[others]).query(grid.samples[labels == i], k=1)
            labels[labels == i] = np.bincount(labels[others[j]], minlength=L).argmax()
            continue
        labels[labels == i] = np.bincount(touch, minlength=L).argmax()
    keep = np.flatnonzero(np.bincount(labels, minlength=L) > 0)
    remap = np.full(L, -1)
    remap[keep] = np.arange(len(keep))
    return remap[labels].astype(np.int32), keep


def whole_solution(grid, ups, wpym, whole_waste, cell_vol) -> Solution:
    j = int(wpym.argmax())
    msk = np.ones(grid.n, dtype=bool)
    part = Part(index=0, mask=msk, up=ups[j], pyramidality=float(wpym.max()), size=float(grid.n * cell_vol),
                waste=float(whole_waste * cell_vol))
    return Solution(part_count=1, parts=[part], labels=np.zeros(grid.n, dtype=np.int32), saving=0.0,
                    pd_score=0.0, k=None, threshold=None, status="optimal", source="whole")


def _unique_dirs(dirs: list[np.ndarray], tol_deg: float = 0.5) -> list[np.ndarray]:
    out: list[np.ndarray] = []
    for d in dirs:
        d = np.asarray(d, float) / np.linalg.norm(d)
        if all(float(d @ o) < np.cos(np.radians(tol_deg)) for o in out):
            out.append(d)
    return out
