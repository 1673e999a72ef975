"""§4.1 Base voting, vote sharpening and cell formation.

Voting: along up-vector ``u`` a point votes for the highest-capacity base below it whose maximal
pyramidal part contains it, i.e. among the bases crossing its column run between the run's bottom
and the point. Ties (a slab ``A`` of equal-capacity bases) follow the paper's median rule: a point
above the median base of ``A`` votes for the median, otherwise for the lowest base of ``A``.
Along ``-u`` the same holds with the run's top. All of it is vectorised: a segmented running
maximum over the cells of each column run (integer keys ``run * K + rank``).

Sharpening: per base direction (the two up-vectors of an axis) the variance of the vote counts over
its bases is compared with that of a hypothesised distribution — the ``2n`` votes spread evenly over
``nb = n // 100`` of its bases; below it, both columns are zeroed. Otherwise bases receiving fewer
votes than the average of the voted bases are dropped. "Zeroed" is ``-1`` here.

Cells: samples with identical rows of the sharpened vote matrix.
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


def sharpen(votes: np.ndarray, n_bases: np.ndarray, *, n_samples: int) -> np.ndarray:
    """Vote sharpening (§4.1) of a vote matrix.

    votes : (n, 2m) int — local base ids per up-vector; columns 2j and 2j+1 are the two up-vectors
    of base direction j and index the same bases. n_bases : (m,) bases per direction.
    Returns a copy with dropped entries set to -1.
    """
    out = votes.copy()
    nb_hyp = max(n_samples // 100, 1)
    for j in range(votes.shape[1] // 2):
        cols = votes[:, 2 * j:2 * j + 2]
        N = int(n_bases[j])
        counts = np.bincount(cols[cols >= 0].ravel(), minlength=N).astype(float)
        total = counts.sum()
        if N <= nb_hyp or total == 0:
            var_hyp = 0.0
        else:
            mean = total / N
            per = total / nb_hyp
            var_hyp = (nb_hyp * per**2) / N - mean**2
        if counts.var() < var_hyp:
            out[:, 2 * j:2 * j + 2] = -1
            continue
        voted = counts[counts > 0]
        weak = counts < voted.mean()
        sub = out[:, 2 * j:2 * j + 2]
        sub[(sub >= 0) & weak[np.maximum(sub, 0)]] = -1
    return out


def decisive_directions(votes: np.ndarray, k: int) -> np.ndarray:
    """The ``k`` base directions whose (sharpened) votes concentrate on the fewest bases.

    Concentration is the effective number of voted bases, ``(sum c)^2 / sum c^2`` over the vote
    counts ``c`` of the direction's bases; directions zeroed by sharpening are never chosen.
    Returns the direction indices (j, columns 2j and 2j+1).
    """
    m = votes.shape[1] // 2
    eff = np.full(m, np.inf)
    for j in range(m):
        v = votes[:, 2 * j:2 * j + 2]
        v = v[v >= 0]
        if len(v) < 0.2 * len(votes):
            continue  # mostly dropped: no structure along this direction
        c = np.bincount(v).astype(float)
        eff[j] = c.sum() ** 2 / (c**2).sum()
    order = np.argsort(eff, kind="stable")
    return order[np.isfinite(eff[order])][:k]


def form_cells(votes: np.ndarray, *, directions: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Cells = samples with identical rows of the (sharpened) vote matrix.

    directions : optional base directions to compare rows on (see :func:`decisive_directions`);
    each cell's vote in every other column is then its samples' most common vote.
    votes : (n, 2m) int. Returns cell_of_sample : (n,) int and cell_votes : (c, 2m) int.
    """
    if directions is None:
        cell_votes, cell_of_sample = np.unique(votes, axis=0, return_inverse=True)
        return cell_of_sample.ravel(), cell_votes
    cols = np.sort(np.concatenate([2 * directions, 2 * directions + 1]))
    _, cell_of_sample = np.unique(votes[:, cols], axis=0, return_inverse=True)
    cell_of_sample = cell_of_sample.ravel()
    n_cells = int(cell_of_sample.max()) + 1
    cell_votes = np.empty((n_cells, votes.shape[1]), dtype=votes.dtype)
    for k in range(votes.shape[1]):
        v = votes[:, k].astype(np.int64) + 1  # -1 -> 0
        key = cell_of_sample.astype(np.int64) * (int(v.max()) + 1) + v
        uk, cnt = np.unique(key, return_counts=True)
        cell, vote = np.divmod(uk, int(v.max()) + 1)
        order = np.lexsort((-cnt, cell))
        first = order[np.unique(cell[order], return_index=True)[1]]
        cell_votes[cell[first], k] = vote[first] - 1
    return cell_of_sample, cell_votes
