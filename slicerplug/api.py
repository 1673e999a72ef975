"""One call from an input file to a result folder: what ``slicerplug decompose`` and batch runs do.

``decompose_file(INPUT, OUT)`` loads and validates the shape, runs the pipeline, writes
``OUT/summary.json`` (DESIGN.md contract), ``OUT/labels.npz`` (3D), the picture, and for 3D inputs the
part files and plate (unless ``export=False``). Everything is written to a temp folder first and moved
into ``OUT`` at the end, ``summary.json`` last, so a reader never sees half a result.
"""
from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path

from .decompose.pipeline import Decomposition, Params, decompose
from .fileio import atomic_dir, atomic_write_json
from .progress import Reporter, Silent
from .ranking import RankBy
from .shape import Shape, load_shape


def decompose_file(input_path: str | Path, out_dir: str | Path, *, params: Params = Params(),
                   export: bool = True, connectors: str = "pins", profile=None, rank: str | None = None,
                   picture: bool = True, strict_pyramidal: bool = False,
                   progress: Reporter | None = None) -> dict:
    """Decompose ``input_path`` into ``out_dir``; returns the summary document.

    3D meshes also get the slope-aware covers (issue 5 item 5) with the printable slope of
    ``profile`` unless ``strict_pyramidal`` or ``params.slope_deg`` is set.
    """
    progress = progress or Silent()
    t0 = time.perf_counter()
    progress.stage("loading")
    shape = load_shape(input_path)
    params = slope_params(params, shape.dimension, profile=profile, strict_pyramidal=strict_pyramidal)
    decomp = decompose(shape, params, progress=progress)
    return write_result(decomp, out_dir, params=params, export=export, connectors=connectors,
                        profile=profile, rank=rank, picture=picture, progress=progress, t0=t0)


def slope_params(params: Params, dimension: int, *, profile=None, strict_pyramidal: bool = False) -> Params:
    """``params`` with ``slope_deg`` from the profile's support threshold (3D, unless strict or already set)."""
    if strict_pyramidal:
        return replace(params, slope_deg=None)
    if dimension != 3 or params.slope_deg is not None:
        return params
    from costmodel.profiles import PrinterProfile, load_profile

    prof = profile if isinstance(profile, PrinterProfile) else load_profile(profile)
    return replace(params, slope_deg=float(prof.effective_threshold_deg))


def write_result(decomp: Decomposition, out_dir: str | Path, *, params: Params, export: bool = True,
                 connectors: str = "pins", profile=None, rank: str | None = None, picture: bool = True,
                 progress: Reporter | None = None, t0: float | None = None) -> dict:
    """Write summary.json, labels.npz, picture and (3D) parts of ``decomp`` into ``out_dir``."""
    from . import summary

    progress = progress or Silent()
    shape: Shape = decomp.shape
    out_dir = Path(out_dir)
    if rank and RankBy.parse(rank, what="rank") is not RankBy.PD_SCORE and shape.dimension == 3 and export:
        from .decompose.alternatives import pareto_alternatives

        kept = pareto_alternatives(decomp)  # only these are worth cutting and costing
        decomp = replace(decomp, alternatives=kept, best=kept[0])
    with atomic_dir(out_dir) as tmp:
        exported, polygons = {}, {}
        if shape.dimension == 2:
            for ai, sol in enumerate(decomp.alternatives):
                polygons[ai] = summary.part_polygons(decomp, sol)
        elif export:
            from .export import export_all

            progress.stage("exporting parts")
            labels = summary.label_grid(decomp, decomp.best)
            ups = [p.up for p in decomp.best.parts]
            res = export_all(shape.mesh, labels, decomp.grid.origin, decomp.grid.pitch, ups, tmp,
                             connectors=connectors, profile=profile, reporter=progress)
            exported[0] = res.summary()
        doc = summary.summary_dict(decomp, params=params, exported=exported, polygons=polygons)
        if shape.dimension == 3:
            (tmp / "labels.npz").write_bytes(summary.labels_npz_bytes(decomp))
        if rank and shape.dimension == 3 and export:
            from .ranking import rank_summary

            progress.stage("ranking by the cost model")
            doc = rank_summary(doc, shape.mesh, tmp, profile=profile, rank=rank, connectors=connectors)
        if picture:  # after ranking: the best's parts and the saving summary.json ends up with
            progress.stage("picture")
            (tmp / "decomposition.png").write_bytes(_picture(decomp, doc, polygons, tmp))
            doc["picture"] = "decomposition.png"
        if t0 is not None:
            doc["timing_s"]["end_to_end"] = round(time.perf_counter() - t0, 4)
        atomic_write_json(tmp / "summary.json", doc)
    progress.close()
    return doc


def _picture(decomp: Decomposition, doc: dict, polygons: dict, folder: Path) -> bytes:
    """decomposition.png of the summary ``doc``'s best: titled with its own ``estimated_saving``."""
    from .report import picture

    title = (f"{Path(decomp.shape.path).name}: {doc['part_count']} part(s), "
             f"estimated saving {doc['estimated_saving']:.1%}")
    if decomp.shape.dimension == 2:
        return picture.polygon_picture(polygons[0], [p["up"] for p in doc["parts"]], title=title)
    if any(p.get("file") for p in doc["parts"]):  # a part the cuts left empty has no file
        import trimesh

        meshes = [trimesh.load(folder / p["file"], force="mesh") if p.get("file") else None for p in doc["parts"]]
        parts = picture.parts_from_print_frame([(m.vertices, m.faces) if m else None for m in meshes],
                                               [p.get("to_print_frame") for p in doc["parts"]])
    else:  # no part files (--no-export): the parts' voxels
        from .summary import label_grid

        parts = picture.parts_from_labels(label_grid(decomp, decomp.best), decomp.grid.origin, decomp.grid.pitch,
                                          [p["up"] for p in doc["parts"]])
    return picture.decomposition_picture(parts, title=title)
