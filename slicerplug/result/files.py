"""The only reader and writer of a result folder: ``summary.json`` and ``labels.npz`` (DESIGN.md contract).

``summary.json`` carries ``"schema": "slicerplug.decomposition/1"``; a reader meets other versions
with a message naming both. ``labels.npz`` holds ``labels`` (the best), ``labels_alt_K`` (alternative
K), ``origin`` (3,) and ``pitch``: voxel (i, j, k) has its centre at ``origin + pitch * (i, j, k)``.
"""
from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..fileio import atomic_write_bytes, atomic_write_json
from .model import SCHEMA, Alternative, Result

_SCHEMA_NAME = SCHEMA.split("/")[0]


def summary_path(path: str | Path) -> Path:
    """``OUT/summary.json`` for a result folder or the file itself."""
    p = Path(path)
    return p / "summary.json" if p.is_dir() else p


def read_summary(path: str | Path, *, dimension: int | None = None, why: str = "") -> tuple[dict, Path]:
    """The summary.json document of a result (``path``: the file or its folder), schema checked.

    dimension : require a 2D or 3D result (the message says which one it is, and ``why``)
    Raises :class:`InputError` naming the file: missing, not JSON, not a slicerplug decomposition,
    another schema version, or the wrong dimension.
    """
    p = summary_path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(p, "file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(p, f"cannot be read ({exc})") from None
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(p, f"is not JSON ({exc.msg} at line {exc.lineno})") from None
    schema = str(doc.get("schema", "")) if isinstance(doc, dict) else ""
    if not schema.startswith(_SCHEMA_NAME + "/"):
        raise InputError(p, f"is not a slicerplug decomposition (a summary.json with 'schema': '{SCHEMA}')")
    if schema != SCHEMA:
        raise InputError(p, f"has schema {schema!r}; this slicerplug reads {SCHEMA!r} (re-run `slicerplug decompose`)")
    if not isinstance(doc.get("parts"), list):
        raise InputError(p, "is not a slicerplug summary.json (no 'parts' list)")
    if dimension is not None and doc.get("dimension") != dimension:
        raise InputError(p, f"is a {doc.get('dimension')}D decomposition, not {dimension}D" + (f": {why}" if why else ""))
    return doc, p


def read_labels(path: str | Path, *, alternative: int | None = None) -> tuple[np.ndarray, np.ndarray, float]:
    """(labels (nx, ny, nz) int, origin (3,), pitch) of the best (``alternative=None``) or of alternative K.

    ``path``: ``labels.npz`` or its folder. Raises :class:`InputError` naming the file and what is missing.
    """
    p = Path(path)
    p = p / "labels.npz" if p.is_dir() else p
    key = "labels" if alternative is None else f"labels_alt_{alternative}"
    if not p.exists():
        raise InputError(p, "file not found (it is written by `slicerplug decompose` next to summary.json)")
    try:
        with np.load(p) as z:
            arrays = {k: z[k] for k in z.files}
    except (OSError, ValueError) as exc:
        raise InputError(p, f"cannot be read as .npz ({exc})") from None
    missing = [k for k in (key, "origin", "pitch") if k not in arrays]
    if missing:
        have = sorted(k for k in arrays if k.startswith("labels"))
        raise InputError(p, f"has no {', '.join(missing)} (arrays: {', '.join(have) or 'none'})")
    labels = arrays[key]
    if labels.ndim != 3 or not np.issubdtype(labels.dtype, np.integer) or labels.max(initial=-1) < 0:
        raise InputError(p, f"{key} is not a 3D label grid with labelled voxels")
    return labels, np.asarray(arrays["origin"], dtype=np.float64), float(arrays["pitch"])


def read_result(path: str | Path) -> Result:
    """A :class:`Result` from a result folder (or its summary.json); 3D results carry their label grids."""
    doc, p = read_summary(path)
    grids: list[np.ndarray | None] = [None] * (1 + len(doc.get("alternatives") or []))
    origin = pitch = None
    if doc.get("dimension") == 3 and (p.parent / "labels.npz").exists():
        with np.load(p.parent / "labels.npz") as z:
            origin, pitch = np.asarray(z["origin"], dtype=np.float64), float(z["pitch"])
            grids = [z["labels"] if "labels" in z else None] + [
                z[f"labels_alt_{k}"] if f"labels_alt_{k}" in z else None for k in range(len(grids) - 1)]
    best = Alternative.from_dict(doc, grids[0])
    alts = [Alternative.from_dict(a, g) for a, g in zip(doc.get("alternatives") or [], grids[1:])]
    known = {"schema", "input", "dimension", "method", "overlap", "part_count", "parts", "estimated_saving",
             "deficit_saving", "pd_score", "status", "source", "pym_threshold", "k", "cost", "saving_per_part",
             "export", "whole", "alternatives", "counts", "params", "notes", "timing_s", "ranking", "picture"}
    return Result(input=str(doc.get("input", "")), dimension=int(doc["dimension"]), method=str(doc.get("method", "")),
                  overlap=bool(doc.get("overlap", False)), alternatives=[best, *alts], whole=doc.get("whole", {}),
                  counts=doc.get("counts", {}), params=doc.get("params", {}), notes=doc.get("notes", []),
                  timing_s=doc.get("timing_s", {}), origin=origin, pitch=pitch, ranking=doc.get("ranking"),
                  picture=doc.get("picture"), extra={k: v for k, v in doc.items() if k not in known})


def write_result(result: Result, folder: str | Path) -> dict:
    """Write ``labels.npz`` (3D) and then ``summary.json`` into ``folder``; returns the summary document."""
    folder = Path(folder)
    if result.dimension == 3 and result.best.labels is not None:
        buf = io.BytesIO()
        np.savez_compressed(buf, **result.label_arrays())
        atomic_write_bytes(folder / "labels.npz", buf.getvalue())
    doc = result.to_summary()
    atomic_write_json(folder / "summary.json", doc)
    return doc
