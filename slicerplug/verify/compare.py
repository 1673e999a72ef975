"""Real-slicer proof of a saving: slice the whole model and every exported part, measure the support.

``verify_summary(OUT/summary.json)`` reads a decomposition (DESIGN.md contract), slices

- the whole model in its best orientation — the one of :func:`costmodel.cost.candidate_orientations`
  with the least support estimated by the cost model (reported, with every candidate), and
- every part file exactly as written (already in print orientation, base on z = 0),

with the same profile and supports on, in parallel (``jobs``), using PrusaSlicer or CuraEngine
(:mod:`slicerplug.verify.slicers`). Every G-code goes through :func:`costmodel.gcode.evaluate_gcode`:
support (``support`` + ``support_interface`` features), total filament, mass, time and money.

measured saving = 1 - support(parts) / support(whole), on support plastic volume. It is ``None`` (n/a)
when the whole needs (almost) no support (< ``min_support_mm3``) or when a part could not be measured.
Next to it: the decomposition's own ``estimated_saving`` (summary.json: the cost model's saving of the
chosen alternative when the decomposition was ranked, the default; else the paper's deficit saving), the
cost model's saving on the part files as exported (pins included), and the gaps in percentage points. The document is written atomically to
``verify.json`` beside the summary. A part that fails (unreadable file, slicer crash or timeout) is
reported in its own row; the other rows keep their figures. A part that does not touch the bed
(min z of the file != 0) is reported and still sliced (both slicers drop it onto the bed).
"""
from __future__ import annotations

import os
import shutil
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from costmodel.profiles import PrinterProfile, load_profile

from ..errors import InputError
from ..fileio import atomic_write_json
from ..progress import Reporter, Silent
from .slicers import SlicerTool, find_slicer, slice_stl, write_settings

SCHEMA = "slicerplug.verify/1"
BED_TOLERANCE_MM = 0.05  # a part whose lowest point is further than this from z = 0 "does not touch the bed"
_FIGURES = ("support_volume_mm3", "support_filament_mm", "support_mass_g", "filament_mm", "volume_mm3",
            "mass_g", "cost", "time_s")


@dataclass(frozen=True)
class _Job:
    key: str  # "whole" or "part_01"
    stl: str
    gcode: str


def _load_summary(path: Path) -> tuple[Path, dict]:
    from ..result.files import read_summary

    doc, path = read_summary(path, dimension=3, why="verify slices meshes")
    parts = doc.get("parts") or []
    if not any(p.get("file") for p in parts):
        raise InputError(path, "the summary lists no part files (was it written with --no-export?)")
    return path, doc


def _model_path(summary_path: Path, doc: dict) -> Path:
    raw = doc.get("input")
    if not raw:
        raise InputError(summary_path, "the summary does not name its input model")
    for cand in (Path(raw), summary_path.parent / raw, summary_path.parent / Path(raw).name):
        if cand.is_file():
            return cand
    raise InputError(raw, f"input model of {summary_path} not found")


def _measure(gcode: str, profile: PrinterProfile) -> dict:
    from costmodel.gcode import evaluate_gcode

    c = evaluate_gcode(gcode, profile=profile)
    sup = [c.per_feature[f] for f in ("support", "support_interface")]
    out = {"support_volume_mm3": sum(r["volume_mm3"] for r in sup),
           "support_filament_mm": sum(r["filament_mm"] for r in sup),
           "support_mass_g": sum(r["mass_g"] for r in sup),
           "filament_mm": c.filament_mm, "volume_mm3": c.volume_mm3, "mass_g": c.mass_g, "cost": c.cost,
           "time_s": c.time_s}
    out = {k: float(v) for k, v in out.items()}
    if c.truncated:
        out["warning"] = "G-code looks truncated"
    return out


def _run_job(tool: SlicerTool, job: _Job, profile: PrinterProfile, settings_file: str | None,
             timeout_s: float) -> dict:
    run = slice_stl(tool, job.stl, job.gcode, profile, settings_file=settings_file, timeout_s=timeout_s)
    row = {"slice_wall_s": round(run.wall_s, 3)}
    if not run.ok:
        return {**row, "status": "failed", "error": run.error}
    try:
        row.update(_measure(run.gcode, profile))
    except Exception as exc:  # noqa: BLE001 - any evaluator failure belongs in this row only
        return {**row, "status": "failed", "error": f"G-code evaluation failed: {exc}"}
    return {**row, "status": "ok"}


def _read_part(path: Path):
    """(mesh or None, min z or None, problem or None) for one part file."""
    import trimesh

    if not path.is_file():
        return None, None, "part file not found"
    if path.stat().st_size == 0:
        return None, None, "part file is empty"
    try:
        mesh = trimesh.load(str(path), force="mesh", process=False)
        v = np.asarray(mesh.vertices, dtype=np.float64)
    except Exception as exc:  # noqa: BLE001 - trimesh raises many types for bad files
        return None, None, f"part file unreadable ({exc})"
    if v.ndim != 2 or len(v) == 0 or len(mesh.faces) == 0:
        return None, None, "part file holds no triangles"
    if not np.isfinite(v).all():
        return None, None, "part file has NaN or infinite coordinates"
    return mesh, float(v[:, 2].min()), None


