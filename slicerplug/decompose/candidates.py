"""§4.3 Candidate pyramidal parts: block graph, traversal by size, pyramidality eq. (3)–(4).

Pyramidality of a part ``P`` along ``u`` (eq. 4) is measured on the rotated raster of ``u``: the
projected region spans, in every column that ``P`` occupies, from the base plane through ``P``'s
lowest cell up to ``P``'s top cell; the deficit is the projected region minus ``P``'s cells.
``pym*(P) = max_u pym(P, u)`` (eq. 3) over the part's candidate up-vectors.

On the raster a flat base face is jagged by one cell, so a column whose lowest cell lies one row
above the base plane is not counted as deficit (a one-cell grace; the fine-grid check in the tests
and benchmarks uses the exact geometry).

Per direction we keep, for every block, its lowest and highest row in each column and its cell
count; a union of blocks is then an elementwise max/min over its members, evaluated for all parts
of one size at once.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry.grid import DirectionGrid


@dataclass(frozen=True)
class BlockProfiles:
    """Per-direction column profiles of every block.

    top[j] : (B, C_j) int32 highest row of block b in column c (-1 if absent)
    bottom[j] : (B, C_j) int32 lowest row (H_j if absent)
    count[j] : (B,) int cells of block b in direction grid j
    height[j] : int H_j
    """

    top: list[np.ndarray]
    bottom: list[np.ndarray]
    count: list[np.ndarray]
    height: list[int]

    @property
    def n_blocks(self) -> int:
        return self.top[0].shape[0]


def block_profiles(dgrids: list[DirectionGrid], block_of_sample: np.ndarray, n_blocks: int) -> BlockProfiles:
    """Column profiles of blocks in each direction grid (one grid per base direction).

    Only columns that the shape occupies are kept (a rotated bounding box is mostly empty).
    """
    tops, bottoms, counts, heights = [], [], [], []
    for dg in dgrids:
        cs = dg.cell_sample
        H = cs.shape[0]
        flat = cs.reshape(H, -1)
        used = np.flatnonzero((flat >= 0).any(axis=0))
        flat = flat[:, used]
        C = flat.shape[1]
        rows, cols = np.nonzero(flat >= 0)
        blk = block_of_sample[flat[rows, cols]]
        key = blk.astype(np.int64) * C + cols
        top = np.full(n_blocks * C, -1, dtype=np.int16)
        bottom = np.full(n_blocks * C, H, dtype=np.int16)
        np.maximum.at(top, key, rows.astype(np.int16))
        np.minimum.at(bottom, key, rows.astype(np.int16))
        tops.append(top.reshape(n_blocks, C))
        bottoms.append(bottom.reshape(n_blocks, C))
        counts.append(np.bincount(blk, minlength=n_blocks))
        heights.append(H)
    return BlockProfiles(top=tops, bottom=bottoms, count=counts, height=heights)


def part_pyramidality(profiles: BlockProfiles, members: np.ndarray, *, active: np.ndarray | None = None,
                      chunk: int = 512) -> tuple[np.ndarray, np.ndarray]:
    """pym and deficit of unions of blocks along every up-vector (eq. 4).

    members : (p, s) int block indices of each part (all parts of one size s) or (p, B) bool.
    active : (p, 2m) bool — evaluate only these (part, up) pairs (others get pym 0, deficit -1).
    Returns pym : (p, 2m) float and deficit : (p, 2m) int (cells); column 2j is up-vector ``+u_j``
    of direction grid j, column 2j+1 is ``-u_j``.
    """
    members = np.asarray(members)
    if members.dtype == bool:
        sizes = members.sum(axis=1)
        if len(sizes) and not (sizes == sizes[0]).all():
            raise ValueError("boolean members must all have the same size")
        members = np.nonzero(members)[1].reshape(len(members), -1)
    p = len(members)
    m = len(profiles.top)
    if active is None:
        active = np.ones((p, 2 * m), dtype=bool)
    pym = np.zeros((p, 2 * m))
    deficit = np.full((p, 2 * m), -1, dtype=np.int64)
    for j in range(m):
        rows_j = np.flatnonzero(active[:, 2 * j] | active[:, 2 * j + 1])
        if len(rows_j) == 0:
            continue
        top_b, bot_b, cnt_b, H = profiles.top[j], profiles.bottom[j], profiles.count[j], profiles.height[j]
        for s in range(0, len(rows_j), chunk):
            r = rows_j[s:s + chunk]
            mem = members[r]  # (q, s)
            top = top_b[mem].max(axis=1).astype(np.int32)  # (q, C)
            bot = bot_b[mem].min(axis=1).astype(np.int32)
            present = top >= 0
            count = cnt_b[mem].sum(axis=1)
            h_lo = np.where(present, bot, H).min(axis=1)
            h_hi = np.where(present, top, -1).max(axis=1)
            # one-cell grace at the base: a raster of a flat face is jagged by +-1 cell
            base_up = np.minimum(bot, h_lo[:, None] + 1)
            base_dn = np.maximum(top, h_hi[:, None] - 1)
            proj_up = np.where(present, top - base_up + 1, 0).sum(axis=1)
            proj_dn = np.where(present, base_dn - bot + 1, 0).sum(axis=1)
            for col, proj in ((2 * j, proj_up), (2 * j + 1, proj_dn)):
                d = np.maximum(proj - count, 0)
                deficit[r, col] = d
                pym[r, col] = 1.0 - d / np.maximum(proj, 1)
    return pym, deficit


def block_up_vectors(block_of_sample: np.ndarray, base_parts: np.ndarray, part_column: np.ndarray,
                     n_blocks: int, n_ups: int, *, min_share: float = 0.6) -> np.ndarray:
    """Candidate up-vectors of every block (§4.2 end, §4.3).

    block_of_sample : (n,) int; base_parts : (q, n) bool — the maximal pyramidal part of every base
    that survives sharpening (:func:`~.voting.kept_base_parts`); part_column : (q,) int its up-vector.
    A block carries up-vector k when one kept base along k has a maximal pyramidal part holding at
    least ``min_share`` of the block's samples: the block then lies in one large pyramidal part along
    k, and so can join its neighbours in a candidate part along k.

    The paper's set is the union of its cells' up-vectors (those whose vote survives sharpening);
    every sample votes along every up-vector for *some* base whose maximal part contains it, so that
    union holds nearly every up-vector of every block (measured: 98-100 %) and prunes nothing. A
    block that no up-vector reaches ``min_share`` for keeps its best-covered up-vector(s).
    Returns (B, 2m) bool.
    """
    size = np.maximum(np.bincount(block_of_sample, minlength=n_blocks), 1).astype(np.float32)
    onehot = np.zeros((len(block_of_sample), n_blocks), dtype=np.float32)
    onehot[np.arange(len(block_of_sample)), block_of_sample] = 1.0
    share = (base_parts.astype(np.float32) @ onehot) / size  # (q, B)
    best = np.zeros((n_ups, n_blocks), dtype=np.float32)
    np.maximum.at(best, part_column, share)
    best = best.T
    ups = best >= min_share
    weak = ~ups.any(axis=1)
    ups[weak] = best[weak] >= best[weak].max(axis=1, keepdims=True) - 1e-6
    return ups


class BlockGraph:
    """Blocks as nodes, an edge where two blocks have face-adjacent samples.

    adj[b] : dict neighbour -> contact (face-adjacent sample pairs), neighbours in edge order (a dozen
    blocks: plain dicts, where a graph library's import alone cost a 2D run 0.15-0.3 s)
    """

    def __init__(self, n_blocks: int):
        self.adj: list[dict[int, int]] = [{} for _ in range(n_blocks)]

    def add_edge(self, u: int, v: int, contact: int) -> None:
        self.adj[u][v] = contact
        self.adj[v][u] = contact

    def is_connected(self, nodes) -> bool:
        """Whether ``nodes`` (a non-empty set of blocks) is connected by edges among themselves."""
        nodes = set(nodes)
        start = next(iter(nodes))
        seen, todo = {start}, [start]
        while todo:
            for k in self.adj[todo.pop()]:
                if k in nodes and k not in seen:
                    seen.add(k)
                    todo.append(k)
        return len(seen) == len(nodes)


def block_graph(block_of_sample: np.ndarray, neighbour_pairs: np.ndarray, n_blocks: int) -> BlockGraph:
    """Blocks as nodes, an edge where two blocks have face-adjacent samples (weight = contact)."""
    a, b = block_of_sample[neighbour_pairs[:, 0]], block_of_sample[neighbour_pairs[:, 1]]
    cross = a != b
    lo, hi = np.minimum(a[cross], b[cross]), np.maximum(a[cross], b[cross])
    key, cnt = np.unique(lo.astype(np.int64) * n_blocks + hi, return_counts=True)
    g = BlockGraph(n_blocks)
    for k, c in zip(key.tolist(), cnt.tolist()):
        g.add_edge(k // n_blocks, k % n_blocks, contact=c)
    return g


@dataclass(frozen=True)
class Candidates:
    """Candidate parts (unions of blocks) with their scores.

    members : (p, B) bool; pym : (p,) best pyramidality (eq. 3); up_index : (p,) int arg-max
    up-vector; waste : (p,) int least deficit over the evaluated up-vectors (cells, eq. 5)
    """

    members: np.ndarray
    pym: np.ndarray
    up_index: np.ndarray
    waste: np.ndarray
    pym_all: np.ndarray  # (p, 2m), NaN where not a candidate up-vector
    pruned_by_ups: int = 0


def enumerate_candidates(graph: BlockGraph, profiles: BlockProfiles, block_ups: np.ndarray, *,
                         prune_below: float = 0.5, max_candidates: int = 4000,
                         max_size: int | None = None) -> Candidates:
    """Grow candidate parts by size (§4.3): size-(j+1) parts add one adjacent block sharing an up.

    block_ups : (B, 2m) bool candidate up-vectors of each block (from its cells' votes). Up-vectors
    along which a part scores below ``prune_below`` are not carried to its children (a part is then
    still reachable by growing it from its well-supported blocks first).
    """
    B = profiles.n_blocks
    max_size = max_size or B
    seen: dict[frozenset, int] = {}
    members_l: list[np.ndarray] = []
    pym_l: list[np.ndarray] = []
    def_l: list[np.ndarray] = []
    ups_l: list[np.ndarray] = []

    pruned = 0
    level = [frozenset([b]) for b in range(B)]
    level_ups = [block_ups[b].copy() for b in range(B)]
    size = 1
    while level and size <= max_size and len(members_l) < max_candidates:
        idx = np.array([sorted(s) for s in level], dtype=np.int64).reshape(len(level), size)
        mem = np.zeros((len(level), B), dtype=bool)
        np.put_along_axis(mem, idx, True, axis=1)
        ups = np.array(level_ups)
        ups = np.where(ups.any(axis=1, keepdims=True), ups, True)  # no shared up: consider all
        # single blocks: all up-vectors (for eq. 5's least waste); larger parts: their shared ups
        pym, deficit = part_pyramidality(profiles, idx, active=None if size == 1 else ups)
        pym_masked = np.where(ups, pym, np.nan)
        for i, s in enumerate(level):
            seen[s] = len(members_l) + i
        members_l.append(mem)
        pym_l.append(pym_masked)
        def_l.append(np.where(deficit >= 0, deficit, np.iinfo(np.int64).max))
        carried = ups & (pym >= prune_below)
        ups_l.append(carried)
        nxt: dict[frozenset, np.ndarray] = {}
        rejected: set[frozenset] = set()
        total = sum(len(x) for x in members_l)  # candidates so far
        for i, s in enumerate(level):
            if not carried[i].any():
                continue
            nbrs = set().union(*(graph.adj[b] for b in s)) - s
            for k in nbrs:
                child = s | {k}
                if child in seen:
                    continue
                shared = carried[i] & block_ups[k]
                if not shared.any():
                    rejected.add(child)
                    continue
                if child in nxt:
                    nxt[child] |= shared
                else:
                    nxt[child] = shared
            if total + len(nxt) >= max_candidates:
                break
        pruned += len(rejected - nxt.keys())
        level = list(nxt)
        level_ups = [nxt[c] for c in level]
        size += 1
    members = np.concatenate(members_l)
    pym_all = np.concatenate(pym_l)
    deficit_all = np.concatenate(def_l)
    filled = np.where(np.isnan(pym_all), -np.inf, pym_all)
    up_index = filled.argmax(axis=1)
    best = filled[np.arange(len(filled)), up_index]
    waste = deficit_all.min(axis=1)  # eq. (5): least waste over all sampled up-vectors
    return Candidates(members=members, pym=best, up_index=up_index, waste=waste, pym_all=pym_all,
                      pruned_by_ups=pruned)
