"""Rank decomposition alternatives by what they really cost (the cost model decides, not the voxel deficit).

Each alternative's parts, cut exactly and laid base-down by :mod:`slicerplug.parts.export`, are costed by
:func:`costmodel.compare` against the whole model in its best orientation: support plastic, total
filament, time and money per part and in total, and the real saving
``1 - support(parts) / support(whole)``. ``rank`` picks the order:

- ``fewest_parts`` (default): the fewest parts whose real saving is within :data:`SAVING_MARGIN` (5 points)
  of the best saving found; more parts for less than that is not a trade a user asks for;
- ``saving_per_part``: real saving / part count, the paper's eq. 6 with the real saving;
- ``saving``: real saving; ``filament``: least total filament; ``time``: least total print time;
- ``pd_score``: the paper's own eq. 6 score (voxel deficit), no cost model needed for the order.

Ties (e.g. a whole model that needs no support in its best orientation: every saving is 0) go to
less support plastic (to the mm³), then, in :func:`rank_result`: for a model that is nearly
pyramidal as a whole (pym >= 0.9) to fewer parts, for a clearly non-pyramidal one to the engine's
order (the paper's eq. 6). Where the cost model cannot tell two alternatives apart the paper's
score decides: strictly pyramidal parts print without leaning on the slicer's slope tolerance.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from costmodel.options import Choice

from .model import Alternative, Result


SAVING_MARGIN = 0.05  # fewest_parts: savings within this of the best count as "as good"


class RankBy(Choice):
    FEWEST_PARTS = "fewest_parts"
    SAVING_PER_PART = "saving_per_part"
    SAVING = "saving"
    FILAMENT = "filament"
    TIME = "time"
    PD_SCORE = "pd_score"


@dataclass
class RankedAlternative:
    """One alternative with its cost. ``index`` is its position in the input list."""

    index: int
    part_count: int
    saving: float
    saving_per_part: float
    filament_mm: float
    support_filament_mm: float
    support_volume_mm3: float
    mass_g: float
    cost: float
    time_s: float
    pd_score: float | None
    comparison: object = field(repr=False)

    def to_dict(self) -> dict:
        d = self.comparison.to_dict()
        d.update({"saving_per_part": self.saving_per_part})
        return d


def rank_alternatives(alternatives, whole_mesh, profile=None, *, rank: str = "fewest_parts",
                      fewer_parts_first: bool = True) -> list[RankedAlternative]:
    """Cost every alternative and sort them best first.

    alternatives : sequence of mappings with ``parts`` (list of trimesh meshes in their print frames,
        +z up, base on z = 0) and optionally ``pd_score``
    whole_mesh : the input mesh (input frame)
    profile : a :class:`costmodel.PrinterProfile`, a profile name or path, or None (default profile)
    rank : a :class:`RankBy` value
    returns : list of :class:`RankedAlternative`, best first
    """
    order = RankBy.parse(rank, what="rank")
    alternatives = list(alternatives)
    if not alternatives:
        raise ValueError("rank_alternatives needs at least one alternative")
    for i, alt in enumerate(alternatives):
        if not alt.get("parts"):
            raise ValueError(f"alternative {i} has no parts")
    return sort_ranked(_cost_impl(alternatives, whole_mesh, profile), order, fewer_parts_first=fewer_parts_first)


def _cost_impl(alternatives, whole_mesh, profile) -> list[RankedAlternative]:
    import costmodel
    from costmodel.profiles import load_profile

    prof = load_profile(profile)  # a PrinterProfile passes through
    whole = costmodel.estimate(whole_mesh, prof)  # its best orientation, searched once
    costs = [None if len(alt["parts"]) == 1 else _part_costs(alt["parts"], prof) for alt in alternatives]
    return _ranked(alternatives, costs, whole)


def _part_costs(parts, prof) -> list:
    """Each part (already in its print frame, +z up) costed as it will print."""
    import costmodel

    return [costmodel.estimate(p, prof, up=(0.0, 0.0, 1.0)) for p in parts]


# Sources whose parts are the sides of exact planes: each side can print along +normal or -normal
TWO_SIDED = frozenset({"planar_cut", "cut_pair"})


def cheapest_up(mesh, prof, ups) -> tuple:
    """``mesh`` costed printed along each of ``ups`` : (k, 3) in ``mesh``'s frame (:func:`costmodel.estimate`):
    ``(PrintCost, i)`` of the one with the least support (to 0.1 mm³; then least time; the first on a tie)."""
    import costmodel

    costs = [costmodel.estimate(mesh, prof, up=np.asarray(u, dtype=float)) for u in ups]
    key = lambda i: (round(costs[i].support_volume_mm3, 1), costs[i].time_s, i)  # noqa: E731
    best = min(range(len(costs)), key=key)
    return costs[best], best


def cheaper_way_up(mesh, prof, up) -> tuple:
    """``mesh`` costed printed along ``up`` and along ``-up`` (:func:`cheapest_up`): ``(PrintCost, turned)``,
    ``turned`` when ``-up`` needs less support (to 0.1 mm³; then less time; ``up`` on a tie). up : (3,)."""
    up = np.asarray(up, dtype=float)
    cost, i = cheapest_up(mesh, prof, (up, -up))
    return cost, i == 1


def _two_sided_costs(parts, prof) -> tuple[list, list[int]]:
    """Each part (in its print frame, +z up) costed as placed and upside down, the cheaper kept
    (:func:`cheaper_way_up`). Returns ``(costs, flipped)``: PrintCost per part, and the positions of the
    parts that print better upside down.

    A planar cut's side prints along one of the plane's two normals; the engine picks the one with the
    smaller voxel deficit (standing on the cut face on ties), but a part a few voxels tall (a 2 mm plate
    cut through its thickness) or with sub-voxel overhangs ties or inverts on the voxels where the cost
    model's 0.25 mm raster does not: there the cost model decides."""
    costs, flipped = [], []
    for i, p in enumerate(parts):
        cost, turned = cheaper_way_up(p, prof, (0.0, 0.0, 1.0))
        costs.append(cost)
        if turned:
            flipped.append(i)
    return costs, flipped


