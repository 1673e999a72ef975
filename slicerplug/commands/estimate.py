"""``slicerplug estimate MESH``: what printing a mesh costs (support, filament, mass, money, time)."""
from __future__ import annotations

import json
import sys

from slicerplug.commands._common import add_profile_option, add_quiet_option, parse_vector
from slicerplug.errors import InputError


def register(subparsers) -> None:
    p = subparsers.add_parser("estimate", help="estimate support, filament, cost and time of printing a mesh",
                              description="Slice MESH with the built-in layer slicer and estimate what printing "
                                          "it costs. Without --up the best of a few orientations is chosen.")
    p.add_argument("mesh", metavar="MESH", help="3D mesh (.stl .obj .off .ply .3mf), millimetres")
    add_profile_option(p)
    p.add_argument("--up", type=lambda s: parse_vector(s, dim=3), default=None, metavar="X,Y,Z",
                   help="direction of the mesh (input frame) printed as +z; default: best candidate")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--layers", action="store_true", help="with --json: include per-layer arrays")
    p.add_argument("--verbose", action="store_true", help="list ignored profile keys and every orientation tried")
    add_quiet_option(p)
    p.set_defaults(func=run)


def _load_mesh(path: str):
    from slicerplug.input.shape import load_shape

    shape = load_shape(path)
    if shape.dimension != 3 or shape.mesh is None:
        raise InputError(path, "estimate needs a 3D mesh, got a 2D shape")
    return shape.mesh


def run(args) -> int:
    from costmodel import estimate, load_profile
    from slicerplug.progress import reporter

    profile = load_profile(args.profile, overrides=args.set, verbose=args.verbose)
    mesh = _load_mesh(args.mesh)
    progress = reporter(quiet=args.quiet)
    try:
        progress.stage("slicing and estimating")
        cost = estimate(mesh, profile, up=args.up)
    finally:
        progress.close()
    if args.json:
        d = {"schema": "slicerplug.estimate/1", "input": args.mesh}
        d.update(cost.to_dict(layers=args.layers))
        json.dump(d, sys.stdout, indent=1)
        sys.stdout.write("\n")
        return 0
    up = ", ".join(f"{x:.3g}" for x in cost.up)
    lines = [
        f"{args.mesh}: profile {cost.profile}, up ({up}), {cost.layers} layers, {cost.height_mm:.1f} mm tall",
        f"  support   {cost.support_filament_mm:10.0f} mm filament  {cost.support_volume_mm3 / 1000:8.2f} cm3"
        f"  {cost.support_mass_g:7.1f} g",
        f"  model     {cost.model_filament_mm:10.0f} mm filament  {cost.model_volume_mm3 / 1000:8.2f} cm3",
        f"  total     {cost.filament_mm:10.0f} mm filament  {cost.mass_g:8.1f} g  cost {cost.cost:.2f}"
        f"  time {cost.time_s / 3600:.2f} h",
    ]
    if args.verbose and cost.candidates:
        lines.append("  orientations tried (up: support mm3, time s):")
        for u, s, t in cost.candidates:
            lines.append(f"    ({', '.join(f'{x:+.3f}' for x in u)}): {s:10.1f} mm3  {t:8.0f} s")
    print("\n".join(lines))
    return 0
