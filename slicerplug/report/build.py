"""Collect everything the HTML report shows: cost-model figures of the whole model and of each
ranked decomposition for every profile, pictures, thumbnails, measured G-code figures, verify.json.

:func:`collect` returns a :class:`ReportData`: ``data`` is a JSON-ready dict (embedded verbatim in
the page, so tests and scripts can read the figures back), ``images`` maps a key to PNG bytes.

Frames: the whole model is costed in its best orientation (``costmodel.estimate(up=None)``); each
part is costed as exported (print frame, +z up, standing on the bed).
"""
from __future__ import annotations

import datetime as _dt
import json
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from costmodel.jsonsafe import json_safe

from ..errors import InputError
from ..progress import Reporter, Silent

SCHEMA = "slicerplug.report/1"
PART_COST_KEYS = ("support_volume_mm3", "support_filament_mm", "model_filament_mm", "filament_mm", "mass_g",
                  "support_mass_g", "cost", "time_s")


@dataclass
class ReportData:
    data: dict
    images: dict[str, bytes] = field(default_factory=dict)


def _saving(whole: float, parts: float) -> float | None:
    """1 - parts / whole; None when the whole is 0 (nothing to save)."""
    return None if whole <= 0 else 1.0 - parts / whole


def find_model(summary: dict, summary_path: Path, model: str | Path | None) -> Path:
    """The input mesh of a result: ``model`` if given, else ``summary["input"]`` as written, or
    relative to the result folder."""
    if model is not None:
        return Path(model)
    name = summary.get("input")
    if not isinstance(name, str) or not name:
        raise InputError(summary_path, "has no 'input' entry; pass the model with --model")
    for cand in (Path(name), summary_path.parent / name, summary_path.parent / Path(name).name):
        if cand.is_file():
            return cand
    raise InputError(summary_path, f"its input model {name!r} was not found; pass it with --model")


def read_summary(path: str | Path) -> tuple[dict, Path]:
    """Load ``OUT/summary.json`` (``path`` may be the folder); returns (document, path)."""
    from ..result.files import read_summary as read

    return read(path, dimension=3, why="the report compares print costs of meshes")


def read_verify(folder: Path) -> dict | None:
    """``verify.json`` beside summary.json, read defensively: None if absent or unreadable."""
    p = folder / "verify.json"
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return json_safe(doc) if isinstance(doc, dict) else None


def _decompositions(summary: dict) -> list[dict]:
    """[{source, label, part_count, estimated_saving, pd_score, parts}] — best first, then alternatives."""
    out = [{"source": "best", "alt_index": None, **{k: summary.get(k) for k in (
        "part_count", "estimated_saving", "pd_score")}, "parts": summary["parts"]}]
    for k, alt in enumerate(summary.get("alternatives") or []):
        if isinstance(alt, dict) and isinstance(alt.get("parts"), list):
            out.append({"source": f"alternative {k + 1}", "alt_index": k, **{key: alt.get(key) for key in (
                "part_count", "estimated_saving", "pd_score")}, "parts": alt["parts"]})
    return out


def _part_meshes(dec: dict, folder: Path, mesh, labels_path: Path, profile) -> tuple[list, list]:
    """Print-frame trimesh parts of one decomposition and their ``to_print_frame`` (4, 4) transforms
    (None when unknown): the exported files when present, else cut now (no connectors)."""
    import trimesh

    files = [p.get("file") for p in dec["parts"]]
    if dec["alt_index"] is None and files and all(isinstance(f, str) and (folder / f).is_file() for f in files):
        meshes = [trimesh.load(folder / f, force="mesh") for f in files]
        frames = [np.asarray(p["to_print_frame"], dtype=np.float64) if np.shape(p.get("to_print_frame")) == (4, 4)
                  else None for p in dec["parts"]]
        return meshes, frames
    from ..parts.export import export_all
    from ..result.files import read_labels

    labels, origin, pitch = read_labels(labels_path, alternative=dec["alt_index"])
    ups = np.array([p["up"] for p in dec["parts"]], dtype=np.float64)
    with tempfile.TemporaryDirectory(prefix="slicerplug-report-") as tmp:
        res = export_all(mesh, labels, origin, pitch, ups, Path(tmp), connectors="none", profile=profile,
                         plate=False, reporter=Silent())
    by_index = {p.index: p for p in res.parts}
    parts = [by_index.get(i) for i in range(len(dec["parts"]))]
    return ([p.mesh if p else None for p in parts],
            [np.asarray(p.to_print_frame, dtype=np.float64) if p else None for p in parts])


