"""§4.4 Final decomposition as an exact cover, solved with OR-tools CP-SAT (not Algorithm X).

Universe: the blocks. Subsets: the candidate pyramidal parts. For every part count ``l`` the model
``sum_c x_c = l``, ``sum_{c ∋ b} x_c = 1`` for every block ``b`` (``>= 1`` for the overlapping
cover), minimise ``sum_c waste_c x_c`` — i.e. maximise the material saving of eq. (5) for that part
count, optimally (or the best found within the time limit, reported as ``feasible``; the limit is in
CP-SAT's deterministic time, so a result does not depend on the machine's load). The paper
enumerated all exact covers with Algorithm X and used Chvátal's greedy for overlapping covers; CP-SAT
gives the optimum per part count directly in both cases.

One solve first finds the fewest parts any cover needs (``minimise sum_c x_c``; one or two parts are
found by bitmask lookups first, :func:`_one_or_two`): part counts below it are not tried, since proving
one by one that they have no cover was most of the solver's time. Its cover starts the search at that
part count, and each optimum with one of its parts split in two starts the next (:func:`_split_hint`).
A cover that wastes nothing ends the loop (more parts cannot waste less). Blocks are ``AddExactlyOne`` /
``AddBoolOr`` constraints, which CP-SAT propagates natively (a linear ``sum == 1`` is slower to presolve).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from ortools.sat.python import cp_model

from costmodel.options import Choice


class CoverMode(Choice):
    EXACT = "exact"
    OVERLAP = "overlap"


@dataclass(frozen=True)
class Cover:
    part_count: int
    chosen: np.ndarray  # (l,) candidate indices
    waste: int
    status: str  # "optimal" | "feasible"
    shared: np.ndarray | None = None  # (B,) bool: blocks an overlapping cover chose more than once


def solve_covers(members: np.ndarray, waste: np.ndarray, *, max_parts: int, mode: CoverMode | str = "exact",
                 time_limit_s: float = 10.0, seed: int = 0, first_only: bool = False) -> list[Cover]:
    """Least-waste cover of the blocks for each part count 1..max_parts that has one.

    members : (p, B) bool — candidate parts as block sets; waste : (p,) int (cells).
    first_only : stop at the smallest part count that has a cover.
    """
    mode = CoverMode.parse(mode, what="cover mode")
    members = np.asarray(members, dtype=bool)
    if members.ndim != 2 or len(members) != len(waste):
        raise ValueError("members must be (p, B) and waste (p,)")
    if not members.any(axis=0).all():
        return []  # some block is in no candidate: no cover at all
    return _solve_impl(members, np.asarray(waste, dtype=np.int64), max_parts=max_parts, mode=mode,
                       time_limit_s=time_limit_s, seed=seed, first_only=first_only)


def _solve_impl(members, waste, *, max_parts, mode, time_limit_s, seed, first_only) -> list[Cover]:
    p, B = members.shape
    covers: list[Cover] = []
    by_block = [np.flatnonzero(members[:, b]) for b in range(B)]
    # the fewest parts first (one solve): no part count below it has a cover, so none is tried (proving
    # that each has none was most of the time: a spool's 30 blocks, 948 candidates: 14 s of 14.4 s)
    fewest = _fewest_parts(by_block, p, mode=mode, time_limit_s=time_limit_s, seed=seed)
    if fewest is None:
        return covers
    lo, hint = fewest
    bits = _block_bits(by_block, p)
    for l in range(lo, min(max_parts, B) + 1):
        model, x = _cover_model(by_block, p, mode)
        model.Add(sum(x) == l)
        if covers and covers[-1].part_count == l - 1:
            hint = _split_hint(covers[-1].chosen, bits, waste)  # the last cover with one part split in two
        if hint is not None and l == int(hint.sum()):  # a cover with l parts: start from it
            for v, h in zip(x, hint.tolist()):
                model.AddHint(v, h)
        model.Minimize(sum(int(w) * v for w, v in zip(waste, x)))
        solver, status = _solve(model, time_limit_s=time_limit_s, seed=seed)
        if status in (cp_model.OPTIMAL, cp_model.FEASIBLE):
            chosen = np.array([c for c in range(p) if solver.Value(x[c])], dtype=np.int64)
            covers.append(Cover(part_count=l, chosen=chosen, waste=int(waste[chosen].sum()),
                                status="optimal" if status == cp_model.OPTIMAL else "feasible"))
            if first_only or covers[-1].waste == 0 and status == cp_model.OPTIMAL:
                break  # a cover that wastes nothing: more parts cannot waste less
    return covers


def _block_bits(by_block, p: int) -> list[int]:
    """Each candidate's blocks as a bitmask (a Python int: any number of blocks): (p,) list."""
    bits = [0] * p
    for b, cands in enumerate(by_block):
        for c in cands.tolist():
            bits[c] |= 1 << b
    return bits