def _saving(parts_mm3: float, whole_mm3: float, min_support_mm3: float) -> float | None:
    if whole_mm3 < min_support_mm3:
        return None
    return 1.0 - parts_mm3 / whole_mm3


def verify_summary(summary: str | os.PathLike, *, slicer: str = "auto", slicer_path: str | None = None,
                   profile: PrinterProfile | str | None = None, jobs: int = 2, keep_gcode: str | None = None,
                   timeout_s: float = 600.0, min_support_mm3: float = 5.0, write: bool = True,
                   progress: Reporter | None = None) -> dict:
    """Slice the whole model and its parts with a real slicer; returns (and writes) the verify document.

    ``summary``: ``OUT/summary.json`` or ``OUT``. ``slicer``: auto | prusaslicer | curaengine.
    ``keep_gcode``: folder to keep the G-code in (``whole.gcode``, ``part_01.gcode``, ...).
    ``timeout_s``: per slicer run. Raises :class:`~slicerplug.errors.SlicerNotFound` (no slicer) and
    :class:`~slicerplug.errors.InputError` (bad summary or missing model); part failures go in their rows.
    """
    if int(jobs) < 1:
        raise ValueError(f"jobs must be >= 1, got {jobs}")
    if not timeout_s > 0:
        raise ValueError(f"timeout_s must be > 0, got {timeout_s}")
    if not min_support_mm3 >= 0:
        raise ValueError(f"min_support_mm3 must be >= 0, got {min_support_mm3}")
    prof = load_profile(profile)  # a PrinterProfile passes through
    tool = find_slicer(slicer, path=slicer_path)
    summary_path, doc = _load_summary(Path(summary))
    return _verify_impl(summary_path, doc, tool, prof, jobs=int(jobs), keep_gcode=keep_gcode,
                        timeout_s=float(timeout_s), min_support_mm3=float(min_support_mm3), write=write,
                        progress=progress or Silent())


def _verify_impl(summary_path: Path, doc: dict, tool: SlicerTool, prof: PrinterProfile, *, jobs: int,
                 keep_gcode: str | None, timeout_s: float, min_support_mm3: float, write: bool,
                 progress: Reporter) -> dict:
    import trimesh

    from costmodel.mesh.cost import estimate, place

    from ..input.shape import load_shape

    t0 = time.perf_counter()
    model = _model_path(summary_path, doc)
    progress.stage("choosing the whole model's orientation (cost model)")
    whole_mesh = load_shape(model).mesh
    w_est = estimate(whole_mesh, prof)  # best of candidate_orientations: least estimated support
    whole = {"file": str(model), "up": [round(x, 6) for x in w_est.up],
             "orientation_candidates": [{"up": [round(x, 6) for x in u], "estimated_support_volume_mm3": round(s, 3)}
                                        for u, s, _t in w_est.candidates],
             "costmodel": {"support_volume_mm3": w_est.support_volume_mm3, "filament_mm": w_est.filament_mm,
                           "time_s": w_est.time_s}}
    parts, part_meshes = [], {}
    for i, p in enumerate(doc["parts"]):
        row = {"id": p.get("id", i + 1), "file": p.get("file"), "notes": []}
        if not p.get("file"):
            # the exporter gave this part no volume (its voxels went to neighbours): nothing to print
            row.update(status="skipped", notes=[str(p.get("missing", "no part file"))])
            parts.append(row)
            continue
        mesh, zmin, problem = _read_part(summary_path.parent / p["file"])
        if zmin is not None:
            row["min_z_mm"] = round(zmin, 4)
            if abs(zmin) > BED_TOLERANCE_MM:
                row["notes"].append(f"does not touch the bed (min z = {zmin:.3f} mm); the slicer drops it onto the bed")
        if problem:
            row["notes"].append(problem)
        if mesh is not None:
            part_meshes[i] = mesh
        parts.append(row)
    progress.stage("cost model on the parts")
    for i, mesh in part_meshes.items():
        try:
            e = estimate(mesh, prof, up=(0.0, 0.0, 1.0))
            parts[i]["costmodel"] = {"support_volume_mm3": e.support_volume_mm3, "filament_mm": e.filament_mm,
                                     "time_s": e.time_s}
        except Exception as exc:  # noqa: BLE001 - one bad part must not lose the others
            parts[i]["notes"].append(f"cost model failed: {exc}")

    with tempfile.TemporaryDirectory(prefix="slicerplug-verify-") as tmp:
        whole_stl = Path(tmp) / "whole.stl"
        trimesh.Trimesh(place(np.asarray(whole_mesh.vertices), w_est.up), np.asarray(whole_mesh.faces),
                        process=False).export(str(whole_stl))
        settings_file = write_settings(tool, prof, tmp)
        jobs_list = [_Job("whole", str(whole_stl), str(Path(tmp) / "whole.gcode"))]
        for i, p in enumerate(doc["parts"]):
            if not p.get("file"):
                continue
            key = Path(p["file"]).stem or f"part_{i + 1:02d}"
            jobs_list.append(_Job(f"{i}:{key}", str(summary_path.parent / p["file"]),
                                  str(Path(tmp) / f"{i:03d}_{key}.gcode")))
        progress.stage(f"slicing with {tool.name}")
        results: dict[str, dict] = {}
        with ThreadPoolExecutor(max_workers=max(1, min(jobs, len(jobs_list)))) as pool:
            futs = {j.key: pool.submit(_run_job, tool, j, prof, settings_file, timeout_s) for j in jobs_list}
            for n, (key, fut) in enumerate(futs.items()):
                results[key] = fut.result()
                progress.advance(n + 1, len(futs), "runs")
        kept = _keep(jobs_list, results, keep_gcode)
    whole.update(results["whole"])
    if "whole" in kept:
        whole["gcode"] = kept["whole"]
    for job in jobs_list[1:]:
        i = int(job.key.split(":", 1)[0])
        parts[i].update(results[job.key])
        if job.key in kept:
            parts[i]["gcode"] = kept[job.key]
    return _finish(summary_path, doc, tool, prof, whole, parts, min_support_mm3=min_support_mm3, write=write,
                   t0=t0)