def _ranked(alternatives, costs, whole) -> list[RankedAlternative]:
    """:class:`RankedAlternative` per alternative from its parts' costs (``costs[i]``: list of PrintCost,
    or None for a one-part alternative: the model printed whole in its best orientation, ``whole``)."""
    from costmodel.mesh.cost import combine

    out: list[RankedAlternative] = []
    for i, (alt, pc) in enumerate(zip(alternatives, costs)):
        comp = combine(whole, [whole] if pc is None else pc)
        n = len(comp.parts)
        pd = alt.get("pd_score")
        out.append(RankedAlternative(i, n, float(comp.saving), float(comp.saving) / n, comp.parts_filament_mm,
                                     comp.parts_support_filament_mm, comp.parts_support_volume_mm3, comp.parts_mass_g,
                                     comp.parts_cost, comp.parts_time_s, None if pd is None else float(pd), comp))
    return out


def sort_ranked(ranked: list[RankedAlternative], rank: str = "fewest_parts", *,
                fewer_parts_first: bool = True) -> list[RankedAlternative]:
    """``ranked`` (already costed) re-sorted by another :class:`RankBy` criterion, best first.

    fewer_parts_first : break ties in saving and support by part count (else by input order)
    """
    order = RankBy.parse(rank, what="rank")
    tie = (lambda r: (r.part_count, r.index)) if fewer_parts_first else (lambda r: (r.index,))
    if order is RankBy.FEWEST_PARTS:
        top = max((round(r.saving, 6) for r in ranked), default=0.0)
        near = lambda r: round(r.saving, 6) >= top - SAVING_MARGIN - 1e-9  # noqa: E731
        return sorted(ranked, key=lambda r: (0, r.part_count, -round(r.saving, 6), round(r.support_volume_mm3), r.index)
                      if near(r) else (1, -round(r.saving, 6), round(r.support_volume_mm3), *tie(r)))
    key = {
        RankBy.SAVING_PER_PART: lambda r: (-round(r.saving_per_part, 6), round(r.support_volume_mm3), *tie(r)),
        RankBy.SAVING: lambda r: (-round(r.saving, 6), round(r.support_volume_mm3), *tie(r)),
        RankBy.FILAMENT: lambda r: (r.filament_mm, r.part_count),
        RankBy.TIME: lambda r: (r.time_s, r.part_count),
        RankBy.PD_SCORE: lambda r: (-(r.pd_score if r.pd_score is not None else -np.inf), r.part_count),
    }[order]
    return sorted(ranked, key=key)


