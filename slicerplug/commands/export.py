"""``slicerplug export OUT/summary.json --alternative K``: cut and write another ranked alternative.

Nothing is recomputed: the labels come from ``OUT/labels.npz`` (``labels_alt_K``, or ``labels`` for
``--alternative best``), the up-vectors from ``summary.json`` ``alternatives[K].parts`` and the mesh
from summary.json ``input``. The result folder (default ``OUT/alternative_K``) is a complete
decomposition folder of its own: part files, plate, ``labels.npz`` and a ``summary.json`` whose top
level is the chosen alternative.
"""
from __future__ import annotations

import argparse
from pathlib import Path

from ..errors import InputError
from ._common import add_profile_option, add_quiet_option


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
    from ..fileio import atomic_dir
    from ..parts.export import ConnectorKind, export_all
    from ..progress import reporter
    from ..result.files import read_labels, read_result, read_summary, write_result

    summary_path = Path(args.summary)
    doc, summary_path = read_summary(summary_path, dimension=3, why="only 3D decompositions have parts to export")
    kind = ConnectorKind.parse(args.connectors, what="connectors")
    alt_key = str(args.alternative).strip().lower()
    n_alts = len(doc.get("alternatives") or [])
    if alt_key == "best":
        index, tag = None, "best"
    else:
        try:
            index = int(alt_key)
        except ValueError:
            raise ValueError(f"--alternative must be an integer or 'best', got {args.alternative!r}") from None
        if not 0 <= index < n_alts:
            raise InputError(summary_path, f"has {n_alts} alternative(s); --alternative {index} does not exist"
                             + (f" (valid: 0..{n_alts - 1} or best)" if n_alts else " (use --alternative best)"))
        tag = f"alternative_{index}"
    labels_path = summary_path.parent / "labels.npz"
    labels, origin, pitch = read_labels(labels_path, alternative=index)
    result = read_result(summary_path)
    chosen = result.alternatives[0 if index is None else index + 1]
    chosen.labels = labels
    try:
        ups = chosen.ups.reshape(-1, 3)
    except (TypeError, ValueError):
        raise InputError(summary_path, f"{tag}: every part needs an 'up' vector") from None
    if len(ups) < int(labels.max()) + 1:
        raise InputError(summary_path, f"{tag} lists {len(ups)} parts but {labels_path.name} "
                                       f"{'labels' if index is None else f'labels_alt_{index}'} uses {int(labels.max()) + 1}")
    mesh = _read_input_mesh(doc, summary_path)
    profile = None
    if args.profile or args.set:
        from costmodel.profiles import load_profile

        profile = load_profile(args.profile, overrides=args.set)
    out = Path(args.out) if args.out else summary_path.parent / tag
    rep = reporter(quiet=args.quiet)
    with atomic_dir(out) as tmp:
        res = export_all(mesh, labels, origin, pitch, ups, tmp, connectors=kind.value, profile=profile, reporter=rep)
        summ = res.summary()
        for part, ep in zip(chosen.parts, summ["parts"]):
            part.export = {k: v for k, v in ep.items() if k != "index"}
        chosen.export = {k: v for k, v in summ.items() if k != "parts"}
        result.alternatives = [chosen]
        result.origin, result.pitch, result.picture = origin, pitch, None
        result.extra["exported_from"] = {"summary": str(summary_path), "alternative": tag}
        write_result(result, tmp)
    rep.close()
    if not args.quiet:
        files = ", ".join([p.file for p in res.parts] + [p.file for p in res.pins] + res.plates)
        print(f"{tag}: {len(res.parts)} part(s), {len(res.pins)} pin(s) -> {out}: {files}")
        for w in res.warnings:
            print(f"  warning: {w}")
    return 0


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