def _keep(jobs_list, results, keep_gcode) -> dict[str, str]:
    if keep_gcode is None:
        return {}
    out_dir = Path(keep_gcode)
    out_dir.mkdir(parents=True, exist_ok=True)
    kept = {}
    for j in jobs_list:
        if results[j.key].get("status") == "ok":
            name = "whole.gcode" if j.key == "whole" else f"{j.key.split(':', 1)[1]}.gcode"
            dst = out_dir / name
            tmp_dst = out_dir / f".{name}.tmp"
            shutil.copyfile(j.gcode, tmp_dst)
            os.replace(tmp_dst, dst)
            kept[j.key] = str(dst)
    return kept


def _finish(summary_path, doc, tool, prof, whole, parts, *, min_support_mm3, write, t0) -> dict:
    ok_parts = [p for p in parts if p.get("status") == "ok"]
    printed = [p for p in parts if p.get("status") != "skipped"]
    complete = whole.get("status") == "ok" and len(ok_parts) == len(printed)
    totals = {k: float(sum(p[k] for p in ok_parts)) for k in _FIGURES}
    measured = _saving(totals["support_volume_mm3"], whole["support_volume_mm3"], min_support_mm3) \
        if complete else None
    cm_parts = [p.get("costmodel") for p in printed]
    cm_saving = None
    if all(c is not None for c in cm_parts):
        cm_saving = _saving(sum(c["support_volume_mm3"] for c in cm_parts),
                            whole["costmodel"]["support_volume_mm3"], min_support_mm3)
    est = doc.get("estimated_saving")
    problems = []
    if whole.get("status") != "ok":
        problems.append(f"whole model: {whole.get('error')}")
    for p in parts:
        name = p["file"] or f"part {p['id']}"
        if p.get("status") == "failed":
            problems.append(f"{name}: {p.get('error')}")
        problems += [f"{name}: {n}" for n in p["notes"] if p.get("status") != "failed"]
    if complete and measured is None:
        reason = (f"the whole model needs no support with {tool.name} "
                  f"({whole['support_volume_mm3']:.1f} mm³ < {min_support_mm3:g} mm³): nothing to save")
        if totals["support_volume_mm3"] >= min_support_mm3:
            reason += f"; the parts need {totals['support_volume_mm3']:.1f} mm³ (cutting adds support)"
    elif not complete:
        reason = "not every run succeeded: no measured saving"
    else:
        reason = None
    out = {
        "schema": SCHEMA,
        "summary": str(summary_path),
        "input": doc.get("input"),
        "slicer": {"name": tool.name, "executable": tool.executable},
        "profile": prof.name,
        "complete": complete,
        "whole": whole,
        "parts": parts,
        "parts_total": totals,
        "measured_saving": measured,
        "measured_saving_note": reason,
        "estimated_saving": est,
        "costmodel_saving": cm_saving,
        "gap_points": None if measured is None or est is None else round(100.0 * (measured - float(est)), 2),
        "costmodel_gap_points": None if measured is None or cm_saving is None
        else round(100.0 * (measured - cm_saving), 2),
        "problems": problems,
        "timing_s": {"total": round(time.perf_counter() - t0, 3)},
    }
    if write:
        atomic_write_json(summary_path.parent / "verify.json", out)
    return out
