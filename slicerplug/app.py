"""The application core: the one path from a model to ranked, exported parts, used by every surface.

``decompose``, ``batch`` (local and Dask), ``report``, ``postprocess`` and ``verify MODEL`` all call
:func:`decompose_model` with an :class:`Options`; the command line builds that with
:func:`add_pipeline_options` / :func:`options_from_args`, so every door has the same defaults.

``decompose_model(INPUT, OUT, options)`` loads and validates the shape, runs the pipeline, writes
``OUT/summary.json`` (DESIGN.md contract), ``OUT/labels.npz`` (3D), the picture, and for 3D inputs the
part files and plate (unless ``export=False``), ranked by the cost model (``rank``). Everything is
written to a temp folder first and moved into ``OUT`` at the end, ``summary.json`` last, so a reader
never sees half a result.
"""
from __future__ import annotations

import argparse
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING

from .decompose.params import Method, Params
from .fileio import atomic_dir
from .input.shape import Shape, load_shape
from .progress import Reporter, Silent
from .result.model import Result
from .result.ranking import RankBy

if TYPE_CHECKING:  # the engine is imported where it runs (decompose_model), not by the command line
    from .decompose.pipeline import Decomposition

DEFAULT_RANK = RankBy.FEWEST_PARTS
MAX_JOBS = 4  # default process count for ranking: the CPU count, at most this (memory: ~1 GiB each)


@dataclass(frozen=True)
class Options:
    """Everything a surface can choose about a decomposition run (one set of defaults).

    params : the pipeline's options (the paper's n, m, y*, ...; :class:`~slicerplug.decompose.pipeline.Params`)
    rank : how the cost model orders the alternatives (3D); None keeps the paper's eq. 6 order and skips it
    profile : printer profile for the cost model and the printable slope (a loaded
        :class:`costmodel.profiles.PrinterProfile`, a shipped name or a path; None: the default profile)
    jobs : processes that cut and cost the alternatives side by side (3D ranking); 1 (the library's
        default): in-process. With 2 or more they start before the engine on an 80 mm-class model, and the
        first costs the whole model's best orientation while the engine runs
        (:class:`~slicerplug.result.ranking.RankingWorkers`). Worker processes are started with ``spawn``,
        which re-imports the caller's ``__main__``: a script asking for more must guard its entry with
        ``if __name__ == "__main__"``. The ``slicerplug`` command uses :func:`default_jobs` (its entry point
        is guarded)
    """

    params: Params = field(default_factory=Params)
    rank: RankBy | None = DEFAULT_RANK
    connectors: str = "pins"
    export: bool = True
    picture: bool = True
    strict_pyramidal: bool = False
    profile: object = None
    jobs: int = 1

    def __post_init__(self):
        if self.jobs < 1:
            raise ValueError(f"jobs must be >= 1, got {self.jobs}")
        if self.rank is not None:
            object.__setattr__(self, "rank", RankBy.parse(self.rank, what="rank"))

    def fingerprint(self) -> dict:
        """JSON-able identity of the options (batch ``resume`` recomputes models done with other options)."""
        prof = self.profile if self.profile is None or isinstance(self.profile, str) else getattr(self.profile, "name", None)
        return {"params": {k: str(v) for k, v in asdict(self.params).items()}, "profile": prof,
                "rank": None if self.rank is None else self.rank.value, "connectors": self.connectors,
                "export": self.export, "picture": self.picture, "strict_pyramidal": self.strict_pyramidal}


def default_jobs() -> int:
    """The command line's ``--jobs`` default: the CPU count, at most :data:`MAX_JOBS`."""
    import os

    return max(1, min(os.cpu_count() or 1, MAX_JOBS))


