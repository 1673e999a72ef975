"""``slicerplug decompose INPUT -o OUT``: approximate pyramidal decomposition (the main job)."""
from __future__ import annotations

import argparse
import json
import sys

from ._common import add_profile_option, add_quiet_option


def register(sub) -> None:
    p = sub.add_parser("decompose", help="cut a model into parts that print without support",
                       description="Approximate pyramidal decomposition (Hu et al. 2014) of a 2D or 3D "
                                   "shape; writes OUT/summary.json, a picture, and for meshes the parts "
                                   "(STL) and a 3MF plate.")
    p.add_argument("input", help="mesh (.stl .obj .off .ply .3mf) or 2D shape (.geojson .wkt .svg .png .gif .pgm)")
    p.add_argument("-o", "--out", required=True, help="output folder")
    p.add_argument("--samples", type=int, default=None,
                   help="interior samples n (default 5000 in 2D, 10000 voxels in 3D)")
    p.add_argument("--directions", type=int, default=None,
                   help="base directions m (default 36 in 2D, 64 axes in 3D)")
    p.add_argument("--threshold", type=float, default=None,
                   help="pyramidality threshold y* (default: from 0.95 down until a cover exists)")
    p.add_argument("--max-parts", type=int, default=8, help="largest part count to consider (default 8)")
    p.add_argument("--overlap", action="store_true", help="overlapping cover (CP-SAT set cover)")
    p.add_argument("--method", default="exact", help="exact (CP-SAT, default) or greedy (the paper's baseline)")
    p.add_argument("--time-limit", type=float, default=10.0, help="CP-SAT time limit per solve, s")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--no-export", action="store_true", help="3D: do not cut and write part files")
    p.add_argument("--connectors", default="pins", help="pins (default) or none")
    p.add_argument("--rank", default="saving_per_part",
                   help="3D: order the alternatives by the cost model — saving_per_part (default: real "
                        "support saving / part count), saving, filament, time, pd_score (the paper's eq. 6) "
                        "— or none (keep the paper's order, skip the cost model)")
    p.add_argument("--strict-pyramidal", action="store_true",
                   help="3D: only the paper's strict pyramidality (default: also covers whose parts' overhangs "
                        "stay within the profile's printable slope)")
    p.add_argument("--planar-cuts", type=int, default=4,
                   help="3D: try the N best single axis-normal cuts as alternatives; the cost model keeps the "
                        "best two (default 4; 0: none)")
    p.add_argument("--json", action="store_true", help="print summary.json to stdout")
    add_profile_option(p)
    add_quiet_option(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..api import decompose_file
    from ..decompose.pipeline import Params
    from ..progress import reporter

    params = Params(samples=args.samples, directions=args.directions, threshold=args.threshold,
                    max_parts=args.max_parts, method=args.method, overlap=args.overlap,
                    time_limit_s=args.time_limit, seed=args.seed, planar_cuts=args.planar_cuts)
    profile = None
    if args.profile or args.set:
        from costmodel.profiles import load_profile

        profile = load_profile(args.profile, overrides=args.set)
    rank = None if str(args.rank).lower() == "none" else args.rank
    doc = decompose_file(args.input, args.out, params=params, export=not args.no_export,
                         connectors=args.connectors, profile=profile, rank=rank,
                         strict_pyramidal=args.strict_pyramidal, progress=reporter(quiet=args.quiet))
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
