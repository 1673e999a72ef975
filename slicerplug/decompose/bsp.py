"""Candidates from a recursive planar-cut search (BSP), covered exactly: the ``bsp_cover`` alternatives.

Not in the paper: BSP as in Chopper (Luo et al. 2012) and Karasik et al. 2019, on the paper's voxel
samples, feeding the paper's exact cover (§4.4, :func:`.cover.solve_covers`) with candidates where one
planar cut is not enough.

1. **Search** (:func:`bsp_search`). A *piece* is a connected set of samples (face-connected on the base
   grid); it costs its support proxy ``s(P) = min_u slope_deficit(P, u)`` (cells, :mod:`.partcost`) over
   its admissible up-vectors (the first ``directions`` §4.1 base directions and the coordinate axes,
   both signs, and the normals of the planes that cut it, both signs: standing on the cut face or on
   the far side). A *state* is a set of pieces partitioning the samples; it costs

       cost(state) = sum_P s(P) + part_cost * |state|.

   Beam search over cut sequences: from each state of the beam, its (up to two) pieces with the most
   support that are not nearly support-free (``s(P) <= free_fraction * |P|``) are split by their best
   ``branch`` planes; a cut piece is replaced by the connected components of its two halves (components
   below ``min_size`` join the other half's component they touch most). The ``beam`` cheapest states
   survive each of ``depth`` rounds. Candidate planes for a piece: normal to each plane direction
   (the same base directions and axes, plus ``extra_normals``, e.g. block boundaries), at ``heights``
   fractions of the piece's extent, screened as :mod:`.planarcut` screens cuts (each half along
   ``±normal``), the best few refined at a third of a pitch within one coarse step.
2. **Atoms** (:func:`plane_atoms`). The planes used by the good states (the final beam and the best
   state of every round), and any planes given as input (``extra_planes``: block boundaries), cut the
   whole shape; the cells of their arrangement split into connected
   components are the atoms (components below ``min_size`` join the neighbour they touch most).
3. **Candidates** (:func:`bsp_candidates`): every atom, every piece the search scored (the leaves of
   the good states, the pieces they were split from — their merges along the BSP tree — and the
   children of the splits tried) as the atoms holding the majority of its samples, and every pair of
   adjacent atoms that is nearly support-free along some admissible up-vector.
4. **Cover** (:func:`bsp_covers`): :func:`.cover.solve_covers` on (candidates × atoms) with
   ``waste = support proxy + part_cost`` (cells): per part count, the least total support plus the
   per-part cost.

Everything that touches voxels is batched on the rotated rasters (:func:`.partcost.support_cells`):
one array pass per (plane direction, batch of halves) and per (up-vector, batch of parts).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..geometry.grid import BaseGrid, DirectionGrids
from .cover import solve_covers
from .pieces import components, grid_pairs, join_islands
from .partcost import part_costs, support_cells
from .pyramidality import raster_measures

__all__ = ["BspCover", "BspSearch", "Plane", "bsp_candidates", "bsp_covers", "bsp_search", "bsp_solutions",
           "plane_atoms"]


@dataclass(frozen=True)
class Plane:
    """``normal . x = offset`` in the input frame; ``normal`` : (d,) unit."""

    normal: np.ndarray
    offset: float


@dataclass
class BspSearch:
    """Result of :func:`bsp_search`.

    pieces : (p, n) bool — every piece the search scored (leaves and the pieces they were cut from)
    support : (p,) int64 — each piece's support proxy (cells) along its best admissible up-vector
    states : list of index tuples into ``pieces``: the good states (final beam, best state per round),
        cheapest first; each partitions the samples
    state_cost : (len(states),) float — sum of support + part cost, cells
    planes : the distinct planes the good states used
    piece_planes : per piece, the indices into ``planes_all`` of the planes that cut it out
    planes_all : every plane any scored piece was cut by (``planes`` is a subset)
    """

    pieces: np.ndarray
    support: np.ndarray
    states: list
    state_cost: np.ndarray
    planes: list
    piece_planes: list = field(default_factory=list)
    planes_all: list = field(default_factory=list)


@dataclass
class BspCover:
    """One exact cover of the atoms: labels (n,) int part per sample, ups (l, d), support_mm3 (l,)
    proxy per part, waste (cells, support + part cost), CP-SAT status."""

    part_count: int
    labels: np.ndarray
    ups: np.ndarray
    support_mm3: np.ndarray
    waste: int
    status: str


# ----------------------------------------------------------------------------- helpers

def _unit_dirs(vectors, *, tol_deg: float = 1.0) -> np.ndarray:
    """Distinct axes (u and -u the same) of ``vectors`` : (k, d), in order; (q, d)."""
    out: list[np.ndarray] = []
    c = np.cos(np.radians(tol_deg))
    for v in np.asarray(vectors, dtype=float):
        v = v / np.linalg.norm(v)
        if all(abs(float(v @ o)) < c for o in out):
            out.append(v)
    return np.array(out)


def _signed(axes: np.ndarray) -> np.ndarray:
    """(2k, d): +a, -a for every axis."""
    out = np.empty((2 * len(axes), axes.shape[1]))
    out[0::2], out[1::2] = axes, -axes
    return out


class _Registry:
    """Pieces scored so far, by content: mask, support (cells), the plane indices that cut it out."""

    def __init__(self, grid, score_ups, *, reach, grids):
        self.grid, self.reach, self.grids = grid, reach, grids
        self.score_ups = score_ups  # (s, d) ± base directions and axes
        self.masks: list[np.ndarray] = []
        self.support: list[int] = []
        self.planes: list[tuple] = []
        self.index: dict[bytes, int] = {}
        self.splits: dict[int, list] = {}

    def add(self, masks: list[np.ndarray], planes: list[tuple], plane_list: list[Plane]) -> list[int]:
        """Register (and score, in one batch) the pieces ``masks``; returns their ids."""
        ids, todo = [], []
        for m, pl in zip(masks, planes):
            key = np.packbits(m).tobytes()
            if key not in self.index:
                self.index[key] = len(self.masks)
                self.masks.append(m)
                self.support.append(-1)
                self.planes.append(pl)
                todo.append(self.index[key])
            ids.append(self.index[key])
        if todo:
            normals = [plane_list[j].normal for j in sorted({j for t in todo for j in self.planes[t]})]
            ups = np.concatenate([self.score_ups, _signed(np.array(normals))]) if normals else self.score_ups
            use = np.zeros((len(todo), len(ups)), dtype=bool)
            use[:, :len(self.score_ups)] = True
            col = {j: len(self.score_ups) + 2 * i for i, j in
                   enumerate(sorted({j for t in todo for j in self.planes[t]}))}
            for r, t in enumerate(todo):
                for j in self.planes[t]:
                    use[r, col[j]:col[j] + 2] = True
            cells = support_cells(self.grid, np.array([self.masks[t] for t in todo]), ups, reach=self.reach,
                                  grids=self.grids, use=use)
            best = np.where(cells >= 0, cells, np.iinfo(np.int64).max).min(axis=1)
            for r, t in enumerate(todo):
                self.support[t] = int(best[r])
        return ids


def _screen(grid, mask, normals, *, heights, reach, grids, min_size, refine, keep):
    """Planes through piece ``mask`` : (n,) bool, screened by the support of its halves along ±normal.

    normals : (q, d). Returns up to ``keep`` (screen cells, direction index, offset), best first, on
    distinct planes (another direction, or more than 2 pitches apart).
    """
    x, p = grid.samples, grid.pitch
    fr = np.linspace(0.1, 0.9, heights)
    scored = []
    hs = x @ normals.T  # (n, q)

    def scan(qi, offsets):
        h = hs[:, qi]
        above = (h[None, :] > offsets[:, None]) & mask[None, :]
        below = mask[None, :] & ~above
        ok = (above.sum(axis=1) >= min_size) & (below.sum(axis=1) >= min_size)
        if not ok.any():
            return []
        offsets, above, below = offsets[ok], above[ok], below[ok]
        halves = np.concatenate([below, above])
        ud = np.stack([normals[qi], -normals[qi]])
        d = support_cells(grid, halves, ud, reach=reach, grids=grids, group=3).min(axis=1)
        tot = d[:len(offsets)] + d[len(offsets):]
        return [(int(t), qi, float(o)) for t, o in zip(tot, offsets)]

    for qi in range(len(normals)):
        h = hs[mask, qi]
        lo, hi = float(h.min()), float(h.max())
        if hi - lo < 2 * p:
            continue
        scored += scan(qi, lo + fr * (hi - lo))
    scored.sort()
    fine = []
    done = set()
    for t, qi, off in scored[:refine]:
        if (qi, round(off / p)) in done:
            continue
        done.add((qi, round(off / p)))
        h = hs[mask, qi]
        step = float(fr[1] - fr[0]) * float(h.max() - h.min())
        fine += scan(qi, off + np.arange(-step, step + 1e-9, p / 3.0))
    scored = sorted(scored + fine)
    kept = []
    for t, qi, off in scored:
        if all(qi != kq or abs(off - ko) > 2.0 * p for _, kq, ko in kept):
            kept.append((t, qi, off))
        if len(kept) == keep:
            break
    return kept


# ----------------------------------------------------------------------------- 1. search

def bsp_search(grid: BaseGrid, ups: np.ndarray, *, reach: float, grids: DirectionGrids, part_cost_mm3: float,
               depth: int = 4, beam: int = 4, branch: int = 3, directions: int = 8, heights: int = 9,
               extra_normals: np.ndarray | None = None, free_fraction: float = 0.002,
               min_fraction: float = 0.004) -> BspSearch:
    """Beam search over planar cut sequences (not in the paper: BSP as in Karasik et al. 2019).

    ups : (2m, d) the §4.1 up-vectors (pairs ``u, -u``; the first axes carry the most surface area)
    reach : printable slope step per layer in cells (:func:`.slope.reach_cells`)
    part_cost_mm3 : price of one more part in mm³ of support
    depth : cut rounds; beam : states kept per round; branch : planes tried per split piece
    directions : base directions used as plane normals and scoring up-vectors (with the axes)
    extra_normals : (e, d) more plane normals (e.g. block boundaries)
    free_fraction : a piece with support <= this share of its samples is nearly support-free (not split)
    min_fraction : pieces below this share of the samples are slivers (merged, never split off alone)
    """
    if depth < 0 or beam < 1 or branch < 1 or heights < 2:
        raise ValueError("depth >= 0, beam >= 1, branch >= 1, heights >= 2")
    n = grid.n
    cell = grid.pitch ** grid.dim
    pc = part_cost_mm3 / cell
    min_size = max(int(min_fraction * n), 4)
    axes = ups[0::2][:directions]
    normals = _unit_dirs(np.concatenate([axes, np.eye(grid.dim)] +
                                        ([np.asarray(extra_normals, float)] if extra_normals is not None
                                         and len(extra_normals) else [])))
    score_ups = _signed(_unit_dirs(np.concatenate([axes, np.eye(grid.dim)])))
    pairs = grid_pairs(grid)
    reg = _Registry(grid, score_ups, reach=reach, grids=grids)
    plane_list: list[Plane] = []
    plane_key: dict[tuple, int] = {}

    def plane_id(qi, off):
        key = (qi, int(round(off / (grid.pitch / 3.0))))
        if key not in plane_key:
            plane_key[key] = len(plane_list)
            plane_list.append(Plane(normal=normals[qi].copy(), offset=float(off)))
        return plane_key[key]

    def free(pid):
        return reg.support[pid] <= free_fraction * reg.masks[pid].sum()

    def splits(pid):
        """Best ``branch`` splits of a piece: list of (child ids, plane id)."""
        if pid in reg.splits:
            return reg.splits[pid]
        mask = reg.masks[pid]
        out = []
        for _, qi, off in _screen(grid, mask, normals, heights=heights, reach=reach, grids=grids,
                                  min_size=min_size, refine=2, keep=branch):
            j = plane_id(qi, off)
            side = np.where(mask, (grid.samples @ normals[qi] > off).astype(np.int64), -1)
            comp = components(side, pairs, min_size=min_size)
            kids = [comp == c for c in range(int(comp.max()) + 1)]
            if len(kids) < 2:  # both halves' slivers merged back: no split
                continue
            pl = tuple(sorted(set(reg.planes[pid]) | {j}))
            out.append((reg.add(kids, [pl] * len(kids), plane_list), j))
        reg.splits[pid] = out
        return out

    whole = components(np.zeros(n, dtype=np.int64), pairs, min_size=min_size)
    root = tuple(sorted(reg.add([whole == c for c in range(int(whole.max()) + 1)],
                                [()] * (int(whole.max()) + 1), plane_list)))

    def cost(st):
        return float(sum(reg.support[i] for i in st) + pc * len(st))

    beam_states = [root]
    good: dict[tuple, float] = {root: cost(root)}
    used: dict[tuple, set] = {root: set()}
    for _ in range(depth):
        new: dict[tuple, float] = {}
        for st in beam_states:
            open_ = sorted((i for i in st if not free(i)), key=lambda i: -reg.support[i])
            if not open_:
                new[st] = cost(st)  # finished: every piece nearly support-free
                continue
            for pid in open_[:2]:
                for kids, j in splits(pid):
                    nst = tuple(sorted([i for i in st if i != pid] + kids))
                    if nst not in new:
                        new[nst] = cost(nst)
                        used[nst] = used[st] | {j}
        if not new:
            break
        beam_states = sorted(new, key=lambda s: (new[s], len(s)))[:beam]
        good[beam_states[0]] = new[beam_states[0]]
        for s in beam_states:
            good[s] = new[s]
        if all(all(free(i) for i in s) for s in beam_states):
            break
    states = sorted(good, key=lambda s: (good[s], len(s)))
    plane_ids = sorted({j for s in states for j in used[s]})
    return BspSearch(pieces=np.array(reg.masks), support=np.array(reg.support, dtype=np.int64),
                     states=states, state_cost=np.array([good[s] for s in states]),
                     planes=[plane_list[j] for j in plane_ids], piece_planes=list(reg.planes),
                     planes_all=plane_list)


# ----------------------------------------------------------------------------- 2. atoms

def plane_atoms(grid: BaseGrid, planes: list[Plane], *, min_fraction: float = 0.004) -> np.ndarray:
    """Cells of the arrangement of ``planes`` restricted to the shape, split into connected components.

    Returns atom_of : (n,) int 0..A-1 (components below ``min_fraction`` of the samples joined to the
    neighbour they touch most).
    """
    n = grid.n
    if planes:
        N = np.array([p.normal for p in planes])
        o = np.array([p.offset for p in planes])
        signs = grid.samples @ N.T > o[None, :]  # (n, P)
        _, code = np.unique(signs, axis=0, return_inverse=True)
        code = code.reshape(-1).astype(np.int64)
    else:
        code = np.zeros(n, dtype=np.int64)
    min_size = max(int(min_fraction * n), 4)
    return join_islands(components(code, grid_pairs(grid), min_size=min_size), grid.samples,
                         min_size=min_size)


# ----------------------------------------------------------------------------- 3. candidates

def bsp_candidates(grid: BaseGrid, search: BspSearch, atom_of: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Candidate parts as atom sets: (members (c, A) bool, is_pair (c,) bool).

    Every atom; every piece the search scored (leaves, what they were cut from, children of the splits
    tried), as the atoms holding most of its samples; every pair of face-adjacent atoms (``is_pair``; kept by
    :func:`bsp_covers` only when nearly support-free). Distinct rows only.
    """
    A = int(atom_of.max()) + 1
    size = np.bincount(atom_of, minlength=A)
    rows = [np.eye(A, dtype=bool)]
    onehot = np.zeros((len(atom_of), A), dtype=np.int32)
    onehot[np.arange(len(atom_of)), atom_of] = 1
    share = search.pieces.astype(np.int32) @ onehot  # (p, A) samples of each piece in each atom
    rows.append(share >= 0.5 * size[None, :])
    pairs = grid_pairs(grid)
    pa, pb = atom_of[pairs[:, 0]], atom_of[pairs[:, 1]]
    cross = pa != pb
    ab = np.unique(np.sort(np.stack([pa[cross], pb[cross]], axis=1), axis=1), axis=0)
    pr = np.zeros((len(ab), A), dtype=bool)
    pr[np.arange(len(ab)), ab[:, 0]] = True
    pr[np.arange(len(ab)), ab[:, 1]] = True
    rows.append(pr)
    members = np.concatenate(rows)
    kind = np.concatenate([np.zeros(A + len(search.pieces), dtype=bool), np.ones(len(ab), dtype=bool)])
    keep = members.any(axis=1)
    members, kind = members[keep], kind[keep]
    _, first = np.unique(members, axis=0, return_index=True)
    first = np.sort(first)
    return members[first], kind[first]