def add_pipeline_options(parser: argparse.ArgumentParser, *, exporting: bool = True) -> None:
    """The decomposition options every model-taking sub-command shares, with the one set of defaults.

    exporting : also offer ``--no-export`` (commands whose parts are only an output, not an input of what
        follows: ``decompose``; ``batch``, ``report`` and ``verify`` cost or slice the parts)
    """
    d = Params()
    g = parser.add_argument_group("decomposition")
    g.add_argument("--samples", type=int, default=d.samples,
                   help="interior samples n (default 5000 in 2D, 10000 voxels in 3D)")
    g.add_argument("--directions", type=int, default=d.directions,
                   help="base directions m (default 36 in 2D, 64 axes in 3D)")
    g.add_argument("--threshold", type=float, default=d.threshold,
                   help="pyramidality threshold y* (default: from 0.95 down until a cover exists)")
    g.add_argument("--max-parts", type=int, default=d.max_parts, help=f"largest part count to consider (default {d.max_parts})")
    g.add_argument("--overlap", action="store_true", help="overlapping cover (CP-SAT set cover)")
    g.add_argument("--method", default=d.method.value, help=f"{' or '.join(m.value for m in Method)} "
                   "(exact: CP-SAT, the default; greedy: the paper's baseline)")
    g.add_argument("--time-limit", type=float, default=d.time_limit_s, help=f"CP-SAT time limit per solve in its deterministic seconds: the same answer under any load "
                        f"(default {d.time_limit_s:g})")
    g.add_argument("--seed", type=int, default=d.seed)
    g.add_argument("--planar-cuts", type=int, default=d.planar_cuts,
                   help=f"try the N best single planar cuts as alternatives (default {d.planar_cuts}; 0: the paper's covers only)")
    g.add_argument("--cut-pairs", type=int, default=d.cut_pairs,
                   help=f"3D: also the N best pairs of planar cuts (a half of a good cut cut again; not in the "
                        f"paper; default {d.cut_pairs}; 0: none)")
    bsp = g.add_mutually_exclusive_group()
    bsp.add_argument("--bsp", dest="bsp", action="store_const", const=True, default=None,
                     help="3D: always also cover with the atoms of a recursive planar-cut search (not in the paper; "
                          "finds 3+ part answers where one cut is not enough). Default: only when no answer of "
                          "the paper's stages or the planar cuts is nearly support-free (seconds to a minute more)")
    bsp.add_argument("--no-bsp", dest="bsp", action="store_const", const=False, help="3D: never search")
    g.add_argument("--part-cost", type=float, default=d.part_cost_mm3, metavar="MM3",
                   help=f"BSP covers: what one more part is worth, in mm³ of support (default {d.part_cost_mm3:g})")
    g.add_argument("--strict-pyramidal", action="store_true",
                   help="3D: only the paper's strict pyramidality (default: also covers whose parts' overhangs "
                        "stay within the profile's printable slope)")
    g.add_argument("--rank", default=DEFAULT_RANK.value,
                   help="3D: order the alternatives by the cost model: " + ", ".join(r.value for r in RankBy)
                        + f" (default {DEFAULT_RANK.value}), or none (the paper's order, no cost model)")
    g.add_argument("--connectors", default="pins", help="pins (default) or none")
    g.add_argument("--jobs", type=int, default=None, metavar="N",
                   help=f"processes side by side: 3D ranking cuts and costs the alternatives in them (default: the CPU "
                        f"count, at most {MAX_JOBS}); verify: also the slicer runs (default 2)")
    if exporting:
        g.add_argument("--no-export", action="store_true", help="3D: do not cut and write part files")


def options_from_args(args: argparse.Namespace, *, profile=None, **overrides) -> Options:
    """:class:`Options` from the arguments :func:`add_pipeline_options` added (``overrides`` win)."""
    params = Params(samples=args.samples, directions=args.directions, threshold=args.threshold,
                    max_parts=args.max_parts, method=args.method, overlap=args.overlap,
                    time_limit_s=args.time_limit, seed=args.seed, planar_cuts=args.planar_cuts,
                    cut_pairs=args.cut_pairs, bsp=args.bsp,
                    part_cost_mm3=args.part_cost)
    rank = None if str(args.rank).lower() == "none" else args.rank
    kw = dict(params=params, rank=rank, strict_pyramidal=args.strict_pyramidal, profile=profile,
              connectors=args.connectors, export=not getattr(args, "no_export", False),
              jobs=args.jobs or default_jobs())
    kw.update(overrides)
    return Options(**kw)


