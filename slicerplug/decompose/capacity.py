"""§4.1 Bases and base capacity, eq. (1): capacity(g) = pam(g, S) / part#(g, S).

For one up-vector ``u`` the shape is rasterised with axis 0 along ``u`` (:class:`DirectionGrid`).
A *base* perpendicular to ``u`` is a connected region of one slice (a chord in 2D, a connected
slice region in 3D), so every base cuts the shape completely, as §4.1 requires.

The maximal pyramidal part on base ``g`` along ``u`` is, column by column, the run of occupied cells
from ``g`` up to the first empty cell; along ``-u`` the run down to the first empty cell. Their
union is therefore exactly the set of *column runs* (maximal vertical segments of the shape) that
cross ``g``, and

- ``pam(g)`` = total length of the runs crossing ``g`` (area / volume in cells);
- ``part#(g)`` = the (one or two) non-empty pyramidal parts + the connected components of the
  shape minus those runs, counted on the run adjacency graph (runs in neighbouring columns that
  overlap are connected).

Bases crossing the same set of runs have the same capacity; the component count is computed once
per distinct run set (Zobrist hashing), which is what makes this stage cheap.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

from ..geometry.grid import DirectionGrid


@dataclass(frozen=True)
class DirectionBases:
    """Bases of one direction grid and their capacities.

    cell_base : (H, ...) int32 — base id of each rotated cell, -1 outside
    cell_run : (H, ...) int32 — column-run id of each cell, -1 outside
    base_row : (nb,) int — slice index (along up) of each base
    pam : (nb,) float — eq. (1) numerator, in cells
    part_count : (nb,) int — eq. (1) denominator
    capacity : (nb,) float
    run_bottom, run_top : (nr,) int — first / last row of each run
    """

    cell_base: np.ndarray
    cell_run: np.ndarray
    base_row: np.ndarray
    pam: np.ndarray
    part_count: np.ndarray
    capacity: np.ndarray
    run_bottom: np.ndarray
    run_top: np.ndarray

    @property
    def n_bases(self) -> int:
        return len(self.base_row)


def column_runs(occ: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Label maximal runs of occupied cells along axis 0.

    occ : (H, ...) bool. Returns cell_run : (H, ...) int32 (-1 outside), run_bottom, run_top : (nr,).
    """
    H = occ.shape[0]
    occT = np.ascontiguousarray(occ.reshape(H, -1).T)  # (C, H): each column contiguous
    prev = np.zeros_like(occT)
    prev[:, 1:] = occT[:, :-1]
    starts = occT & ~prev
    run_T = np.cumsum(starts.ravel()) - 1
    run_T = np.where(occT.ravel(), run_T, -1).astype(np.int32)
    rows = np.tile(np.arange(H), occT.shape[0])
    occ_flat = occT.ravel()
    nr = int(starts.sum())
    run_bottom = np.full(nr, H, dtype=np.int64)
    run_top = np.full(nr, -1, dtype=np.int64)
    np.minimum.at(run_bottom, run_T[occ_flat], rows[occ_flat])
    np.maximum.at(run_top, run_T[occ_flat], rows[occ_flat])
    cell_run = run_T.reshape(occT.shape).T.reshape(occ.shape)
    return np.ascontiguousarray(cell_run), run_bottom, run_top