# ----------------------------------------------------------------------------- 4. covers

def bsp_covers(grid: BaseGrid, ups: np.ndarray, *, reach: float, grids: DirectionGrids, part_cost_mm3: float,
               max_parts: int = 8, time_limit_s: float = 10.0, seed: int = 0, extra_normals=None,
               extra_planes=None, free_fraction: float = 0.002,
               search_options: dict | None = None) -> tuple[list[BspCover], dict]:
    """BSP search -> atoms -> candidates -> :func:`.cover.solve_covers` with waste = support + part cost.

    extra_planes : planes with ``.normal`` / ``.offset`` (``normal . x = offset``, e.g. the block
        boundaries :class:`~.blocks.Interface`) added to the arrangement that makes the atoms; their
        normals also join the search's plane directions
    Returns the covers (one per part count that has one, fewest parts first) and counts
    (planes, atoms, candidates, pieces scored, states).
    """
    extra = [Plane(normal=np.asarray(p.normal, float) / np.linalg.norm(p.normal),
                   offset=float(p.offset) / float(np.linalg.norm(p.normal))) for p in (extra_planes or [])]
    if extra:
        en = np.array([p.normal for p in extra])
        extra_normals = en if extra_normals is None or not len(extra_normals) else \
            np.concatenate([np.asarray(extra_normals, float), en])
    search = bsp_search(grid, ups, reach=reach, grids=grids, part_cost_mm3=part_cost_mm3,
                        extra_normals=extra_normals, free_fraction=free_fraction, **(search_options or {}))
    search.planes = search.planes + extra
    atom_of = plane_atoms(grid, search.planes)
    members, is_pair = bsp_candidates(grid, search, atom_of)
    masks = members[:, atom_of]  # (c, n)
    # admissible up-vectors: the search's scoring set and ± the normals of the planes a part touches
    axes = ups[0::2][:(search_options or {}).get("directions", 8)]
    base = _signed(_unit_dirs(np.concatenate([axes, np.eye(grid.dim)])))
    if search.planes:
        N = np.array([p.normal for p in search.planes])
        o = np.array([p.offset for p in search.planes])
        near = np.abs(grid.samples @ N.T - o[None, :]) <= 0.75 * grid.pitch  # (n, P)
        touch = (masks.astype(np.int32) @ near.astype(np.int32)) > 0  # (c, P)
        cand_ups = np.concatenate([base, _signed(N)])
        use = np.concatenate([np.ones((len(masks), len(base)), bool), np.repeat(touch, 2, axis=1)], axis=1)
    else:
        cand_ups, use = base, None
    costs = part_costs(grid, masks, cand_ups, reach=reach, grids=grids, part_cost_mm3=part_cost_mm3, use=use)
    cell = grid.pitch ** grid.dim
    nearly_free = costs.best_mm3 / cell <= free_fraction * masks.sum(axis=1)
    ok = ~is_pair | nearly_free
    idx = np.flatnonzero(ok)
    covers = solve_covers(members[idx], costs.waste[idx], max_parts=max_parts, time_limit_s=time_limit_s,
                          seed=seed)
    out = []
    for cov in covers:
        chosen = idx[cov.chosen]
        part_of_atom = np.full(members.shape[1], -1, dtype=np.int32)
        for i, c in enumerate(chosen):
            part_of_atom[members[c]] = i
        out.append(BspCover(part_count=cov.part_count, labels=part_of_atom[atom_of],
                            ups=cand_ups[costs.best_up[chosen]], support_mm3=costs.best_mm3[chosen],
                            waste=cov.waste, status=cov.status))
    counts = {"planes": len(search.planes), "atoms": int(members.shape[1]), "candidates": int(len(idx)),
              "pieces_scored": int(len(search.pieces)), "states": len(search.states)}
    return out, counts


