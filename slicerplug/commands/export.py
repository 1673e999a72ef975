"""``slicerplug export OUT/summary.json --alternative K``: cut and write another ranked alternative.

Nothing is recomputed: the labels come from ``OUT/labels.npz`` (``labels_alt_K``, or ``labels`` for
``--alternative best``), the up-vectors from ``summary.json`` ``alternatives[K].parts`` and the mesh
from summary.json ``input``. The result folder (default ``OUT/alternative_K``) is a complete
decomposition folder of its own: part files, plate, ``labels.npz`` and a ``summary.json`` whose top
level is the chosen alternative.
"""
from __future__ import annotations

import argparse
import io
import json
from pathlib import Path

import numpy as np

from ..errors import InputError
from ._common import add_profile_option, add_quiet_option

_ALT_KEYS = ("part_count", "estimated_saving", "deficit_saving", "pd_score", "k", "pym_threshold", "status",
             "parts", "cost", "saving_per_part")


def register(sub) -> None:
    p = sub.add_parser("export", help="write the parts of another alternative of a decomposition",
                       description="Cut the input mesh along a stored alternative of a 3D decomposition and "
                                   "write its parts (STL), pins and 3MF plate, without recomputing it.")
    p.add_argument("summary", help="summary.json written by `slicerplug decompose`")
    p.add_argument("--alternative", default="0", metavar="K",
                   help="index into summary.json 'alternatives' (0 = the first alternative), or 'best'")
    p.add_argument("--connectors", default="pins", help="pins (default) or none")
    p.add_argument("-o", "--out", default=None, metavar="DIR",
                   help="output folder (default: next to summary.json, alternative_K/)")
    add_profile_option(p)
    add_quiet_option(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..parts.export import ConnectorKind, export_all
    from ..fileio import atomic_dir, atomic_write_bytes, atomic_write_json
    from ..progress import reporter

    summary_path = Path(args.summary)
    doc = _read_summary(summary_path)
    kind = ConnectorKind.parse(args.connectors, what="connectors")
    alt_key = str(args.alternative).strip().lower()
    alts = doc.get("alternatives") or []
    if alt_key == "best":
        entry, array_key, tag = {k: doc[k] for k in _ALT_KEYS if k in doc}, "labels", "best"
    else:
        try:
            k = int(alt_key)
        except ValueError:
            raise ValueError(f"--alternative must be an integer or 'best', got {args.alternative!r}") from None
        if not 0 <= k < len(alts):
            raise InputError(summary_path, f"has {len(alts)} alternative(s); --alternative {k} does not exist"
                             + (f" (valid: 0..{len(alts) - 1} or best)" if alts else " (use --alternative best)"))
        entry, array_key, tag = dict(alts[k]), f"labels_alt_{k}", f"alternative_{k}"
    labels_path = summary_path.parent / "labels.npz"
    labels, origin, pitch, arrays = _read_labels(labels_path, array_key)
    parts = entry.get("parts") or []
    try:
        ups = np.array([p["up"] for p in parts], dtype=np.float64).reshape(-1, 3)
    except (KeyError, TypeError, ValueError):
        raise InputError(summary_path, f"{tag}: every part needs an 'up' vector") from None
    if len(ups) < int(labels.max()) + 1:
        raise InputError(summary_path, f"{tag} lists {len(ups)} parts but {labels_path.name} {array_key} uses "
                                       f"{int(labels.max()) + 1}")
    mesh = _read_input_mesh(doc, summary_path)
    profile = None
    if args.profile or args.set:
        from costmodel.profiles import load_profile

        profile = load_profile(args.profile, overrides=args.set)
    out = Path(args.out) if args.out else summary_path.parent / tag
    rep = reporter(quiet=args.quiet)
    with atomic_dir(out) as tmp:
        res = export_all(mesh, labels, origin, pitch, ups, tmp, connectors=kind.value, profile=profile, reporter=rep)
        new = dict(doc)
        for key in _ALT_KEYS:
            new.pop(key, None)
        new.update(entry)
        summ = res.summary()
        new["parts"] = [{**pd, **ep} for pd, ep in zip(parts, summ["parts"])]
        new["export"] = {key: v for key, v in summ.items() if key != "parts"}
        new["exported_from"] = {"summary": str(summary_path), "alternative": tag}
        new["alternatives"] = []
        buf = io.BytesIO()
        np.savez_compressed(buf, labels=labels, origin=origin, pitch=np.float64(pitch))
        atomic_write_bytes(tmp / "labels.npz", buf.getvalue())
        atomic_write_json(tmp / "summary.json", new)
    rep.close()
    if not args.quiet:
        files = ", ".join([p.file for p in res.parts] + [p.file for p in res.pins] + res.plates)
        print(f"{tag}: {len(res.parts)} part(s), {len(res.pins)} pin(s) -> {out}: {files}")
        for w in res.warnings:
            print(f"  warning: {w}")
    return 0


def _read_summary(path: Path) -> dict:
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(path, "file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(path, f"cannot be read ({exc})") from None
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(path, f"is not JSON ({exc.msg} at line {exc.lineno})") from None
    if not isinstance(doc, dict) or not str(doc.get("schema", "")).startswith("slicerplug.decomposition/"):
        raise InputError(path, "is not a slicerplug summary.json (no 'schema': 'slicerplug.decomposition/...')")
    if doc.get("dimension") != 3:
        raise InputError(path, "is a 2D decomposition; only 3D decompositions have parts to export")
    return doc


def _read_labels(path: Path, key: str):
    if not path.exists():
        raise InputError(path, "file not found (it is written by `slicerplug decompose` next to summary.json)")
    try:
        with np.load(path) as z:
            arrays = {k: z[k] for k in z.files}
    except (OSError, ValueError) as exc:
        raise InputError(path, f"cannot be read as .npz ({exc})") from None
    missing = [k for k in (key, "origin", "pitch") if k not in arrays]
    if missing:
        have = sorted(k for k in arrays if k.startswith("labels"))
        raise InputError(path, f"has no {', '.join(missing)} (arrays: {', '.join(have) or 'none'})")
    labels = arrays[key]
    if labels.ndim != 3 or not np.issubdtype(labels.dtype, np.integer) or labels.max(initial=-1) < 0:
        raise InputError(path, f"{key} is not a 3D label grid with labelled voxels")
    return labels, np.asarray(arrays["origin"], dtype=np.float64), float(arrays["pitch"]), arrays


def _read_input_mesh(doc: dict, summary_path: Path):
    from ..input.shape import load_shape

    name = doc.get("input")
    if not name:
        raise InputError(summary_path, "has no 'input' mesh path")
    candidates = [Path(name)] if Path(name).is_absolute() else [Path(name), summary_path.parent / name]
    for cand in candidates:
        if cand.exists():
            shape = load_shape(cand)
            if shape.dimension != 3 or shape.mesh is None:
                raise InputError(cand, "is not a 3D mesh")
            return shape.mesh
    raise InputError(name, f"input mesh named in {summary_path} not found (looked in {', '.join(map(str, candidates))})")