def decompose_model(source: str | Path | Shape, out_dir: str | Path, options: Options = Options(), *,
                    progress: Reporter | None = None) -> Result:
    """Decompose ``source`` (a path, or a loaded :class:`Shape`) into ``out_dir``; returns the :class:`Result`
    (``Result.to_summary()`` is the summary.json written).

    3D meshes also get the slope-aware covers with the printable slope of ``options.profile`` unless
    ``strict_pyramidal`` or ``params.slope_deg`` is set.
    """
    from .decompose.pipeline import decompose  # here, not at import: the command line does not need it

    progress = progress or Silent()
    t0 = time.perf_counter()  # after the engine's import, as timing_s always was
    progress.stage("loading")
    shape = source if isinstance(source, Shape) else load_shape(source)
    params = slope_params(options.params, shape.dimension, profile=options.profile,
                          strict_pyramidal=options.strict_pyramidal)
    workers = None
    if _ranked(shape, options.rank, options.export) and options.jobs >= 2:
        from .result.ranking import RankingWorkers

        # the whole's orientation search (the ranking's longest job) on a second core beside the engine
        workers = RankingWorkers.start(shape.mesh, options.profile, jobs=options.jobs)
    try:
        decomp = decompose(shape, params, progress=progress)
        return write_result(decomp, out_dir, params=params, export=options.export, connectors=options.connectors,
                            profile=options.profile, rank=options.rank, picture=options.picture, progress=progress,
                            t0=t0, jobs=options.jobs, workers=workers)
    finally:
        if workers is not None:
            workers.close()


def _ranked(shape: Shape, rank, export: bool) -> bool:
    """Whether a run's alternatives are ordered by the cost model (3D, exported, a cost-model rank)."""
    return bool(rank) and shape.dimension == 3 and export and RankBy.parse(rank, what="rank") is not RankBy.PD_SCORE


def slope_params(params: Params, dimension: int, *, profile=None, strict_pyramidal: bool = False) -> Params:
    """``params`` with ``slope_deg`` from the profile's support threshold (3D, unless strict or already set)."""
    if strict_pyramidal:
        return replace(params, slope_deg=None)
    if dimension != 3 or params.slope_deg is not None:
        return params
    from costmodel.profiles import load_profile

    prof = load_profile(profile)  # a PrinterProfile passes through
    return replace(params, slope_deg=float(prof.effective_threshold_deg))