def _assembly(meshes: list, frames: list) -> bytes | None:
    """Picture of the parts, exploded and on the plate (None if a transform is missing)."""
    from .picture import decomposition_picture, part_color, parts_from_print_frame

    kept = [(i, m, t) for i, (m, t) in enumerate(zip(meshes, frames)) if m is not None]
    if not kept or any(t is None for _, _, t in kept):
        return None
    parts = parts_from_print_frame([(m.vertices, m.faces) for _, m, _ in kept], [t for _, _, t in kept],
                                   colors=[part_color(i) for i, _, _ in kept])
    return decomposition_picture(parts, width_px=900, height_px=430)


def _sum_layers(costs: list) -> tuple[list, list]:
    """Per-layer support volume summed over parts printed side by side (same layer grid)."""
    n = max((len(c.layer_z_mm) for c in costs), default=0)
    total = np.zeros(n)
    z = np.zeros(n)
    for c in costs:
        m = len(c.layer_z_mm)
        total[:m] += c.layer_support_volume_mm3
        if m == n:
            z = np.asarray(c.layer_z_mm, dtype=np.float64)
    return z.round(4).tolist(), total.round(4).tolist()


def _gcode_block(whole_path, part_paths, profile, progress: Reporter) -> dict:
    from costmodel.gcode import evaluate_gcode

    def one(path):
        progress.stage(f"evaluating {Path(path).name}")
        d = evaluate_gcode(path, profile=profile).to_dict()
        layers = d.pop("layers", None) or []
        d["layer_z_mm"] = [row.get("z_mm") for row in layers]
        d["layer_support_filament_mm"] = [row.get("support_filament_mm", 0.0) for row in layers]
        return json_safe(d)

    block: dict = {"whole": one(whole_path) if whole_path else None,
                   "parts": [one(p) for p in part_paths]}
    if block["parts"]:
        keys = ("filament_mm", "support_filament_mm", "mass_g", "cost", "time_s")
        block["parts_total"] = {k: float(sum((p.get(k) or 0.0) for p in block["parts"])) for k in keys}
    if block["whole"] and block["parts"]:
        block["saving"] = {k: _saving(block["whole"].get(k) or 0.0, block["parts_total"][k])
                           for k in block["parts_total"]}
    return block


def collect(summary_path: str | Path, *, profiles: list | None = None, model: str | Path | None = None,
            gcode: str | Path | None = None, gcode_parts: list | None = None, decompositions: int = 4,
            thumbnails: bool = True, progress: Reporter | None = None) -> ReportData:
    """Gather the report of the result at ``summary_path`` (OUT/summary.json or OUT).

    profiles : profile specs (names, paths or PrinterProfile), first = the main one; None = default
    decompositions : how many of the summary's decompositions (best first) to cost and show
    gcode, gcode_parts : measured G-code of the whole model and of the parts (optional)
    """
    if decompositions < 1:
        raise ValueError(f"decompositions must be >= 1, got {decompositions}")
    summary, spath = read_summary(summary_path)
    return _collect_impl(summary, spath, list(profiles or [None]), model, gcode, list(gcode_parts or []),
                         decompositions, thumbnails, progress or Silent())