def slice_components(occ: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Connected regions of each slice perpendicular to axis 0 (face connectivity).

    Returns cell_base : (H, ...) int32 (-1 outside) and base_row : (nb,).
    """
    d = occ.ndim
    structure = np.zeros((3,) * d, dtype=bool)
    centre = (1,) * d
    structure[centre] = True
    for a in range(1, d):
        for s in (0, 2):
            idx = list(centre)
            idx[a] = s
            structure[tuple(idx)] = True
    labels, nb = ndimage.label(occ, structure=structure)
    cell_base = labels.astype(np.int32) - 1
    rows = np.broadcast_to(np.arange(occ.shape[0]).reshape((-1,) + (1,) * (d - 1)), occ.shape)
    base_row = np.zeros(nb, dtype=np.int64)
    base_row[cell_base[occ]] = rows[occ]
    return cell_base, base_row


def run_graph_edges(occ: np.ndarray, cell_run: np.ndarray) -> np.ndarray:
    """Edges (e, 2) between runs of face-adjacent cells in neighbouring columns."""
    edges = []
    for a in range(1, occ.ndim):
        lo = [slice(None)] * occ.ndim
        hi = [slice(None)] * occ.ndim
        lo[a] = slice(0, -1)
        hi[a] = slice(1, None)
        both = occ[tuple(lo)] & occ[tuple(hi)]
        edges.append(np.stack([cell_run[tuple(lo)][both], cell_run[tuple(hi)][both]], axis=1))
    e = np.concatenate(edges) if edges else np.zeros((0, 2), dtype=np.int32)
    # unique rows via one int64 key (same rows, same lexicographic order as np.unique(axis=0), ~10x faster)
    nr = int(cell_run.max()) + 1 if cell_run.size else 1
    key = np.unique(e[:, 0].astype(np.int64) * nr + e[:, 1])
    return np.stack([key // nr, key % nr], axis=1).astype(e.dtype)


def direction_bases(dgrid: DirectionGrid, *, min_region: float = 0.005, seed: int = 0) -> DirectionBases:
    """Bases perpendicular to ``dgrid.up`` with their capacity, eq. (1).

    min_region : remainder regions smaller than this fraction of the shape are raster slivers (the
    staircase of a slanted boundary) and do not count in part#.
    """
    occ = dgrid.occ
    if not occ.any():
        raise ValueError("direction grid is empty")
    return _direction_bases_impl(occ, min_region=min_region, seed=seed)


def _direction_bases_impl(occ: np.ndarray, *, min_region: float, seed: int) -> DirectionBases:
    cell_run, run_bottom, run_top = column_runs(occ)
    cell_base, base_row = slice_components(occ)
    nb, nr = len(base_row), len(run_bottom)
    run_len = (run_top - run_bottom + 1).astype(np.float64)
    # unique (base, run) incidences
    pair = np.unique(cell_base[occ].astype(np.int64) * nr + cell_run[occ])
    p_base, p_run = pair // nr, pair % nr
    pam = np.bincount(p_base, weights=run_len[p_run], minlength=nb)
    up_part = np.zeros(nb, dtype=bool)
    down_part = np.zeros(nb, dtype=bool)
    np.logical_or.at(up_part, p_base, run_top[p_run] > base_row[p_base])
    np.logical_or.at(down_part, p_base, run_bottom[p_run] < base_row[p_base])
    n_pyr = np.maximum(up_part.astype(int) + down_part.astype(int), 1)
    # Remainder components, once per distinct run set.
    rng = np.random.default_rng(seed)
    zob = rng.integers(1, 2**62, size=nr, dtype=np.int64)
    starts = np.searchsorted(p_base, np.arange(nb))
    sig = np.bitwise_xor.reduceat(zob[p_run], starts)
    n_runs_in = np.diff(np.append(starts, len(p_base)))
    _, first, inv = np.unique(sig, return_index=True, return_inverse=True)
    edges = run_graph_edges(occ, cell_run)
    min_cells = max(min_region * float(run_len.sum()), 2.0)
    remainder = _remainder_components(first, starts, n_runs_in, p_run, edges, run_len, nr, min_cells)
    part_count = n_pyr + remainder[inv.ravel()]
    capacity = pam / part_count
    return DirectionBases(cell_base=cell_base, cell_run=cell_run, base_row=base_row, pam=pam,
                          part_count=part_count, capacity=capacity, run_bottom=run_bottom,
                          run_top=run_top)


def _remainder_components(first, starts, n_runs_in, p_run, edges, run_len, nr, min_cells,
                          *, chunk_nodes: int = 2_000_000) -> np.ndarray:
    """Regions left when each distinct run set is removed, all sets in one graph per chunk.

    Every run set gets its own copy of the run graph (without its removed runs' edges); the copies
    are disjoint, so one ``connected_components`` call labels them all. The copies' edges are laid out
    as a CSR matrix directly (rows already in order), in 32-bit indices: half the time of building them
    as COO (on helix's and spice_bracket's 64 directions, ~200 run sets x 4500 runs each: 4.4 -> 2.5 s).
    """
    n_sets = len(first)
    out = np.zeros(n_sets, dtype=np.int64)
    per_chunk = max(1, chunk_nodes // max(nr, 1))
    index = np.int32 if per_chunk * max(nr, len(edges)) < 2**31 - 1 else np.int64  # nodes and edges per chunk
    order = np.argsort(edges[:, 0], kind="stable")  # edges by their first run: the copies' rows come sorted
    e0, e1 = edges[order, 0].astype(index), edges[order, 1].astype(index)
    for s0 in range(0, n_sets, per_chunk):
        sets = first[s0:s0 + per_chunk]
        q = len(sets)
        removed = np.zeros((q, nr), dtype=bool)
        lens = n_runs_in[sets]
        owner = np.repeat(np.arange(q), lens)
        idx = np.concatenate([p_run[starts[b]:starts[b] + n_runs_in[b]] for b in sets])
        removed[owner, idx] = True
        keep = ~(removed[:, e0] | removed[:, e1])  # (q, E)
        first_node = (np.arange(q, dtype=index) * index(nr))[:, None]  # copy i's runs: i * nr + run
        rows, cols = (first_node + e0)[keep], (first_node + e1)[keep]  # sorted by row
        indptr = np.zeros(q * nr + 1, dtype=index)
        np.cumsum(np.bincount(rows, minlength=q * nr), out=indptr[1:])
        g = csr_matrix((np.ones(len(rows), dtype=np.int8), cols, indptr), shape=(q * nr, q * nr))
        _, comp = connected_components(g, directed=False)
        alive = ~removed.ravel()
        size = np.bincount(comp[alive], weights=np.tile(run_len, q)[alive], minlength=comp.max() + 1)
        big = size >= min_cells
        # component -> its copy (set) index
        comp_set = np.zeros(comp.max() + 1, dtype=np.int64)
        comp_set[comp] = np.repeat(np.arange(q), nr)
        out[s0:s0 + q] = np.bincount(comp_set[big], minlength=q)
    return out
