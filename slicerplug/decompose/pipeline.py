"""Params -> stages -> Decomposition: the only module that wires the paper's stages together.

samples (grid) -> base directions (§4.1) -> capacity and votes per direction (§4.1) -> sharpening
and cells (§4.1, :func:`.voting.sharpen`: 4 directions kept, bases with >= 10 % of the votes) ->
affinity spectrum, k range (§4.2) -> for each k: blocks, refinement (§4.2), each block's candidate
up-vectors (§4.3, :func:`.candidates.block_up_vectors`: the up-vectors along which one kept base's
maximal pyramidal part holds >= 60 % of the block) -> candidate parts grown over blocks that share an
up-vector (§4.3; the connected subsets this removes are ``counts["subsets_pruned_by_ups"]``) -> CP-SAT
covers per part count with y* lowered from 0.95 (§4.4); with ``overlap`` also the overlapping covers,
their shared blocks given to one part each (:mod:`.overlap`) -> the best cover per part count over all
k (with ``overlap``: the better of the exact and the overlapping one), ranked by pd_score (eq. 6).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from ..errors import DecompositionError
from ..geometry.grid import BaseGrid, DirectionGrids, direction_grid
from ..progress import Reporter, Silent
from . import blocks as blk
from .candidates import Candidates, block_graph, block_profiles, block_up_vectors, enumerate_candidates
from .capacity import direction_bases
from .cover import Cover, CoverMode, solve_covers
from .overlap import resolve_overlap, with_resolved
from .params import Method, Params
from .pyramidality import mask_deficit
from .slope import candidate_slope_pym, reach_cells
from .sampling import Decomposition, shape_grid, shape_ups
from .solutions import (Solution, cut_pair_solution, cut_pairs, cut_solution, planar_cuts, solution,
                        whole_solution)
from .voting import cast_votes, form_cells, kept_base_parts, sharpen

if TYPE_CHECKING:  # the shape module imports nothing from here; avoid a hard import at load
    from ..input.shape import Shape


SLOPE_MAX_BLOCKS = 12  # the slope-aware covers (up to 4 parts) are tried on block sets up to this size


@dataclass(frozen=True)
class _Found:
    """The least-waste cover of one part count so far, with the block set (cluster count ``k``) it covers."""

    cover: Cover
    labels: np.ndarray  # (n,) int block of each sample
    cands: Candidates
    k: int
    y: float | None  # the threshold y* it was found at


def decompose(shape: Shape, params: Params = Params(), *, progress: Reporter | None = None) -> Decomposition:
    """Approximate pyramidal decomposition of a 2D or 3D shape (§4)."""
    progress = progress or Silent()
    if shape.dimension not in (2, 3):
        raise ValueError("shape dimension must be 2 or 3")
    if params.method is Method.GREEDY:
        from .greedy import greedy_decompose

        return greedy_decompose(shape, params, progress=progress)
    return _decompose_impl(shape, params, progress)


def _vote_stage(grid: BaseGrid, ups: np.ndarray, progress: Reporter):
    m = len(ups) // 2
    votes = np.full((grid.n, 2 * m), -1, dtype=np.int32)
    dgrids, bases_l = [], []
    for j in range(m):
        dg = direction_grid(grid, ups[2 * j])
        bases = direction_bases(dg)
        votes[:, 2 * j], votes[:, 2 * j + 1] = cast_votes(dg, bases)
        dgrids.append(dg)
        bases_l.append(bases)
        progress.advance(j + 1, m, "directions")
    return votes, dgrids, bases_l


def _cells(grid: BaseGrid, ups: np.ndarray, params: Params, progress: Reporter):
    """§4.1: votes along every direction, sharpened, and the cells (samples with identical sharpened votes).

    Returns dgrids (m rotated rasters), caps (per direction: base capacities), base_parts (q, n) bool and
    part_column (q,) (the maximal pyramidal parts of the bases that pass the base test, §4.3's up-vector
    evidence), cell_of_sample (n,) int and cell_votes (c, 2m) int.
    """
    m = len(ups) // 2
    votes, dgrids, bases_l = _vote_stage(grid, ups, progress)
    caps, nbs = [b.capacity for b in bases_l], np.array([b.n_bases for b in bases_l])
    sharp = sharpen(votes, nbs, n_samples=grid.n, directions=params.sharpen_directions, min_share=params.base_share,
                    axes=ups[0::2])
    strong = sharpen(votes, nbs, n_samples=grid.n, directions=m, min_share=params.base_share)  # base test only
    base_parts, part_column = _base_parts(strong, dgrids, bases_l)
    cell_of_sample, cell_votes = form_cells(sharp)
    return dgrids, caps, base_parts, part_column, cell_of_sample, cell_votes


def _whole_reference(grid: BaseGrid, dgrids, grids: DirectionGrids) -> tuple[np.ndarray, int]:
    """eq. (5)'s waste(S) on the same measure as the final parts: the shape printed whole along every
    up-vector. Returns wpym (2m,) — column 2j is +u_j, 2j+1 is -u_j — and the least deficit (cells)."""
    m = len(dgrids)
    all_samples = np.ones(grid.n, dtype=bool)
    wmeas = np.array([mask_deficit(grid, all_samples, dg.up, grids=grids)[:2] for dg in dgrids]
                     + [mask_deficit(grid, all_samples, -dg.up, grids=grids)[:2] for dg in dgrids])
    wpym = np.empty(2 * m)
    wpym[0::2], wpym[1::2] = wmeas[:m, 0], wmeas[m:, 0]
    return wpym, int(wmeas[:, 1].min())


def _base_parts(kept: np.ndarray, dgrids, bases_l):
    """Maximal pyramidal parts of the bases that pass the base test of sharpening (``kept`` : (n, 2m),
    every direction): (q, n) bool and their up-vector column (q,)."""
    parts, cols = [], []
    for j, (dg, b) in enumerate(zip(dgrids, bases_l)):
        k_up, k_dn = (np.unique(kept[:, c][kept[:, c] >= 0]) for c in (2 * j, 2 * j + 1))
        parts.append(kept_base_parts(dg, b, k_up, k_dn))
        cols.append(np.repeat([2 * j, 2 * j + 1], [len(k_up), len(k_dn)]))
    return np.concatenate(parts), np.concatenate(cols)


def _decompose_impl(shape: Shape, params: Params, progress: Reporter) -> Decomposition:
    t0 = time.perf_counter()
    timing: dict[str, float] = {}

    clock = [t0]

    def lap(name: str) -> None:
        now = time.perf_counter()
        timing[name] = round(now - clock[0], 4)
        clock[0] = now

    progress.stage("sampling")
    grid = shape_grid(shape, params.samples)
    m = params.directions or (36 if shape.dimension == 2 else 64)
    ups = shape_ups(shape, m)
    lap("samples")

    progress.stage("voting")
    dgrids, caps, base_parts, part_column, cell_of_sample, cell_votes = _cells(grid, ups, params, progress)
    cell_size = np.bincount(cell_of_sample)
    lap("cells")

    progress.stage("blocks")
    Z = blk.vote_incidence(cell_votes, caps)
    k_cap = max(16, params.max_parts + 4)
    spec = blk.spectrum(Z, cell_size.astype(float), k_max=min(k_cap + 1, len(cell_votes) - 1),
                        seed=params.seed)
    ks = blk.k_range(spec.k_estimate, len(cell_votes), spread=params.k_spread, k_cap=k_cap)
    grids = DirectionGrids(grid, dgrids)
    wpym, whole_waste_cells = _whole_reference(grid, dgrids, grids)
    whole_pym = float(wpym.max())
    pairs = blk.neighbour_pairs(grid.sample_id)
    min_block = max(int(0.004 * grid.n), 4)
    lap("spectrum")

    progress.stage("candidates and covers")
    reach = reach_cells(params.slope_deg) if params.slope_deg is not None else None
    found: dict[int, _Found] = {}
    found_slope: dict[int, _Found] = {}
    found_overlap: dict[int, _Found] = {}
    seen: dict[int, _KStats] = {}
    for ki, k in enumerate(ks):
        labels = _blocks(grid, spec, cell_size, cell_of_sample, k, min_block=min_block, seed=params.seed)
        B = int(labels.max()) + 1
        block_ups = block_up_vectors(labels, base_parts, part_column, B, 2 * m, min_share=params.block_up_share)
        prof = block_profiles(dgrids, labels, B)
        graph = block_graph(labels, pairs, B)
        cands = enumerate_candidates(graph, prof, block_ups)
        seen[k] = _KStats(blocks=B, candidates=len(cands.pym), pruned=cands.pruned_by_ups,
                          ups_per_block=block_ups.sum(axis=1))
        covers, y = _covers_with_threshold(cands, params, whole_pym)
        _keep_least_waste(found, covers, cands, y, labels, k)
        if params.overlap:
            _keep_least_waste(found_overlap, *_overlap_covers(cands, params, whole_pym, prof, graph), labels, k)
        progress.advance(ki + 1, len(ks), "cluster counts")
    if not found:
        raise DecompositionError(f"{shape.path}: no cover found for any cluster count")
    if reach is not None:
        found_slope = _slope_covers(found, dgrids, params, whole_pym, reach)
    lap("candidates_covers")

    progress.stage("parts")
    cell_vol = grid.pitch ** grid.dim

    def to_solution(f: _Found, **kw) -> Solution:
        return solution(grid, ups, f.cover, f.labels, f.cands, k=f.k, y=f.y, whole_waste=whole_waste_cells,
                        cell_vol=cell_vol, status=f.cover.status, grids=grids, **kw)

    solutions = _cover_solutions(found, found_overlap, found_slope, to_solution, reach)
    lap("parts")
    cuts = planar_cuts(grid, ups, params.planar_cuts, reach, grids) if params.planar_cuts else []
    solutions.extend(cut_solution(grid, c, whole_waste=whole_waste_cells, cell_vol=cell_vol, grids=grids)
                     for c in cuts)
    lap("planar_cuts")
    solutions.extend(cut_pair_solution(grid, p, whole_waste=whole_waste_cells, cell_vol=cell_vol, grids=grids)
                     for p in cut_pairs(grid, cuts, reach, grids, top=params.cut_pairs))  # none without cuts
    # a plane through a coil leaves several solids on a side, each a part: more than max_parts is no answer
    solutions = [s for s in solutions if s.part_count <= params.max_parts]
    lap("cut_pairs")
    bsp_reach = reach if reach is not None else reach_cells(45.0)  # strict mode: a common printable slope
    bsp_run = grid.dim == 3 and (params.bsp or params.bsp is None
                                 and _bsp_worth_it(grid, ups, grids, solutions, bsp_reach, whole_pym))
    if bsp_run:
        from .bsp import bsp_solutions

        solutions.extend(bsp_solutions(grid, ups, reach=bsp_reach, grids=grids, part_cost_mm3=params.part_cost_mm3,
                                       max_parts=params.max_parts, time_limit_s=params.time_limit_s, seed=params.seed,
                                       whole_waste=whole_waste_cells))
    lap("bsp")
    if not any(s.part_count == 1 for s in solutions):
        # printing it whole is always an option (the cost model's ranking needs it as the reference)
        solutions.append(whole_solution(grid, ups, wpym, whole_waste_cells, cell_vol))
    solutions.sort(key=lambda s: (-s.pd_score, s.part_count))
    if whole_pym >= (params.threshold or 0.95):
        # already pyramidal: printing it whole wastes (almost) nothing; that is the answer
        solutions.sort(key=lambda s: (s.part_count != 1, -s.pd_score))
    timing["total"] = round(time.perf_counter() - t0, 4)
    counts = _counts(grid.n, m, len(cell_votes), ks, seen, solutions, bsp_run)
    w_up = ups[int(wpym.argmax())]
    return Decomposition(shape=shape, grid=grid, ups=ups, best=solutions[0], alternatives=solutions,
                         counts=counts, timing_s=timing, whole_pyramidality=whole_pym,
                         whole_waste=whole_waste_cells * cell_vol, whole_up=w_up, grids=grids,
                         slope_deg=params.slope_deg)


@dataclass(frozen=True)
class _KStats:
    """The paper's Table 1 quantities of one cluster count k: blocks, candidates, the connected subsets the
    shared-up-vector rule removed, and each block's candidate up-vector count (B,) int."""

    blocks: int
    candidates: int
    pruned: int
    ups_per_block: np.ndarray