def _solid(part, whole) -> bool:
    """``part`` has a volume and a height: more than a millionth of the whole's volume and extent."""
    if len(part.faces) == 0:
        return False
    size = float(np.max(np.ptp(whole.vertices, axis=0)))
    return abs(float(part.volume)) > 1e-6 * abs(float(whole.volume)) and \
        float(np.min(np.ptp(part.vertices, axis=0))) > 1e-6 * size


def _turn_over(alt: Alternative, flipped: list[int]) -> None:
    """Parts at positions ``flipped`` of ``alt`` print along ``-up`` (their voxel measures, taken along the
    old up, stay as they were; ``alt.flipped`` names them)."""
    for i in flipped:
        part = alt.parts[i]
        part.up = [0.0 - float(v) for v in part.up]  # 0.0 - v: no negative zeros
    alt.flipped = [alt.parts[i].id for i in flipped]


def _surplus_cuts(order: list[int], alts: list[Alternative], *, keep: int) -> set[int]:
    """Indices of planar-cut alternatives ranked below the ``keep`` best planar cuts (``order``: best first)."""
    cuts = [i for i in order if alts[i].source == "planar_cut"]
    return set(cuts[keep:])


def rank_result(result: Result, whole_mesh, *, profile=None, rank: str = "fewest_parts",
                keep_cuts: int = 2, jobs: int = 1, workers: RankingWorkers | None = None,
                progress=None) -> Result:
    """Cost every alternative of a 3D :class:`Result` and order them best first, in memory.

    Each alternative's parts are cut exactly (no connectors, nothing written) and costed against the
    whole model in its best orientation; it gets ``cost`` (whole, per part, totals),
    ``estimated_saving`` becomes the cost model's saving (``deficit_saving`` keeps the paper's eq. 5).
    Of the planar-cut alternatives (``source`` ``planar_cut``: several nearby cuts, the cost model
    picks) only the ``keep_cuts`` best stay; an alternative whose cut leaves a flat or empty sliver
    as a part is no real alternative (a part of zero height cannot be printed) and is dropped. A
    one-part best is the whole printed in its best orientation: its up-vector becomes that one.
    Nothing is exported here: the caller writes the best once.

    jobs : processes that cut and cost the alternatives (and search the whole's orientation) side by
        side; 1, or a run too small to repay starting them (:func:`_worth_processes`), works in-process
    workers : :class:`RankingWorkers` started before the engine (the whole's orientation already searched
        beside it); their processes then cut and cost the alternatives, and ``jobs`` is not used
    """
    from costmodel.profiles import load_profile

    order = RankBy.parse(rank, what="rank")
    prof = load_profile(profile)  # a PrinterProfile passes through
    whole, costs = _cut_and_cost_all(result, whole_mesh, prof, jobs=jobs, workers=workers, progress=progress)
    for alt, c in zip(result.alternatives, costs):
        if c:  # parts that print better upside down (TWO_SIDED sources) turn over
            _turn_over(alt, c[1])
    costs = [c[0] if c else c for c in costs]
    costable = [i for i, c in enumerate(costs) if c is not False]
    alts = [{"pd_score": result.alternatives[i].pd_score} for i in costable]
    ranked = sort_ranked(_ranked(alts, [costs[i] for i in costable], whole), order,
                         fewer_parts_first=float(result.whole.get("pyramidality", 1.0)) >= 0.9)
    for r in ranked:
        r.index = costable[r.index]
        alt = result.alternatives[r.index]
        alt.cost = r.to_dict()
        alt.estimated_saving = round(r.saving, 4)
        alt.saving_per_part = round(r.saving_per_part, 4)
    original = list(result.alternatives)
    top = result.alternatives[ranked[0].index]
    if top.part_count == 1:  # costed as the whole in its best orientation: print it that way
        top.parts[0].up = [round(float(v), 6) for v in ranked[0].comparison.whole.up]
    dropped = _surplus_cuts([r.index for r in ranked], result.alternatives, keep=keep_cuts)
    kept = [r.index for r in ranked if r.index not in dropped or r.index == ranked[0].index]
    result.alternatives = [result.alternatives[i] for i in kept]
    result.ranking = {"rank": order.value, "order_from_input": [r.index for r in ranked],
                      "whole": ranked[0].comparison.whole.to_dict(layers=False),
                      "front": [{"part_count": r.part_count, "saving": round(r.saving, 4),
                                 "filament_mm": round(r.filament_mm, 1), "time_s": round(r.time_s, 1),
                                 "support_volume_mm3": round(r.support_volume_mm3, 1),
                                 "source": original[r.index].source} for r in pareto_front(ranked)]}
    return result


