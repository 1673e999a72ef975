"""§4.1 Base voting, vote sharpening and cell formation.

Voting: along up-vector ``u`` a point votes for the highest-capacity base below it whose maximal
pyramidal part contains it, i.e. among the bases crossing its column run between the run's bottom
and the point. Ties (a slab ``A`` of equal-capacity bases) follow the paper's median rule: a point
above the median base of ``A`` votes for the median, otherwise for the lowest base of ``A``.
Along ``-u`` the same holds with the run's top. All of it is vectorised: a segmented running
maximum over the cells of each column run (integer keys ``run * K + rank``).

Sharpening, the paper's way and why not here. §4.1/§5: a base direction is zeroed when the variance
of its bases' vote counts ``c`` is below that of a hypothesised distribution, the votes spread evenly
over ``nb = n // 100`` bases. With ``N`` bases and ``T = sum c`` votes, ``var(c) = sum c^2 / N - (T/N)^2``
and the hypothesis has ``sum c^2 = T^2 / nb``, so the test is exactly

    zero direction j  <=>  n_eff_j = T^2 / sum c^2  >  nb = n / 100,

a threshold on the effective number of voted bases (:func:`effective_bases`). On our vote matrices
``n_eff`` is 3.6-31 for every direction (2D star, H, house, mushroom, cross at n = 5000 and 10000;
3D ``examples/mushroom.stl``, 64 axes: 3.5 and up), far below 50 (n = 5000) or 100 (n = 10000): the
test zeroes 0 of 36 directions in 2D and 0 of 64 on the mushroom, and because ``nb`` grows with ``n``
it can only zero fewer as the sampling gets finer — the opposite of the paper's statement that the
number of cells does not grow with ``n``. The base test ("fewer votes than the average") then
keeps 6-12 bases per column, and the intersection of 72 such partitions is the samples themselves
(4705 cells of 4998 samples on the star, 9950 of 10002 on an H, 10378 of 10378 on the mushroom).

What is used instead (:func:`sharpen`), keeping the paper's two tests and their statistic:

- direction test: the same ``n_eff``, but a fixed budget — the ``directions`` (4) directions with
  the fewest effective bases are kept;
- base test: the paper's "below the average" plus a floor of ``min_share`` (10 %) of the samples:
  on a raster a slowly growing capacity makes every point vote for the slice it sits on, so many
  slices get 3-8 % of the votes each without being bases of large parts.

Measured (``python benchmarks/decomposition_2pd.py --cells --cases3d 10``; the 40 2D 2PD shapes at
n = 5000 and 10000, the first 10 3D ones at 10000 and 20000): see benchmarks/RESULTS.md, 2PD
section. In short, 2D: 52-264 cells (at most 5.3 % of the samples), cells(2n)/cells(n) median
1.02 and within 30 % on 26 of 40 shapes; the rest move by up to 2x because a kept direction trades
places with another of nearly the same ``n_eff`` at the other n. Keeping no two directions within
15 degrees (``axes``, ``min_angle_deg``) makes that 31 of 40 but costs 2PD covers (a near-parallel
pair is sometimes the one that finds the cut), so it is off by default. Cells without an interior
sample (raster slivers) merged into their neighbours: 35-90 cells, but the median ratio rises to
1.14 (a strip two samples thick at n is three at 2n), so not used.
``sharpen(..., directions=None)`` is the paper's literal test.

Cells: samples with identical rows of the sharpened vote matrix (§4.1 "Cell formation").
"""
from __future__ import annotations

import numpy as np

from ..geometry.grid import DirectionGrid
from .capacity import DirectionBases