def bsp_solutions(grid: BaseGrid, ups: np.ndarray, *, reach: float, grids: DirectionGrids, part_cost_mm3: float,
                  max_parts: int = 8, time_limit_s: float = 10.0, seed: int = 0, whole_waste: int | None = None,
                  extra_normals: np.ndarray | None = None, extra_planes=None, free_fraction: float = 0.002,
                  search_options: dict | None = None) -> list:
    """The BSP covers as :class:`~.solutions.Solution` alternatives (``source = "bsp_cover"``), 2+ parts.

    Not in the paper: candidates from a recursive planar-cut search (Karasik et al. 2019), chosen by the
    paper's exact cover (§4.4) under "least total support + ``part_cost_mm3`` per part" (see the module
    docstring).

    grid : the samples (:func:`.sampling.shape_grid`); ups : (2m, d) §4.1 up-vectors (:func:`.sampling.shape_ups`)
    reach : :func:`.slope.reach_cells` of the profile's printable slope
    grids : the pipeline's :class:`~slicerplug.geometry.grid.DirectionGrids` (rotated rasters are shared)
    part_cost_mm3 : price of one more part in mm³ of support (``--part-cost``)
    max_parts, time_limit_s, seed : as :func:`.cover.solve_covers` (one CP-SAT solve per part count)
    whole_waste : the whole's eq.-4 deficit in cells (the pipeline's ``whole_waste_cells``); computed
        over ``ups`` when None
    extra_normals : (e, d) more plane normals for the search
    extra_planes : more planes for the atoms (e.g. the block boundaries, :func:`.blocks.interfaces`)
    search_options : :func:`bsp_search` keywords (depth, beam, branch, directions, heights)

    Each Solution: ``labels`` (n,) part per sample (the parts are unions of atoms: their interfaces are
    pieces of the BSP planes), ``parts[i].up`` the up-vector with the least support proxy,
    ``parts[i].waste`` / ``saving`` / ``pd_score`` on the paper's deficit (eq. 4–6) along that up, like
    every other alternative, ``status`` the CP-SAT status, ``k = threshold = None``.
    """
    from . import blocks as blk
    from .solutions import Part, Solution

    covers, _ = bsp_covers(grid, ups, reach=reach, grids=grids, part_cost_mm3=part_cost_mm3, max_parts=max_parts,
                           time_limit_s=time_limit_s, seed=seed, extra_normals=extra_normals,
                           extra_planes=extra_planes, free_fraction=free_fraction, search_options=search_options)
    cell = grid.pitch ** grid.dim
    if whole_waste is None:
        allm = np.ones(grid.n, dtype=bool)
        whole_waste = min(raster_measures(grids(u), allm)[1] for u in ups)
    out = []
    for cov in covers:
        if cov.part_count < 2:
            continue
        parts, total = [], 0
        for i in range(cov.part_count):
            msk = cov.labels == i
            pym, deficit, _ = raster_measures(grids(cov.ups[i]), msk)
            parts.append(Part(index=i, mask=msk, up=np.asarray(cov.ups[i], float), pyramidality=float(pym),
                              size=float(msk.sum() * cell), waste=float(deficit * cell)))
            total += deficit
        saving = 1.0 - total / whole_waste if whole_waste > 0 else 0.0
        planes = blk.interfaces(cov.labels, grid.samples, grid.sample_id, hints=cov.ups)
        out.append(Solution(part_count=cov.part_count, parts=parts, labels=cov.labels.astype(np.int32),
                            saving=float(saving), pd_score=float(saving / cov.part_count), k=None, threshold=None,
                            status=cov.status, planes=planes, source="bsp_cover"))
    return out