# Work below a few seconds in-process is not worth two process start-ups (~1.5 s each: numpy, scipy,
# trimesh, manifold3d imports). Work is counted in raster voxels: the whole's raster (the cost model
# caps it at VOXEL_BUDGET) times the rasters of a run (~8 orientations of the whole + every part).
PROCESS_MIN_VOXELS = 2e8


# The whole's orientation search alone (8 or more rasters of the whole) from which it is started beside the
# engine, before the alternatives are known (:class:`RankingWorkers`)
EARLY_MIN_VOXELS = 5e7


def whole_voxels(whole_mesh, prof) -> float:
    """Cells of the cost model's raster of the whole (capped at its VOXEL_BUDGET, as the cost model is)."""
    from costmodel.mesh.cost import PIXEL_MM, VOXEL_BUDGET

    voxel_mm3 = PIXEL_MM * PIXEL_MM * prof.layer_height_mm  # the cost model's raster cell
    return min(float(np.prod(np.ptp(np.asarray(whole_mesh.vertices), axis=0))) / voxel_mm3, VOXEL_BUDGET)


def _worth_processes(whole_mesh, result: Result, jobs: int, prof) -> bool:
    if jobs < 2 or len(result.alternatives) < 2:
        return False
    rasters = 8 + sum(a.part_count for a in result.alternatives)
    return whole_voxels(whole_mesh, prof) * rasters >= PROCESS_MIN_VOXELS


def _spawn_pool(jobs: int):
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    # spawn: no fork of OR-tools' or manifold3d's threads
    return ProcessPoolExecutor(max_workers=jobs, mp_context=multiprocessing.get_context("spawn"))


def _warm() -> None:
    """A worker's imports, done while the engine runs (the first alternative then starts at once)."""
    import costmodel  # noqa: F401
    import manifold3d  # noqa: F401
    import trimesh  # noqa: F401

    from ..parts import export  # noqa: F401