def _segmented_vote(run: np.ndarray, rank: np.ndarray, height: np.ndarray, n_rank: int) -> np.ndarray:
    """Position of the voted base for each element of a run-major sequence.

    run : (c,) int, non-decreasing; rank : (c,) int capacity rank; height : (c,) increasing within
    each run (position along the up-vector). Returns (c,) int positions into the sequence.

    For element ``i`` the top capacity ``M`` is the maximum over the bases below it in its run.
    The tie set ``A`` holds the bases of capacity ``M`` from its first occurrence up to the end of
    the slab: when the point itself lies on a base of capacity ``M`` the slab continues above it.
    """
    key = run.astype(np.int64) * n_rank + rank
    pm = np.maximum.accumulate(key)
    eq = key == pm
    csum = np.cumsum(eq)
    first = np.searchsorted(pm, pm, side="left")  # first element reaching the current maximum
    before = np.where(first > 0, csum[np.maximum(first - 1, 0)], 0)
    # end of the contiguous slab of equal keys that contains i (only when i itself is on the slab)
    idx = np.arange(len(key))
    new_block = np.ones(len(key), dtype=bool)
    new_block[1:] = ~(eq[1:] & eq[:-1] & (key[1:] == key[:-1]))
    block = np.cumsum(new_block) - 1
    block_end = np.zeros(block[-1] + 1, dtype=np.int64)
    np.maximum.at(block_end, block, idx)
    end = np.where(eq, block_end[block], idx)
    count = csum[end] - before
    true_pos = np.flatnonzero(eq)
    median = true_pos[before + (count + 1) // 2 - 1]
    return np.where(height[median] < height, median, first)


def cast_votes(dgrid: DirectionGrid, bases: DirectionBases, *,
               tie_tol: float = 0.03) -> tuple[np.ndarray, np.ndarray]:
    """Votes of every sample along ``dgrid.up`` and along ``-dgrid.up``.

    Capacities within a relative ``tie_tol`` of each other count as equal (log-spaced bins): on a
    raster, the exact ties of the continuous setting (the paper's slabs) become ±1-cell noise,
    which would otherwise scatter the votes of a slab over arbitrary rows.

    Returns (vote_up, vote_down) : (n,) int — local base ids (index into ``bases``).
    """
    occ = dgrid.occ
    H = occ.shape[0]
    cell_base_T = bases.cell_base.reshape(H, -1).T.ravel()
    cell_run_T = bases.cell_run.reshape(H, -1).T.ravel()
    rows_T = np.tile(np.arange(H), occ.reshape(H, -1).shape[1])
    keep = cell_run_T >= 0
    pos_T = np.flatnonzero(keep)
    run, base, row = cell_run_T[keep], cell_base_T[keep], rows_T[keep]
    quant = np.floor(np.log(np.maximum(bases.capacity, 1e-12)) / np.log1p(tie_tol)).astype(np.int64)
    _, rank_of_base = np.unique(quant, return_inverse=True)
    rank = rank_of_base.ravel()[base]
    n_rank = int(rank.max()) + 1
    up_pos = _segmented_vote(run, rank, row, n_rank)
    rev = slice(None, None, -1)
    down_pos_rev = _segmented_vote(run.max() - run[rev], rank[rev], -row[rev], n_rank)
    down_pos = (len(run) - 1 - down_pos_rev)[rev]
    vote_up_T = np.full(len(cell_run_T), -1, dtype=np.int32)
    vote_down_T = np.full(len(cell_run_T), -1, dtype=np.int32)
    vote_up_T[pos_T] = base[up_pos]
    vote_down_T[pos_T] = base[down_pos]
    # map the samples' cells (flat index in (H, C) layout) to the (C, H) layout
    C = len(cell_run_T) // H
    h, c = np.divmod(dgrid.sample_cell, C)
    t = c * H + h
    return vote_up_T[t], vote_down_T[t]


def effective_bases(votes: np.ndarray, n_bases: np.ndarray) -> np.ndarray:
    """Effective number of voted bases per base direction, ``(sum c)^2 / sum c^2``.

    votes : (n, 2m) int (-1 = no vote); n_bases : (m,) int. Returns (m,) float (inf where no votes).
    ``c`` are the vote counts of direction j's bases over both of its columns. The paper's variance
    test is a threshold on this number (see the module docstring).
    """
    m = votes.shape[1] // 2
    out = np.full(m, np.inf)
    for j in range(m):
        cols = votes[:, 2 * j:2 * j + 2]
        c = np.bincount(cols[cols >= 0].ravel(), minlength=int(n_bases[j])).astype(float)
        if c.sum() > 0:
            out[j] = c.sum() ** 2 / (c**2).sum()
    return out


def sharpen(votes: np.ndarray, n_bases: np.ndarray, *, n_samples: int, directions: int | None = 4,
            min_share: float = 0.1, axes: np.ndarray | None = None, min_angle_deg: float = 0.0) -> np.ndarray:
    """Vote sharpening (§4.1) of a vote matrix.

    votes : (n, 2m) int — local base ids per up-vector; columns 2j and 2j+1 are the two up-vectors
    of base direction j and index the same bases. n_bases : (m,) bases per direction.

    Direction test: ``directions`` = the number of base directions kept, those with the fewest
    effective voted bases (the highest vote variance); the others' two columns are zeroed. With
    ``axes`` : (m, d) the base directions' unit vectors, a direction within ``min_angle_deg`` of one
    already kept is skipped (two nearly parallel directions cut the shape into slivers between their
    nearly coincident base lines: cells that only the raster makes).
    ``directions=None`` is the paper's literal test (zero a direction whose variance is below that
    of ``2n`` votes spread evenly over ``n // 100`` bases, i.e. whose effective base count exceeds
    ``n // 100``); it zeroes nothing on our vote matrices, see the module docstring.

    Base test: in every kept column, a base is dropped when it receives fewer votes than the
    average of the voted bases of its direction (the paper's rule) or fewer than ``min_share`` of
    the ``n`` samples (a base that supports less than 5 % of the shape is no base of a *large*
    pyramidal part; without this floor the average of many tiny voted bases is so low that 8-12
    bases per column survive and every raster row they add splits cells).

    Returns (n, 2m) int, a copy with dropped entries set to -1.
    """
    n, K2 = votes.shape
    m = K2 // 2
    out = votes.copy()
    eff = effective_bases(votes, n_bases)
    if directions is None:
        nb_hyp = max(n_samples // 100, 1)
        keep_dir = (eff <= nb_hyp) | (n_bases <= nb_hyp)
    else:
        keep_dir = np.zeros(m, dtype=bool)
        cos_max = np.cos(np.radians(min_angle_deg))
        chosen: list[int] = []
        for j in np.argsort(eff, kind="stable"):
            if len(chosen) == directions or not np.isfinite(eff[j]):
                break
            if axes is not None and chosen and (np.abs(axes[chosen] @ axes[j]) > cos_max).any():
                continue
            chosen.append(int(j))
        keep_dir[chosen] = True
    for j in range(m):
        sub = out[:, 2 * j:2 * j + 2]
        if not keep_dir[j]:
            sub[:] = -1
            continue
        counts = np.bincount(sub[sub >= 0].ravel(), minlength=int(n_bases[j])).astype(float)
        voted = counts[counts > 0]
        if len(voted) == 0:
            continue
        weak = (counts < voted.mean()) | (counts < min_share * n)
        sub[(sub >= 0) & weak[np.maximum(sub, 0)]] = -1
    return out


def kept_base_parts(dgrid: DirectionGrid, bases: DirectionBases, kept_up: np.ndarray,
                    kept_down: np.ndarray) -> np.ndarray:
    """The maximal pyramidal part (§4.1) of every kept base of one direction, as sample masks.

    kept_up, kept_down : (q_u,), (q_d,) base ids that survive sharpening along ``dgrid.up`` / ``-up``.
    The maximal pyramidal part of base ``g`` along ``u`` is, in every column run crossing ``g``, the
    cells from ``g`` up (along ``-u``: down). Returns (q_u + q_d, n) bool.
    """
    H = dgrid.occ.shape[0]
    C = dgrid.occ[0].size
    cell_run = bases.cell_run.reshape(H, -1)
    cell_base = bases.cell_base.reshape(H, -1)
    s_row, s_col = np.divmod(dgrid.sample_cell, C)
    s_run = cell_run[s_row, s_col]
    occ = cell_base >= 0
    nr = len(bases.run_bottom)
    pair = np.unique(cell_base[occ].astype(np.int64) * nr + cell_run[occ])
    p_base, p_run = pair // nr, pair % nr
    out = np.zeros((len(kept_up) + len(kept_down), len(s_run)), dtype=bool)
    crosses = np.zeros(nr + 1, dtype=bool)  # index nr: samples outside every run (none expected)
    s_run = np.where(s_run >= 0, s_run, nr)
    for i, (g, up) in enumerate([(g, True) for g in kept_up] + [(g, False) for g in kept_down]):
        crosses[:] = False
        crosses[p_run[p_base == g]] = True
        row = bases.base_row[g]
        out[i] = crosses[s_run] & ((s_row >= row) if up else (s_row <= row))
    return out


def form_cells(votes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Cells = samples with identical rows of the (sharpened) vote matrix (§4.1 "Cell formation").

    votes : (n, 2m) int. Returns cell_of_sample : (n,) int and cell_votes : (c, 2m) int, the distinct rows
    in lexicographic order (as ``np.unique(votes, axis=0, return_inverse=True)`` gives them).
    """
    votes = np.asarray(votes)
    if votes.ndim != 2 or not np.issubdtype(votes.dtype, np.integer):
        raise ValueError(f"votes must be an (n, 2m) integer array, got {votes.dtype} of shape {votes.shape}")
    return _form_cells_impl(votes)


def _row_hash(votes: np.ndarray) -> np.ndarray:
    """(n,) int64: each row's dot product with fixed random odd multipliers, wrapping modulo 2^64."""
    mult = np.random.default_rng(0).integers(1, 2**62, size=votes.shape[1], dtype=np.int64) | 1
    return (votes.astype(np.int64) * mult).sum(axis=1)


def _form_cells_impl(votes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The rows grouped by a hash of each (one integer sort, not a sort of rows), then checked equal
    within each group; the few distinct rows are then put in lexicographic order. Where two distinct rows
    share a hash it falls back to ``np.unique`` on the rows. Same result either way; 4-5x
    faster than ``np.unique(axis=0)`` on random 5000 x 72 and 10 000 x 128 matrices of 300 and 2000
    distinct rows (51 -> 10 ms, 128 -> 25 ms)."""
    if votes.size:
        _, first, group = np.unique(_row_hash(votes), return_index=True, return_inverse=True)
        reps = votes[first]
        if (reps[group] == votes).all():  # no two distinct rows share a hash
            order = np.lexsort(reps.T[::-1])  # column 0 the primary key
            rank = np.empty_like(order)
            rank[order] = np.arange(len(order))
            return rank[group.ravel()], reps[order]
    cell_votes, cell_of_sample = np.unique(votes, axis=0, return_inverse=True)  # empty, or a hash collision
    return cell_of_sample.ravel(), cell_votes


