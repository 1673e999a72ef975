"""§4.4 Final decomposition as an exact cover, solved with OR-tools CP-SAT (not Algorithm X).

Universe: the blocks. Subsets: the candidate pyramidal parts. For every part count ``l`` the model
``sum_c x_c = l``, ``sum_{c ∋ b} x_c = 1`` for every block ``b`` (``>= 1`` for the overlapping
cover), minimise ``sum_c waste_c x_c`` — i.e. maximise the material saving of eq. (5) for that part
count, optimally (or the best found within the time limit, reported as ``feasible``). The paper
enumerated all exact covers with Algorithm X and used Chvátal's greedy for overlapping covers; CP-SAT
gives the optimum per part count directly in both cases.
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
    for l in range(1, min(max_parts, B) + 1):
        model = cp_model.CpModel()
        x = [model.NewBoolVar(f"x{c}") for c in range(p)]
        for b in range(B):
            terms = [x[c] for c in by_block[b]]
            if mode is CoverMode.EXACT:
                model.Add(sum(terms) == 1)
            else:
                model.Add(sum(terms) >= 1)
        model.Add(sum(x) == l)
        model.Minimize(sum(int(w) * v for w, v in zip(waste, x)))
        solver = cp_model.CpSolver()
        solver.parameters.max_time_in_seconds = float(time_limit_s)
        solver.parameters.num_workers = 1  # deterministic: same seed, same result
        solver.parameters.random_seed = int(seed)
        status = solver.Solve(model)
        if status in (cp_model.OPTIMAL, cp_model.FEASIBLE):
            chosen = np.array([c for c in range(p) if solver.Value(x[c])], dtype=np.int64)
            covers.append(Cover(part_count=l, chosen=chosen, waste=int(waste[chosen].sum()),
                                status="optimal" if status == cp_model.OPTIMAL else "feasible"))
            if first_only:
                break
    return covers
