"""``slicerplug cost FILE.gcode [--profile P] [--json]``: what a G-code file costs, per feature."""
from __future__ import annotations

import json
import sys

from costmodel.units import format_duration

from ._common import add_profile_option, add_quiet_option


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "cost", help="filament, mass, money and print time of a G-code file, per feature type",
        description="Read G-code from PrusaSlicer, SuperSlicer, OrcaSlicer/BambuStudio or Cura and report "
                    "filament, volume, mass, cost and a firmware-like print time per feature and layer, "
                    "next to the slicer's own figures.")
    p.add_argument("gcode", metavar="FILE.gcode", help="G-code file (.gcode, .gco, .g, or gzip-compressed)")
    add_profile_option(p)
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.add_argument("--no-time", action="store_true", help="skip the print-time estimate (faster)")
    p.add_argument("--junction", default=None,
                   help="force the junction model: prusa, marlin_jerk, junction_deviation, klipper, cura")
    p.add_argument("--layers", action="store_true", help="also print the per-layer table")
    add_quiet_option(p)
    p.set_defaults(func=run)


def _profile(args):
    from costmodel import profiles

    name = getattr(args, "profile", None)
    sets = getattr(args, "set", None) or []
    if name is None and not sets:
        return None  # (before the loader's import: 30 ms of start-up for nothing)
    loader = getattr(profiles, "load_profile", None)
    if loader is not None:
        return loader(name, overrides=list(sets))
    if name is not None:
        raise ValueError(f"{name}: profile loading is not available in this build")
    prof = profiles.PrinterProfile()
    changes = {}
    for item in sets:
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or key not in profiles.PROFILE_FIELDS:
            raise ValueError(f"--set {item!r}: expected KEY=VALUE with a profile field name")
        typ = type(getattr(prof, key))
        try:
            changes[key] = (value.strip().lower() in ("1", "true", "yes", "on")) if typ is bool else typ(value)
        except ValueError:
            raise ValueError(f"--set {key}={value}: expected {typ.__name__}") from None
    return prof.replace(**changes)


def run(args) -> int:
    from costmodel.gcode import evaluate_gcode
    from costmodel.gcode.reading import keep_freed_memory
    from slicerplug.progress import reporter

    keep_freed_memory()  # this process only runs the evaluation: no page faults for its temporaries
    rep = reporter(quiet=getattr(args, "quiet", False))
    rep.stage(f"reading {args.gcode}")
    try:
        cost = evaluate_gcode(args.gcode, profile=_profile(args), planner=not args.no_time, junction=args.junction)
    finally:
        rep.close()
    if args.json:
        # no indent: json's C encoder (indented output goes through the pure-Python one, ~0.3 s on 100 MB runs)
        sys.stdout.write(json.dumps(cost.to_dict(), allow_nan=False))
        sys.stdout.write("\n")
        return 0
    _print_table(cost, layers=args.layers)
    return 0


def _print_table(cost, *, layers: bool) -> None:
    from rich.console import Console
    from rich.table import Table

    console = Console(highlight=False)
    title = f"{cost.source} — {cost.slicer}, flavor {cost.flavor}, planner {cost.junction}"
    t = Table(title=title)
    for col in ("feature", "filament mm", "volume mm³", "mass g", "cost", "time"):
        t.add_column(col, justify="left" if col == "feature" else "right")
    for name, row in cost.per_feature.items():
        if row["filament_mm"] == 0 and row["time_s"] == 0:
            continue
        t.add_row(name, f"{row['filament_mm']:.1f}", f"{row['volume_mm3']:.1f}", f"{row['mass_g']:.2f}",
                  f"{row['cost']:.2f}", format_duration(row["time_s"]))
    t.add_row("[b]total[/b]", f"[b]{cost.filament_mm:.1f}[/b]", f"{cost.volume_mm3:.1f}", f"{cost.mass_g:.2f}",
              f"{cost.cost:.2f}", f"[b]{format_duration(cost.time_s)}[/b]")
    rep = cost.slicer_reported
    if rep.get("filament_mm") is not None or rep.get("time_s") is not None:
        fil = rep.get("filament_mm")
        t.add_row(f"{cost.slicer} reported", "-" if fil is None else f"{fil:.1f}", "", "", "",
                  format_duration(rep.get("time_s")))
    console.print(t)
    console.print(f"material: Ø{cost.filament_diameter_mm:g} mm, {cost.density_g_cm3:g} g/cm³, "
                  f"{cost.cost_per_kg:g}/kg; limits from {cost.limits_from}; {cost.lines} lines, {cost.moves} moves")
    if cost.truncated:
        console.print("[yellow]warning: the file looks truncated (no end-of-print trailer)[/yellow]")
    if cost.unknown_commands:
        items = ", ".join(f"{k}×{v}" for k, v in list(cost.unknown_commands.items())[:12])
        console.print(f"unknown commands (ignored): {items}")
    if layers and cost.layers:
        lt = Table(title="layers")
        for col in ("#", "z mm", "filament mm", "support mm", "time"):
            lt.add_column(col, justify="right")
        for row in cost.layers:
            lt.add_row(str(row["index"]), "-" if row["z_mm"] is None else f"{row['z_mm']:.2f}",
                       f"{row['filament_mm']:.1f}", f"{row['support_filament_mm']:.1f}", format_duration(row["time_s"]))
        console.print(lt)