def _cover_solutions(found, found_overlap, found_slope, to_solution, reach) -> list[Solution]:
    """The covers as :class:`Solution` records: the exact ones, the overlapping ones (§4.4, ``--overlap``; per part
    count the better of the two is kept: an exact cover is an overlapping cover without overlap), then the
    slope-aware ones that differ from every strict one."""
    solutions = [to_solution(f) for _, f in sorted(found.items())]
    solutions += [to_solution(f) for _, f in sorted(found_overlap.items())]
    by_count: dict[int, Solution] = {}
    for sol in solutions:  # merging slivers can make two covers the same part count
        if sol.part_count not in by_count or sol.saving > by_count[sol.part_count].saving:
            by_count[sol.part_count] = sol
    solutions = list(by_count.values())
    strict_labels = [s.labels for s in solutions]
    for _, f in sorted(found_slope.items()):
        sol = to_solution(f, reach=reach)
        if sol.part_count > 1 and not any(np.array_equal(sol.labels, o) for o in strict_labels):
            sol.source = "slope_cover"
            solutions.append(sol)
    return solutions


def _counts(n: int, m: int, cells: int, ks, seen: dict[int, _KStats], solutions: list[Solution],
            bsp_run: bool) -> dict:
    """summary.json's ``counts``: the paper's quantities (Table 1: #c, #b, #p) of its best cover, even when a
    planar cut ranks first (a run without any cover reports 1 block, 1 candidate)."""
    best_k = next((s.k for s in solutions if s.k is not None and s.k in seen), None)
    st = seen.get(best_k)
    return {
        "samples": int(n), "directions": int(m), "cells": int(cells),
        "blocks": int(st.blocks) if st else 1,
        "candidates": int(st.candidates) if st else 1,
        "subsets_pruned_by_ups": int(st.pruned) if st else 0,
        "ups_per_block": [int(u) for u in st.ups_per_block] if st else [],
        "up_vectors": int(2 * m),
        "k_tried": [int(k) for k in ks],
        "slope_alternatives": int(sum(1 for s in solutions if s.source == "slope_cover")),
        "bsp_searched": bool(bsp_run),
    }


