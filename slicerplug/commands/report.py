"""``slicerplug report MODEL|OUT/summary.json [--profile P ...] [--gcode G --gcode-parts P...] -o report.html``."""
from __future__ import annotations

import argparse
from pathlib import Path

from ..app import add_pipeline_options
from ._common import add_profile_option, add_quiet_option


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "report", help="one self-contained HTML page: the model printed whole vs its decompositions",
        description="Compare printing a model whole (best orientation) with its ranked decompositions: "
                    "pictures, per-part thumbnails, support/filament/time/cost and savings, support per "
                    "layer, several printer profiles side by side, and measured figures from G-code. "
                    "Given a mesh, it is decomposed first (parts are written to --out).")
    p.add_argument("input", metavar="MODEL|SUMMARY",
                   help="a mesh to decompose, or an existing result (OUT/summary.json or the OUT folder)")
    p.add_argument("-o", "--output", required=True, metavar="REPORT.html", help="HTML file to write")
    p.add_argument("--out", default=None, metavar="DIR",
                   help="MODEL input: result folder for the decomposition (default REPORT_parts beside the page)")
    p.add_argument("--model", default=None, help="SUMMARY input: the model mesh, when summary.json's path is stale")
    p.add_argument("--decompositions", type=int, default=4, metavar="N",
                   help="how many decompositions (best first) to cost and show (default 4)")
    p.add_argument("--gcode", default=None, metavar="WHOLE.gcode", help="G-code of the model printed whole")
    p.add_argument("--gcode-parts", nargs="+", default=[], metavar="PART.gcode", help="G-code of the parts")
    p.add_argument("--no-thumbnails", action="store_true", help="skip the per-part pictures (faster)")
    add_pipeline_options(p, exporting=False)  # MODEL input: as `slicerplug decompose`
    add_profile_option(p, multiple=True)
    add_quiet_option(p)
    p.set_defaults(func=run)


def _is_result(path: Path) -> bool:
    return path.name == "summary.json" or path.suffix.lower() == ".json" or (path.is_dir()
                                                                             and (path / "summary.json").is_file())


def run(args: argparse.Namespace) -> int:
    from costmodel.profiles import load_profile

    from ..errors import InputError
    from ..progress import reporter
    from ..report import write_report

    if args.decompositions < 1:
        raise ValueError(f"--decompositions must be >= 1, got {args.decompositions}")
    for g in ([args.gcode] if args.gcode else []) + list(args.gcode_parts):
        if not Path(g).is_file():
            raise InputError(g, "file not found")
    specs = args.profile or [None]
    profiles = [load_profile(s, overrides=args.set) for s in specs]
    out_html = Path(args.output)
    src = Path(args.input)
    rep = reporter(quiet=args.quiet)
    try:
        if _is_result(src):
            summary = src
        else:
            from ..app import decompose_model, options_from_args

            out = Path(args.out) if args.out else out_html.with_name(out_html.stem + "_parts")
            rep.stage(f"decomposing {src.name}")
            decompose_model(src, out, options_from_args(args, profile=profiles[0]), progress=_KeepOpen(rep))
            summary = out / "summary.json"
        report = write_report(summary, out_html, profiles=profiles, model=args.model, gcode=args.gcode,
                              gcode_parts=args.gcode_parts, decompositions=args.decompositions,
                              thumbnails=not args.no_thumbnails, progress=rep)
    finally:
        rep.close()
    if not args.quiet:
        d = report.data
        prof = d["profiles"][0]
        w = d["whole"][prof]
        print(f"{d['input']}: whole needs {w['support_volume_mm3']:.0f} mm³ support ({prof})")
        for dec in d["decompositions"]:
            s = dec["costs"][prof]["saving"]["support_volume_mm3"]
            print(f"  #{dec['rank']}: {dec['part_count']} parts, support saved "
                  f"{'-' if s is None else f'{s:.0%}'} ({dec['source']})")
        print(f"  written to {out_html}")
    return 0


class _KeepOpen:
    """Forward stages to a reporter but not ``close`` (the report keeps using it)."""

    def __init__(self, rep) -> None:
        self._rep = rep

    def stage(self, name: str) -> None:
        self._rep.stage(name)

    def advance(self, done: int, total: int, what: str = "") -> None:
        self._rep.advance(done, total, what)

    def close(self) -> None:
        pass
