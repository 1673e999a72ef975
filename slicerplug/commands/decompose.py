"""``slicerplug decompose INPUT -o OUT``: approximate pyramidal decomposition (the main job)."""
from __future__ import annotations

import argparse
import json
import sys

from ..app import add_pipeline_options
from ._common import add_profile_option, add_quiet_option


def register(sub) -> None:
    p = sub.add_parser("decompose", help="cut a model into parts that print without support",
                       description="Approximate pyramidal decomposition (Hu et al. 2014) of a 2D or 3D "
                                   "shape; writes OUT/summary.json, a picture, and for meshes the parts "
                                   "(STL) and a 3MF plate.")
    p.add_argument("input", help="mesh (.stl .obj .off .ply .3mf) or 2D shape (.geojson .wkt .svg .png .gif .pgm)")
    p.add_argument("-o", "--out", required=True, help="output folder")
    add_pipeline_options(p)
    p.add_argument("--json", action="store_true", help="print summary.json to stdout")
    add_profile_option(p)
    add_quiet_option(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..app import decompose_model, options_from_args
    from ..progress import reporter

    profile = None
    if args.profile or args.set:
        from costmodel.profiles import load_profile

        profile = load_profile(args.profile, overrides=args.set)
    doc = decompose_model(args.input, args.out, options_from_args(args, profile=profile),
                          progress=reporter(quiet=args.quiet)).to_summary()
    if args.json:
        json.dump(doc, sys.stdout, indent=2)
        print()
    elif not args.quiet:
        _print_table(doc, args.out)
    return 0


def _print_table(doc: dict, out: str) -> None:
    source = doc.get("source", "cover")
    how = "" if source == "cover" else f" [{source.replace('_', ' ')}]"
    print(f"{doc['input']}: {doc['part_count']} part(s){how}, estimated saving {doc['estimated_saving']:.1%}, "
          f"pd_score {doc['pd_score']:.3f} ({doc['status']}, y*={doc['pym_threshold']})")
    for p in doc["parts"]:
        extra = f"  {p['file']}" if "file" in p else ""
        up = ", ".join(f"{v:+.3f}" for v in p["up"])
        print(f"  part {p['id']}: up ({up})  pyramidality {p['pyramidality']:.3f}  size {p['size']:.4g}{extra}")
    if doc["alternatives"]:
        alts = ", ".join(f"{a['part_count']} parts {a['estimated_saving']:.0%}"
                         + ("" if a.get("source", "cover") == "cover" else f" ({a['source'].replace('_', ' ')})")
                         for a in doc["alternatives"])
        print(f"  alternatives: {alts}")
    print(f"  written to {out}/summary.json")
