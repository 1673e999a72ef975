"""``slicerplug postprocess [--strict] [--model PATH] [--decompose] [--report] [--profile P] GCODE``.

Run by PrusaSlicer / SuperSlicer / OrcaSlicer from "Post-processing scripts" (the G-code path is the
last argument) and by the Cura script. Adds our cost block to the G-code without changing a toolpath
byte. Any failure leaves the file untouched, prints one line on stderr and exits 0 (so the slicer
still exports), or 2 with ``--strict``.
"""
from __future__ import annotations

import os
import sys

from ..app import add_pipeline_options
from ._common import add_profile_option, add_quiet_option


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "postprocess", help="slicer post-processing: add a cost / support-saving comment block to a G-code file",
        description="Evaluate a G-code file (per-feature filament, mass, cost, time) and write a comment block "
                    "'; slicerplug begin' ... '; slicerplug end' near its top. When support is at least 10%% of "
                    "the filament and the source model is known (--model, or a model with the G-code's name "
                    "beside it), the predicted saving of decomposing it is added. Toolpath bytes never change; "
                    "the file is replaced atomically; on failure it is left untouched and the exit code is 0 "
                    "unless --strict. Reads SLIC3R_PP_OUTPUT_NAME from the environment.")
    p.add_argument("gcode", metavar="GCODE", help="the G-code file, changed in place (PrusaSlicer passes it last)")
    p.add_argument("--model", default=None, metavar="PATH", help="source model (STL/3MF/OBJ) to predict the saving")
    p.add_argument("--decompose", action="store_true",
                   help="also export the parts into <name>.slicerplug-parts/ beside the output")
    p.add_argument("--report", action="store_true", help="also write <name>.slicerplug.html beside the output")
    p.add_argument("--strict", action="store_true", help="exit 2 on any failure (default: warn and exit 0)")
    add_pipeline_options(p, exporting=False)  # the predicted saving: decomposed as by `slicerplug decompose`
    add_profile_option(p)
    add_quiet_option(p)
    p.set_defaults(func=run)


def run(args) -> int:
    try:
        from .cost import _profile
        from slicerplug.app import options_from_args
        from slicerplug.integrations.prusaslicer import postprocess_gcode

        result = postprocess_gcode(args.gcode, model=args.model, decompose=args.decompose, report=args.report,
                                   profile=_profile(args), strict=args.strict,
                                   options=options_from_args(args))
    except KeyboardInterrupt:
        raise
    except Exception as exc:  # noqa: BLE001 - a post-processor must never break the slicer's export
        msg = " ".join(str(exc).split()) or type(exc).__name__
        if isinstance(exc, OSError) and getattr(exc, "filename", None) and str(exc.filename) not in msg:
            msg = f"{exc.filename}: {msg}"
        if str(args.gcode) not in msg:
            msg = f"{args.gcode}: {msg}"
        print(f"slicerplug postprocess: left unchanged: {msg}", file=sys.stderr)
        return 2 if args.strict else 0
    for w in result.warnings:
        print(f"slicerplug postprocess: warning: {w}", file=sys.stderr)
    if not args.quiet:
        c = result.cost
        sup = c["support_filament_mm"]
        line = (f"slicerplug: {os.fspath(result.path)}: {c['filament_mm']:.0f} mm filament, {c['mass_g']:.1f} g, "
                f"support {sup / c['filament_mm']:.0%}" if c["filament_mm"] > 0 else
                f"slicerplug: {os.fspath(result.path)}: no extrusion")
        sv = result.saving
        if sv and sv.get("estimated_saving") is not None and (sv.get("part_count") or 0) > 1 \
                and sv["estimated_saving"] > 0:
            line += (f"; decomposing into {result.saving.get('part_count')} parts saves "
                     f"{result.saving['estimated_saving']:.0%} of it")
        print(line)
    return 0