BSP_GATE = 0.05  # bsp "auto": searched unless an alternative leaves <= this share of the whole's support proxy


def _bsp_worth_it(grid, ups: np.ndarray, grids: DirectionGrids, solutions: list[Solution], reach: float,
                  whole_pym: float) -> bool:
    """``--bsp`` auto: is the planar-cut search worth its seconds? Not when the whole is already pyramidal
    (pym >= 0.95), nor when an alternative found so far needs at most :data:`BSP_GATE` of the support
    the whole needs in its best orientation, both by the proxy of :mod:`.partcost` (slope-aware
    deficit cells along each part's own up-vector; the whole along every up-vector)."""
    from .alternatives import parts_support_cells
    from .partcost import support_cells

    if whole_pym >= 0.95:
        return False
    whole = support_cells(grid, np.ones((1, grid.n), dtype=bool), ups, reach=reach, grids=grids)[0]
    whole_cells = int(whole[whole >= 0].min()) if (whole >= 0).any() else 0
    if whole_cells <= 0:
        return False
    residual = min((parts_support_cells(grid, grids, s, reach) for s in solutions if s.part_count >= 2),
                   default=whole_cells)
    return residual > BSP_GATE * whole_cells


def _blocks(grid, spec, cell_size: np.ndarray, cell_of_sample: np.ndarray, k: int, *, min_block: int,
            seed: int) -> np.ndarray:
    """§4.2 blocks for cluster count ``k``: NCut of the cells, connected pieces (slivers below ``min_block``
    samples merged), boundaries refined to their best-fit planes. Returns (n,) int block of each sample."""
    labels = blk.ncut_labels(spec, cell_size.astype(float), k, seed=seed)[cell_of_sample]
    labels = blk.connected_blocks(labels, grid.sample_id, min_size=min_block)
    planes = blk.interfaces(labels, grid.samples, grid.sample_id)
    labels = blk.refine_by_planes(labels, grid.samples, planes, reach=3.0 * grid.pitch)
    return blk.connected_blocks(labels, grid.sample_id, min_size=min_block)


