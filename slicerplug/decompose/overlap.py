"""§4.4 "Overlapping cover": from an overlapping set of candidate parts to printable parts.

The overlapping cover (:func:`~.cover.solve_covers` with ``mode="overlap"``: every block covered at
least once) may choose candidate parts that share blocks. A printed part cannot share material, so
every shared block is given to exactly one of the parts that cover it; the interfaces between the
resulting parts are block boundaries, made planar by the same refinement as the exact cover's
(:func:`~.solutions.solution`, §4.2 / §4.5) — the paper's "overlap region given to one part along a
planar interface".

Which part gets a shared block matters: removing the bottom of a pyramidal part opens a deficit
under the rest. The assignment minimises the total waste (eq. 5: least deficit of each part over all
up-vectors), exhaustively when the shared blocks have at most ``max_exhaustive`` assignments and by
coordinate descent (one block at a time, to the owner that lowers the total most) otherwise. Each
resulting part must stay connected in the block graph (a part in two pieces would be two parts); an
assignment that cannot keep every part connected is rejected, and the cover with it.

The paper's claim that the best overlapping cover is "at least as good as the best pyramidal
decomposition" holds for the cover's own candidate wastes; after the shared blocks are given away it
holds because the pipeline keeps, per part count, the better of the exact cover and the resolved
overlapping cover (an exact cover is an overlapping cover with no overlap).
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from .candidates import BlockGraph, BlockProfiles, Candidates, part_pyramidality


@dataclass(frozen=True)
class Resolved:
    """An overlapping cover made into a partition of the blocks.

    members : (l, B) bool disjoint block sets; waste : (l,) int least deficit (cells);
    pym_all : (l, 2m) float pyramidality along every up-vector; shared : (B,) bool blocks that the
    chosen candidates covered more than once.
    """

    members: np.ndarray
    waste: np.ndarray
    pym_all: np.ndarray
    shared: np.ndarray


def _measure(profiles: BlockProfiles, members: np.ndarray) -> tuple[np.ndarray, int]:
    pym, deficit = part_pyramidality(profiles, members[None])
    return pym[0], int(deficit[0].min())


def resolve_overlap(chosen: np.ndarray, profiles: BlockProfiles, graph: BlockGraph, *,
                    max_exhaustive: int = 512, sweeps: int = 4) -> Resolved | None:
    """Give every block covered by several chosen parts to one of them (least total waste).

    chosen : (l, B) bool block sets of the chosen candidates (their union covers every block).
    Returns None when no assignment keeps every part non-empty and connected.
    """
    chosen = np.asarray(chosen, dtype=bool)
    l, B = chosen.shape
    cover_count = chosen.sum(axis=0)
    shared = cover_count > 1
    shared_blocks = np.flatnonzero(shared)
    owners = [np.flatnonzero(chosen[:, b]) for b in shared_blocks]
    cache: dict[bytes, tuple[np.ndarray, int] | None] = {}

    def cost(mem: np.ndarray):
        key = mem.tobytes()
        if key not in cache:
            blocks = np.flatnonzero(mem)
            if len(blocks) == 0 or not graph.is_connected(blocks.tolist()):
                cache[key] = None
            else:
                cache[key] = _measure(profiles, mem)
        return cache[key]

    def parts_for(assign) -> np.ndarray:
        mem = chosen & ~shared[None, :]
        for b, o in zip(shared_blocks, assign):
            mem[o, b] = True
        return mem

    def total(assign):
        mem = parts_for(assign)
        out = 0
        for i in range(l):
            c = cost(mem[i])
            if c is None:
                return None
            out += c[1]
        return out

    if len(shared_blocks) == 0:
        best = ()
    else:
        n_assign = int(np.prod([len(o) for o in owners], dtype=float))
        best, best_w = None, None
        if n_assign <= max_exhaustive:
            for assign in itertools.product(*owners):
                w = total(assign)
                if w is not None and (best_w is None or w < best_w):
                    best, best_w = assign, w
        else:
            # coordinate descent from every shared block given to its first owner that keeps things valid
            assign = [o[0] for o in owners]
            best_w = total(assign)
            for _ in range(sweeps):
                changed = False
                for i, o in enumerate(owners):
                    for cand in o:
                        if cand == assign[i]:
                            continue
                        trial = list(assign)
                        trial[i] = cand
                        w = total(trial)
                        if w is not None and (best_w is None or w < best_w):
                            assign, best_w, changed = trial, w, True
                if not changed:
                    break
            best = tuple(assign) if best_w is not None else None
        if best is None:
            return None
    mem = parts_for(best)
    measured = [cost(mem[i]) for i in range(l)]
    if any(c is None for c in measured):
        return None
    return Resolved(members=mem, waste=np.array([c[1] for c in measured], dtype=np.int64),
                    pym_all=np.stack([c[0] for c in measured]), shared=shared)


def with_resolved(cands: Candidates, resolved: Resolved) -> tuple[Candidates, np.ndarray]:
    """``cands`` with the resolved parts appended as candidates; returns them and their indices.

    The resolved parts are scored along every up-vector (a part that lost a shared block may print
    best along an up-vector its candidate did not carry).
    """
    p = len(cands.members)
    l = len(resolved.members)
    pym_all = np.concatenate([cands.pym_all, resolved.pym_all])
    filled = np.where(np.isnan(pym_all), -np.inf, pym_all)
    up_index = filled.argmax(axis=1)
    out = Candidates(members=np.concatenate([cands.members, resolved.members]),
                     pym=filled[np.arange(len(filled)), up_index], up_index=up_index,
                     waste=np.concatenate([cands.waste, resolved.waste]), pym_all=pym_all,
                     pruned_by_ups=cands.pruned_by_ups)
    return out, np.arange(p, p + l)