def _split_hint(chosen: np.ndarray, bits: list[int], waste: np.ndarray) -> np.ndarray | None:
    """A cover with one part more than ``chosen``: the chosen candidate that two disjoint candidates
    partition, split where that adds the least waste; (p,) 0/1, or None when no chosen part splits.

    It is a solution hint for the next part count. On its own CP-SAT's linear relaxation reached the
    optimum's bound within 0.3 s, but the first cover of exactly ``l`` parts took it a second more
    (extruder_idler's 3126 candidates over 22 blocks: 1.3-1.8 s per part count, 0.2-0.3 s with this
    hint; the same optima)."""
    least = {}
    for c, m in enumerate(bits):
        if m not in least or waste[c] < waste[least[m]]:
            least[m] = c
    best = None
    for c in chosen.tolist():
        whole = bits[c]
        for a, m in enumerate(bits):
            if m & ~whole or m == whole or not m:
                continue
            b = least.get(whole ^ m)
            if b is not None:
                extra = int(waste[a]) + int(waste[b]) - int(waste[c])
                if best is None or extra < best[0]:
                    best = (extra, c, a, b)
    if best is None:
        return None
    _, c, a, b = best
    hint = np.zeros(len(bits), dtype=np.int64)
    hint[chosen] = 1
    hint[[c, a, b]] = (0, 1, 1)
    return hint


def _cover_model(by_block, p: int, mode: CoverMode):
    """Every block in exactly one (``exact``) / at least one (``overlap``) chosen candidate."""
    model = cp_model.CpModel()
    x = [model.NewBoolVar(f"x{c}") for c in range(p)]
    for cands in by_block:
        terms = [x[c] for c in cands]
        if mode is CoverMode.EXACT:
            model.AddExactlyOne(terms)
        else:
            model.AddBoolOr(terms)
    return model, x


WALL_CAP = 4.0  # a solve also stops after this many times its limit in wall seconds (a very slow machine)


def _solve(model, *, time_limit_s: float, seed: int):
    """One CP-SAT solve, limited in *deterministic* time (CP-SAT's work units, about a second each on a
    current core): one worker and a fixed seed give the same result whatever else the machine runs,
    where a wall-clock limit made a hard cover's answer depend on the load.

    Set partitioning over a few dozen blocks is an LP-tight problem: the full linear relaxation
    (``linearization_level=2``) proves the optimum sooner, and presolve probing (every Boolean fixed
    both ways, thousands of candidates) costs more than it prunes. On the 20 slowest cover problems of
    six real models the two settings cut the solver time 92 -> 21 s (extruder_idler 47 -> 11 s): the
    same covers on 17, equal-waste ties on 2, and on one part count that had stopped at the limit
    (waste 3504) the proven optimum (2080); on 230 ordinary ones (2D examples, mushroom, lamp, cow,
    coat hook) 1.5 -> 0.9 s, 228 the same covers, 2 ties."""
    solver = cp_model.CpSolver()
    solver.parameters.max_deterministic_time = float(time_limit_s)
    solver.parameters.max_time_in_seconds = WALL_CAP * float(time_limit_s)
    solver.parameters.num_workers = 1
    solver.parameters.random_seed = int(seed)
    solver.parameters.linearization_level = 2
    solver.parameters.cp_model_probing_level = 0
    return solver, solver.Solve(model)


def _one_or_two(by_block, p: int, mode: CoverMode):
    """The fewest-parts cover when it has one or two parts, by set arithmetic on block bitmasks: (count,
    (p,) 0/1) or None (three or more parts, or more than 62 blocks).

    A 2-part exact cover is a candidate whose complement is a candidate, a lookup per candidate; CP-SAT
    took seconds to find one among thousands of candidates over a dozen blocks (a stool: 4-5 s per solve).
    """
    B = len(by_block)
    if B > 62:
        return None
    bits = np.zeros(p, dtype=np.int64)
    for b, cands in enumerate(by_block):
        bits[cands] |= np.int64(1) << np.int64(b)
    full = (np.int64(1) << np.int64(B)) - 1
    hint = np.zeros(p, dtype=np.int64)
    whole = np.flatnonzero(bits == full)
    if len(whole):
        hint[whole[0]] = 1
        return 1, hint
    if mode is CoverMode.EXACT:
        first = {}
        for c, m in enumerate(bits.tolist()):
            first.setdefault(m, c)
        for c, m in enumerate(bits.tolist()):
            j = first.get(int(full) ^ m)
            if j is not None:
                hint[[c, j]] = 1
                return 2, hint
        return None
    # overlapping: two candidates whose union is everything (pairwise, in chunks)
    for i in range(0, p, 512):
        hit = np.argwhere((bits[i:i + 512, None] | bits[None, :]) == full)
        if len(hit):
            a, b = hit[0]
            hint[[i + a, b]] = 1
            return 2, hint
    return None


def _fewest_parts(by_block, p: int, *, mode: CoverMode, time_limit_s: float, seed: int):
    """(lower bound on the part count of any cover, a cover as (p,) 0/1 — the fewest-parts one when proven
    optimal), or None when there is no cover at all (or none found within the time limit)."""
    small = _one_or_two(by_block, p, mode)
    if small is not None:
        return small
    model, x = _cover_model(by_block, p, mode)
    model.Minimize(sum(x))
    solver, status = _solve(model, time_limit_s=time_limit_s, seed=seed)
    if status not in (cp_model.OPTIMAL, cp_model.FEASIBLE):
        return None
    hint = np.array([solver.Value(v) for v in x], dtype=np.int64)
    return max(int(round(solver.BestObjectiveBound())), 1), hint
