"""``slicerplug verify OUT/summary.json|MODEL``: measure the support saving with a real slicer."""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

from costmodel.units import format_duration

from ..app import add_pipeline_options
from ._common import add_profile_option, add_quiet_option


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "verify", help="prove the saving: slice the whole model and the parts with PrusaSlicer or CuraEngine",
        description="Slice the whole model (in its best orientation) and every exported part with the same "
                    "profile and supports on, measure the support plastic in each G-code, and compare the "
                    "measured saving with the estimate. Writes verify.json beside summary.json. Given a "
                    "model instead of a summary, decomposes it first (into --out, else a temporary folder). "
                    "Exit status 1 when some run failed (reported in its row), 2 for a missing slicer.")
    p.add_argument("source", metavar="OUT/summary.json|MODEL",
                   help="a decomposition (summary.json or its folder) or a mesh to decompose first")
    p.add_argument("--slicer", default="auto", help="prusaslicer, curaengine or auto (default: the first found)")
    p.add_argument("--slicer-path", default=None, metavar="P", help="the slicer executable to use")
    add_profile_option(p)
    p.add_argument("--json", action="store_true", help="print verify.json to stdout instead of a table")
    p.add_argument("--keep-gcode", default=None, metavar="DIR", help="keep the measured G-code files in DIR")
    p.add_argument("--timeout", type=float, default=600.0, help="per slicer run, s (default 600)")
    p.add_argument("-o", "--out", default=None, help="MODEL input: folder for the decomposition and verify.json")
    add_pipeline_options(p, exporting=False)  # MODEL input: decomposed as by `slicerplug decompose`
    add_quiet_option(p)
    p.set_defaults(func=run)


def _is_summary(src: Path) -> bool:
    return src.is_dir() or src.suffix.lower() == ".json"


def run(args: argparse.Namespace) -> int:
    from costmodel.profiles import load_profile

    from ..progress import reporter
    from ..verify.slicers import find_slicer
    from ..verify.compare import verify_summary

    profile = load_profile(args.profile, overrides=args.set)
    find_slicer(args.slicer, path=args.slicer_path)  # fail fast (exit 2) before any decomposition
    src = Path(args.source)
    rep = reporter(quiet=args.quiet)
    try:
        if _is_summary(src):
            doc = verify_summary(src, slicer=args.slicer, slicer_path=args.slicer_path, profile=profile,
                                 jobs=args.jobs or 2, keep_gcode=args.keep_gcode, timeout_s=args.timeout, progress=rep)
        else:
            doc = _verify_model(src, args, profile, rep)
    finally:
        rep.close()
    if args.json:
        json.dump(doc, sys.stdout, indent=1, allow_nan=False)
        sys.stdout.write("\n")
    else:
        print_table(doc)
    return 0 if doc["complete"] else 1


def _verify_model(src: Path, args, profile, rep) -> dict:
    from ..app import decompose_model, options_from_args
    from ..verify.compare import verify_summary

    kw = dict(slicer=args.slicer, slicer_path=args.slicer_path, profile=profile, jobs=args.jobs or 2,
              keep_gcode=args.keep_gcode, timeout_s=args.timeout, progress=rep)
    options = options_from_args(args, profile=profile, picture=False)
    if args.out is not None:
        decompose_model(src, args.out, options, progress=rep)
        return verify_summary(Path(args.out) / "summary.json", **kw)
    with tempfile.TemporaryDirectory(prefix="slicerplug-verify-") as tmp:
        decompose_model(src, tmp, options, progress=rep)
        return verify_summary(Path(tmp) / "summary.json", write=False, **kw)


def _f(x, fmt: str) -> str:
    return "-" if x is None else format(x, fmt)


def print_table(doc: dict) -> None:
    """The whole-vs-parts table of a verify document (rich)."""
    from rich.console import Console
    from rich.table import Table

    console = Console(highlight=False)
    up = ", ".join(f"{v:+.3f}" for v in doc["whole"]["up"])
    t = Table(title=f"{doc['input']} — {doc['slicer']['name']}, profile {doc['profile']}")
    for col in ("print", "status", "support mm³", "filament mm", "mass g", "cost", "time"):
        t.add_column(col, justify="left" if col in ("print", "status") else "right")

    def row(name, r, bold=False):
        status = r.get("status", "ok")
        ok = status in ("ok", "skipped")
        cells = [name, status if ok else f"[red]{status}[/red]"]
        cells += [_f(r.get("support_volume_mm3"), ".1f"), _f(r.get("filament_mm"), ".0f"),
                  _f(r.get("mass_g"), ".2f"), _f(r.get("cost"), ".2f"),
                  format_duration(r.get("time_s"))]
        if r.get("notes") or r.get("error"):
            cells[0] += " *"
        t.add_row(*[f"[b]{c}[/b]" if bold else c for c in cells])

    row("whole", doc["whole"])
    for p in doc["parts"]:
        row(f"part {p['id']}", p)
    row("parts total", {**doc["parts_total"], "status": "ok" if doc["complete"] else "incomplete"}, bold=True)
    console.print(t)
    console.print(f"whole printed with up = ({up}) in the input frame, the least-support of "
                  f"{len(doc['whole']['orientation_candidates'])} candidate orientations (cost model); "
                  + ", ".join(f"part {p['id']} = {p['file']}" for p in doc["parts"] if p["file"]))
    m, e, c = doc["measured_saving"], doc["estimated_saving"], doc["costmodel_saving"]
    line = f"measured real saving: {'n/a' if m is None else f'{m:.1%}'}"
    line += f"   estimated (summary): {'n/a' if e is None else f'{e:.1%}'}"
    line += f"   cost model: {'n/a' if c is None else f'{c:.1%}'}"
    if doc["gap_points"] is not None:
        line += f"   gap: {doc['gap_points']:+.1f} points"
    console.print(line)
    if doc.get("measured_saving_note"):
        console.print(doc["measured_saving_note"])
    for prob in doc["problems"]:
        console.print(f"[yellow]* {prob}[/yellow]")