class RankingWorkers:
    """Worker processes for the ranking, started before the engine: the whole model's best orientation
    (the ranking's longest single job, several seconds on an 80 mm model) needs only the input mesh, so it
    is searched on a second core while the engine runs on the first (the engine is one process: numpy
    and a one-worker CP-SAT); the other workers import meanwhile, and the alternatives are then cut and
    costed in the warm processes. Results are the in-process ones (the same functions, the same inputs).

    Use as a context manager (the processes end with it). :meth:`start` returns None where it does not
    pay: fewer than two jobs, or a whole too small (:data:`EARLY_MIN_VOXELS`) to repay a process start.
    """

    def __init__(self, whole_mesh, prof, *, jobs: int):
        self.pool = _spawn_pool(jobs)
        v, f = np.asarray(whole_mesh.vertices), np.asarray(whole_mesh.faces)
        self._whole = self.pool.submit(_whole_cost, v, f, prof)
        for _ in range(jobs - 1):
            self.pool.submit(_warm)

    @classmethod
    def start(cls, whole_mesh, profile=None, *, jobs: int) -> RankingWorkers | None:
        from costmodel.profiles import load_profile

        prof = load_profile(profile)  # a PrinterProfile passes through
        if jobs < 2 or whole_voxels(whole_mesh, prof) * 8 < EARLY_MIN_VOXELS:
            return None
        return cls(whole_mesh, prof, jobs=jobs)

    def whole(self):
        """The whole's cost from its worker, or None when the worker died (the caller costs it in-process)."""
        from concurrent.futures.process import BrokenProcessPool

        try:
            return self._whole.result()
        except BrokenProcessPool:
            return None

    def close(self) -> None:
        self.pool.shutdown(wait=True, cancel_futures=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _cut_and_cost_all(result: Result, whole_mesh, prof, *, jobs: int, workers: RankingWorkers | None = None,
                      progress=None):
    """The whole's best-orientation cost, and per alternative: its parts' costs (list of PrintCost), None
    for a one-part alternative (the whole itself), or False when its cut leaves a part that is no solid."""
    v, f = np.asarray(whole_mesh.vertices), np.asarray(whole_mesh.faces)
    tasks = [None if a.part_count == 1 else (a.labels, result.origin, result.pitch, a.ups, a.source in TWO_SIDED)
             for a in result.alternatives]
    todo = [i for i, t in enumerate(tasks) if t is not None]
    costs: list = [None] * len(tasks)
    total = len(todo) + 1
    if workers is None and not _worth_processes(whole_mesh, result, jobs, prof):
        whole = _whole_cost(v, f, prof)
        for n, i in enumerate(todo):
            costs[i] = _cut_and_cost(v, f, *tasks[i], prof)
            if progress:
                progress.advance(n + 2, total, "alternatives")
        return whole, costs
    from concurrent.futures.process import BrokenProcessPool

    done: set[int] = set()
    whole = None
    pool = workers.pool if workers is not None else _spawn_pool(min(jobs, total))
    try:
        whole_f = None if workers is not None else pool.submit(_whole_cost, v, f, prof)  # the longest job first
        futs = {pool.submit(_cut_and_cost, v, f, *tasks[i], prof): i for i in todo}
        for n, (fut, i) in enumerate(futs.items()):
            costs[i] = fut.result()
            done.add(i)
            if progress:
                progress.advance(n + 1, total, "alternatives")
        whole = workers.whole() if workers is not None else whole_f.result()
    except BrokenProcessPool:
        # a worker died (out of memory, or a caller's unguarded __main__ re-run under spawn): the rest
        # in-process, same results
        pass
    finally:
        if workers is None:
            pool.shutdown(wait=True, cancel_futures=True)
    if whole is None:
        whole = _whole_cost(v, f, prof)
    for i in todo:
        if i not in done:
            costs[i] = _cut_and_cost(v, f, *tasks[i], prof)
    return whole, costs


def _whole_cost(vertices, faces, prof):
    """The whole model's cost in its best orientation (:func:`costmodel.estimate` with ``up=None``)."""
    import costmodel
    import trimesh

    return costmodel.estimate(trimesh.Trimesh(vertices, faces, process=False), prof)


def _cut_and_cost(vertices, faces, labels, origin, pitch, ups, two_sided, prof):
    """One alternative cut exactly (no connectors, nothing written) and its parts costed as they print:
    ``(costs, flipped)`` (:func:`_two_sided_costs` when ``two_sided``, else nothing flipped); False when a
    part is empty or flat (no real alternative)."""
    import trimesh

    from ..parts.export import export_all

    whole = trimesh.Trimesh(vertices, faces, process=False)
    res = export_all(whole, labels, origin, pitch, ups, None, connectors="none", profile=prof, plate=False,
                     as_written=False)  # costed, never written: the float32 closing is the final export's
    by_index = {p.index: p.mesh for p in res.parts}
    parts = [by_index[i] for i in sorted(by_index)]
    if not parts or not all(_solid(x, whole) for x in parts):
        return False
    if two_sided:
        costs, flipped = _two_sided_costs(parts, prof)
        return costs, [sorted(by_index)[i] for i in flipped]
    return _part_costs(parts, prof), []


def pareto_front(ranked: list[RankedAlternative]) -> list[RankedAlternative]:
    """The part-count / saving front, fewest parts first: for each part count its best saving, kept
    only when it saves more than every alternative with fewer parts."""
    best: dict[int, RankedAlternative] = {}
    for r in ranked:
        if r.part_count not in best or r.saving > best[r.part_count].saving:
            best[r.part_count] = r
    front, top = [], -np.inf
    for n in sorted(best):
        if best[n].saving > top + 1e-9:
            front.append(best[n])
            top = best[n].saving
    return front