def _slope_covers(found: dict[int, _Found], dgrids, params: Params, whole_pym: float,
                  reach: float) -> dict[int, _Found]:
    """The covers again with the slope-aware candidate test (not in the paper), on the block sets of the
    cluster counts that gave the strict covers (the others gave nothing worth keeping).

    The point is fewer parts: up to 4 (the strict covers have the rest), with a short CP-SAT time limit
    (with many alike slope-aware parts, proving that a part count has no cover is slow); a block set of
    more than SLOPE_MAX_BLOCKS blocks is not tried (a <= 4-part cover of it would need candidates spanning
    many blocks; on a spool of 26-30 NCut blocks that cost ~70 s of proofs for no alternative)."""
    out: dict[int, _Found] = {}
    sparams = replace(params, time_limit_s=min(params.time_limit_s, 1.0),
                      max_parts=min(params.max_parts, max(found), 4))
    for labels, cands, k in {id(f.labels): (f.labels, f.cands, f.k) for f in found.values()}.values():
        if cands.members.shape[1] > SLOPE_MAX_BLOCKS:
            continue
        scands = _slope_candidates(cands, *candidate_slope_pym(dgrids, labels, cands.members, cands.pym_all,
                                                               reach=reach))
        covers, y = _covers_with_threshold(scands, sparams, whole_pym, beyond_cap=False)
        _keep_least_waste(out, covers, scands, y, labels, k)
    return out


