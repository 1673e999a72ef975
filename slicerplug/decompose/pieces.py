"""Connected pieces of labelled samples on the base grid (face adjacency).

Used where a set of samples must become solids one can print: the BSP search's pieces and atoms
(:mod:`.bsp`) and the sides of planar cuts and pairs of cuts (:mod:`.solutions`), where a side holding
several solids is that many parts.
"""
from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from ..geometry.grid import BaseGrid
from .blocks import neighbour_pairs

__all__ = ["components", "grid_pairs", "join_islands", "split_components"]


def grid_pairs(grid: BaseGrid) -> np.ndarray:
    """(e, 2) int64 face-adjacent sample pairs of the base grid."""
    return neighbour_pairs(grid.sample_id).astype(np.int64)


def components(labels: np.ndarray, pairs: np.ndarray, *, min_size: int) -> np.ndarray:
    """Split each label (n,) int (-1: not in play) into connected components; components smaller than
    ``min_size`` join the component they touch most (if they touch any). Returns (n,) int, -1 kept."""
    n = len(labels)
    a, b = pairs[:, 0], pairs[:, 1]
    same = (labels[a] == labels[b]) & (labels[a] >= 0)
    g = coo_matrix((np.ones(int(same.sum()), dtype=np.int8), (a[same], b[same])), shape=(n, n))
    _, comp = connected_components(g, directed=False)
    comp = np.where(labels >= 0, comp, -1)
    for _ in range(8):  # tiny components: into the neighbour they touch most (a few rounds)
        size = np.bincount(comp[comp >= 0], minlength=n)
        small = (size > 0) & (size < min_size)
        if not small.any():
            break
        ca, cb = comp[a], comp[b]
        live = (ca >= 0) & (cb >= 0) & (ca != cb)
        src = np.concatenate([ca[live], cb[live]])
        dst = np.concatenate([cb[live], ca[live]])
        pick = small[src] & ~small[dst]
        if not pick.any():
            pick = small[src] & (size[dst] > size[src])
        if not pick.any():
            break
        key = src[pick] * n + dst[pick]
        uk, cnt = np.unique(key, return_counts=True)
        s_u, d_u = uk // n, uk % n
        order = np.lexsort((-cnt, s_u))  # per source, the most-touched neighbour first
        s_u, d_u = s_u[order], d_u[order]
        first = np.r_[True, s_u[1:] != s_u[:-1]]
        remap = np.arange(n)
        remap[s_u[first]] = d_u[first]
        comp = np.where(comp >= 0, remap[np.maximum(comp, 0)], -1)
    _, dense = np.unique(comp, return_inverse=True)
    dense = dense.reshape(-1)
    return np.where(comp >= 0, dense - (1 if (comp < 0).any() else 0), -1)


def join_islands(atom_of: np.ndarray, samples: np.ndarray, *, min_size: int) -> np.ndarray:
    """Atoms still smaller than ``min_size`` after :func:`components` share no face with any other atom
    (islands of the voxel grid: hooves or ears thinner than a voxel); each joins the atom of the nearest
    sample outside it. Left alone, every cover had to take each island as a part of its own (a cow's
    8-part cover was 3 parts and five 1-2 voxel islands, which the exact cut then drops)."""
    size = np.bincount(atom_of, minlength=int(atom_of.max()) + 1)
    small = np.flatnonzero(size < min_size)
    if len(small) == 0 or len(small) == len(size):
        return atom_of
    keep = ~np.isin(atom_of, small)
    tree = cKDTree(samples[keep])
    lost = np.flatnonzero(~keep)
    _, j = tree.query(samples[lost], k=1)
    out = atom_of.copy()
    out[lost] = atom_of[np.flatnonzero(keep)[j]]
    _, dense = np.unique(out, return_inverse=True)
    return dense.reshape(-1).astype(atom_of.dtype)


def split_components(grid: BaseGrid, labels: np.ndarray, *, min_fraction: float = 0.004) -> np.ndarray:
    """Each label (n,) int split into its face-connected pieces on the base grid: (n,) int, dense from 0,
    pieces ordered by their label then their lowest sample. Pieces below ``min_fraction`` of the samples
    join the piece they touch most, islands that touch none the nearest piece (:func:`join_islands`): a
    plane through a coil or a table's legs leaves several solids on one side, each a piece to print and
    glue, where a voxel-thin island is not."""
    min_size = max(int(min_fraction * grid.n), 4)
    comp = join_islands(components(np.asarray(labels), grid_pairs(grid), min_size=min_size), grid.samples,
                         min_size=min_size)
    first = np.full(int(comp.max()) + 1, grid.n, dtype=np.int64)
    np.minimum.at(first, comp, np.arange(grid.n))
    order = np.lexsort((first, np.asarray(labels)[first]))
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    return rank[comp].astype(np.int32)