def write_result(decomp: Decomposition, out_dir: str | Path, *, params: Params, export: bool = True,
                 connectors: str = "pins", profile=None, rank: str | None = None, picture: bool = True,
                 progress: Reporter | None = None, t0: float | None = None, jobs: int = 1,
                 workers=None) -> Result:
    """Rank ``decomp``'s alternatives (3D, cost model), export the best once, draw the picture, and write
    summary.json + labels.npz into ``out_dir``; returns the :class:`Result`.

    Steps: typed :class:`~slicerplug.result.model.Result` from the run -> (3D, ``rank``) ordered by the cost
    model in memory -> (3D, ``export``) the best's parts cut, placed and written -> picture -> the files.
    workers : :class:`~slicerplug.result.ranking.RankingWorkers` started before the engine (the ranking
        runs in them; ``jobs`` is then not used)
    """
    from .result.files import write_result as write_files
    from .result.summary import part_polygons, result_from_decomposition

    progress = progress or Silent()
    shape: Shape = decomp.shape
    out_dir = Path(out_dir)
    ranked = bool(rank) and shape.dimension == 3 and export
    if _ranked(shape, rank, export):
        from .decompose.alternatives import pareto_alternatives

        kept = pareto_alternatives(decomp)  # only these are worth cutting and costing
        from .result.costcuts import costed_cuts

        t_cuts = time.perf_counter()
        seed = next((s for s in kept if s.source == "planar_cut"), None)  # the engine's best cut, split further
        costed = (costed_cuts(decomp, shape.mesh, profile, seed=seed, max_parts=params.max_parts, progress=progress)
                  if params.max_parts >= 2 else [])  # models of moderate size only
        decomp = replace(decomp, alternatives=kept + costed, best=kept[0],
                         timing_s={**decomp.timing_s, "cost_cuts": round(time.perf_counter() - t_cuts, 4)},
                         counts={**decomp.counts, "cost_cuts": len(costed)})
    polygons = ({ai: part_polygons(decomp, sol) for ai, sol in enumerate(decomp.alternatives)}
                if shape.dimension == 2 else None)
    result = result_from_decomposition(decomp, params=params, polygons=polygons)
    with atomic_dir(out_dir) as tmp:
        if ranked:
            from .result.ranking import rank_result

            progress.stage("ranking by the cost model")
            result = rank_result(result, shape.mesh, profile=profile, rank=rank, jobs=jobs, workers=workers,
                                 progress=progress)
        if shape.dimension == 3 and export:
            progress.stage("exporting parts")
            _export_best(result, shape.mesh, tmp, connectors=connectors, profile=profile, progress=progress)
        if picture:  # after ranking: the best's parts and the saving summary.json ends up with
            progress.stage("picture")
            (tmp / "decomposition.png").write_bytes(_picture(result, decomp, tmp))
            result.picture = "decomposition.png"
        if t0 is not None:
            result.timing_s["end_to_end"] = round(time.perf_counter() - t0, 4)
        write_files(result, tmp)
    progress.close()
    return result


def _export_best(result, mesh, folder: Path, *, connectors: str, profile, progress) -> None:
    """Cut, place and write the best alternative's parts into ``folder``; their export fields go into it."""
    from .parts.export import export_all

    best = result.best
    res = export_all(mesh, best.labels, result.origin, result.pitch, best.ups, folder, connectors=connectors,
                     profile=profile, reporter=progress)
    summ = res.summary()
    # exported parts are named part_NN.stl after their index + 1; a part the cuts left empty is missing
    # from the export and keeps "file": None
    by_id = {int(ep["file"][5:7]): ep for ep in summ["parts"] if ep.get("file")}
    for part in best.parts:
        ep = by_id.get(part.id)
        part.export = {k: v for k, v in ep.items() if k != "index"} if ep else {"file": None}
    best.export = {k: v for k, v in summ.items() if k != "parts"}


def _picture(result, decomp: Decomposition, folder: Path) -> bytes:
    """decomposition.png of the result's best: titled with its own ``estimated_saving``."""
    from .report import picture

    best = result.best
    title = (f"{Path(result.input).name}: {best.part_count} part(s), "
             f"estimated saving {best.estimated_saving:.1%}")
    if result.dimension == 2:
        import shapely

        polys = [shapely.from_wkt(p.polygon_wkt) for p in best.parts]
        return picture.polygon_picture(polys, [p.up for p in best.parts], title=title)
    if any(p.export.get("file") for p in best.parts):  # a part the cuts left empty has no file
        import trimesh

        meshes = [trimesh.load(folder / p.export["file"], force="mesh") if p.export.get("file") else None
                  for p in best.parts]
        parts = picture.parts_from_print_frame([(m.vertices, m.faces) if m else None for m in meshes],
                                               [p.export.get("to_print_frame") for p in best.parts])
    else:  # no part files (--no-export): the parts' voxels
        parts = picture.parts_from_labels(best.labels, result.origin, result.pitch, [p.up for p in best.parts])
    return picture.decomposition_picture(parts, title=title)