def _covers_with_threshold(cands, params: Params, whole_pym: float, *, mode: CoverMode = CoverMode.EXACT,
                           beyond_cap: bool = True):
    """§5: y* from 0.95 down by 0.05 until a cover exists (or a fixed ``--threshold``).

    beyond_cap : when no cover within ``max_parts`` exists even at the last threshold, take the
        least-parts cover beyond the cap (the paper's covers must answer; the slope-aware covers, whose
        only point is fewer parts, need not)
    """
    if params.threshold is not None:
        thresholds = [params.threshold]
    else:
        thresholds = [round(0.95 - 0.05 * i, 2) for i in range(19)]
        thresholds = [y for y in thresholds if y >= min(whole_pym, 0.5) - 1e-9] or [0.5]
    singles = cands.members.sum(axis=1) == 1
    for i, y in enumerate(thresholds):
        last = i == len(thresholds) - 1
        ok = cands.pym >= y - 1e-12
        if last:
            ok |= singles  # each block is a candidate by design: a cover always exists at the end
        idx = np.flatnonzero(ok)
        covers = solve_covers(cands.members[idx], cands.waste[idx], max_parts=params.max_parts,
                              mode=mode, time_limit_s=params.time_limit_s, seed=params.seed)
        if not covers and last and beyond_cap:
            # more blocks than --max-parts and no merge passes: the least-parts cover beyond the cap
            B = cands.members.shape[1]
            covers = solve_covers(cands.members[idx], cands.waste[idx], max_parts=B, mode=mode,
                                  time_limit_s=params.time_limit_s, seed=params.seed, first_only=True)
        if covers:
            return [type(c)(part_count=c.part_count, chosen=idx[c.chosen], waste=c.waste, status=c.status)
                    for c in covers], y
    return [], None


def _overlap_covers(cands: Candidates, params: Params, whole_pym: float, profiles, graph):
    """§4.4 overlapping covers with their shared blocks given to one part each (:mod:`.overlap`).

    Returns (covers, candidates, y): the covers index the returned candidates (``cands`` with the
    resolved parts appended); a cover whose parts cannot all stay connected is dropped.
    """
    covers, y = _covers_with_threshold(cands, params, whole_pym, mode=CoverMode.OVERLAP)
    out = []
    for c in covers:
        r = resolve_overlap(cands.members[c.chosen], profiles, graph)
        if r is None:
            continue
        cands, idx = with_resolved(cands, r)
        out.append(Cover(part_count=c.part_count, chosen=idx, waste=int(r.waste.sum()), status=c.status,
                         shared=r.shared))
    return out, cands, y


def _keep_least_waste(found: dict[int, _Found], covers, cands, y, labels, k) -> None:
    """Keep, per part count, the cover with the least waste over all cluster counts (§4.4)."""
    for cov in covers:
        prev = found.get(cov.part_count)
        if prev is None or cov.waste < prev.cover.waste:
            found[cov.part_count] = _Found(cov, labels, cands, k, y)


def _slope_candidates(cands: Candidates, s_pym: np.ndarray, s_def: np.ndarray) -> Candidates:
    """Candidates scored by the better of strict and slope-aware pyramidality; waste = slope deficit."""
    pym_all = np.fmax(cands.pym_all, s_pym)
    filled = np.where(np.isnan(pym_all), -np.inf, pym_all)
    up_index = filled.argmax(axis=1)
    s_waste = np.where(s_def >= 0, s_def, np.iinfo(np.int64).max).min(axis=1)
    return Candidates(members=cands.members, pym=filled[np.arange(len(filled)), up_index], up_index=up_index,
                      waste=np.minimum(cands.waste, s_waste), pym_all=pym_all)