def _collect_impl(summary, spath, profile_specs, model, gcode, gcode_parts, n_dec, thumbnails, progress):
    from costmodel.mesh.cost import estimate
    from costmodel.profiles import load_profile

    from .picture import decomposition_picture, part_color, part_thumbnail, parts_from_labels
    from ..input.shape import load_shape
    from ..result.files import read_labels

    folder = spath.parent
    profiles = [load_profile(p) for p in profile_specs]
    names = []
    for p in profiles:  # two specs can share a name (e.g. overrides): keep columns distinct
        name, i = p.name, 2
        while name in names:
            name, i = f"{p.name} ({i})", i + 1
        names.append(name)
    model_path = find_model(summary, spath, model)
    progress.stage(f"loading {model_path.name}")
    shape = load_shape(model_path)
    if shape.dimension != 3:
        raise InputError(model_path, "the report needs a 3D mesh")
    mesh = shape.mesh
    labels_path = folder / "labels.npz"
    decs = _decompositions(summary)[:n_dec]
    images: dict[str, bytes] = {}
    whole: dict = {}
    whole_costs = {}
    for name, prof in zip(names, profiles):
        progress.stage(f"whole model, best orientation ({name})")
        c = estimate(mesh, prof)
        whole_costs[name] = c
        whole[name] = json_safe(c.to_dict(layers=True))
    for di, dec in enumerate(decs):
        progress.stage(f"decomposition {di + 1}/{len(decs)}: {dec['part_count']} parts ({dec['source']})")
        parts, frames = _part_meshes(dec, folder, mesh, labels_path, profiles[0])
        picture = _assembly(parts, frames) if thumbnails else None
        if picture is None and labels_path.is_file():
            try:
                labels, origin, pitch = read_labels(labels_path, alternative=dec["alt_index"])
                pieces = parts_from_labels(labels, origin, pitch, [p["up"] for p in dec["parts"]])
                picture = decomposition_picture(pieces, width_px=900, height_px=430) if pieces else None
            except InputError:  # labels.npz without this alternative: no picture
                picture = None
        if picture is not None:
            images[f"dec_{di}"] = picture
        dec["parts"] = [json_safe({k: p.get(k) for k in ("id", "up", "pyramidality", "size", "file", "volume_mm3")
                                if k in p}) for p in dec["parts"]]
        dec["missing_parts"] = [p["id"] for p, m in zip(dec["parts"], parts) if m is None]
        dec["costs"] = {}
        for name, prof in zip(names, profiles):
            if len([m for m in parts if m is not None]) == 1:
                pcs = [whole_costs[name]]  # one part is the model printed whole, best orientation
            else:
                pcs = [estimate(m, prof, up=(0.0, 0.0, 1.0)) for m in parts if m is not None]
            totals = {k: float(sum(getattr(c, k) for c in pcs)) for k in PART_COST_KEYS}
            w = whole_costs[name]
            z, sup = _sum_layers(pcs)
            dec["costs"][name] = {
                "parts": [json_safe({k: getattr(c, k) for k in PART_COST_KEYS}) for c in pcs],
                "totals": json_safe(totals),
                "saving": json_safe({k: _saving(getattr(w, k), totals[k]) for k in (
                    "support_volume_mm3", "filament_mm", "mass_g", "cost", "time_s")}),
                "layer_z_mm": z, "layer_support_volume_mm3": sup}
        if thumbnails:
            for pi, m in enumerate(parts):
                if m is not None:
                    progress.advance(pi + 1, len(parts), "thumbnails")
                    images[f"thumb_{di}_{pi}"] = part_thumbnail(m.vertices, m.faces,
                                                                color=part_color(pi))
    main = names[0]
    order = sorted(range(len(decs)), key=lambda i: (-(decs[i]["costs"][main]["saving"]["support_volume_mm3"] or 0.0),
                                                    decs[i]["part_count"] or 0, i))
    for rank, i in enumerate(order, start=1):
        decs[i]["rank"] = rank
    decs = [decs[i] for i in order]
    # images were keyed by the summary order; re-key by the shown order
    images = _rekey(images, order)
    data = {
        "schema": SCHEMA,
        "created": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
        "input": str(model_path),
        "summary": str(spath),
        "profiles": names,
        "ranked_by": f"cost-model support saving ({main})",
        "whole": whole,
        "pipeline": json_safe({k: summary.get(k) for k in ("part_count", "estimated_saving", "pd_score", "method",
                                                         "status", "pym_threshold", "whole", "params")}),
        "decompositions": decs,
        "gcode": None,
        "verify": read_verify(folder),
    }
    if gcode or gcode_parts:
        data["gcode"] = _gcode_block(gcode, gcode_parts, profiles[0], progress)
    progress.stage("writing the page")
    return ReportData(data=data, images=images)


def _rekey(images: dict[str, bytes], order: list[int]) -> dict[str, bytes]:
    """Rename ``dec_I`` / ``thumb_I_J`` from summary index I to shown position."""
    pos = {old: new for new, old in enumerate(order)}
    out = {}
    for key, png in images.items():
        kind, _, rest = key.partition("_")
        first, sep, tail = rest.partition("_")
        out[f"{kind}_{pos[int(first)]}{sep}{tail}"] = png
    return out
