"""Issue 5 item 5: what slope-aware candidates and the planar-cut alternatives change, by the cost model.

Three runs of `decompose_model` per mesh (default cost-model ranking `saving_per_part`, connectors none):
  strict       the paper's strict pyramidality only, no planar cuts (`--strict-pyramidal --planar-cuts 0`)
  slope        slope-aware covers added (printable slope from the profile), no planar cuts (`--planar-cuts 0`)
  slope+cuts   the default: slope-aware covers and the best single planar cuts
For each: the ranked best's part count, its cost-model support and saving vs the whole in its best
orientation, and the fewest parts among the costed alternatives that reach >= 90 % saving ("parts for
90 %"; '-' when none does). Meshes smaller than 20 mm or larger than 150 mm are scaled to 50 mm.

    python benchmarks/slope_and_cuts.py [--meshes a.stl,b.obj] [--profile prusa-mk4-pla]
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from planar_cut_baseline import DATA, DEFAULT, scaled  # noqa: E402

from slicerplug.app import Options, decompose_model  # noqa: E402
from slicerplug.decompose.pipeline import Params  # noqa: E402

MODES = {"strict": (Params(planar_cuts=0), True), "slope": (Params(planar_cuts=0), False),
         "slope+cuts": (Params(), False)}


def run(src: Path, out: Path, mode: str, profile) -> dict:
    params, strict = MODES[mode]
    t = time.perf_counter()
    doc = decompose_model(src, out, Options(params=params, rank="saving_per_part", picture=False, connectors="none",
                                           profile=profile, strict_pyramidal=strict)).to_summary()
    alts = [doc] + doc["alternatives"]
    good = [a["part_count"] for a in alts if a.get("estimated_saving", 0) >= 0.9]
    return {"parts": doc["part_count"], "source": doc.get("source"), "saving": doc["estimated_saving"],
            "support": doc["cost"]["totals"]["support_volume_mm3"],
            "whole": doc["ranking"]["whole"]["support_volume_mm3"], "p90": min(good) if good else None,
            "s": time.perf_counter() - t}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--meshes", default=DEFAULT)
    ap.add_argument("--profile", default=None)
    args = ap.parse_args()
    cols = " | ".join(f"{m}: parts | {m}: saving | {m}: parts for 90 %" for m in MODES)
    print(f"| mesh | whole support mm3 | {cols} | s |")
    print("|---|---|" + "---|---|---|" * len(MODES) + "---|")
    for name in args.meshes.split(","):
        mesh = scaled(DATA / name)
        with tempfile.TemporaryDirectory() as tmp:
            src = Path(tmp) / "model.stl"
            mesh.export(src)
            res = {m: run(src, Path(tmp) / m.replace("+", "_"), m, args.profile) for m in MODES}
        w = res["strict"]["whole"]
        cells = []
        for m in MODES:
            r = res[m]
            sav = "n/a" if w < 5 else f"{r['saving']:.0%}"
            tag = "" if r["source"] in (None, "cover") else f" ({r['source'].replace('_', ' ')})"
            cells.append(f"{r['parts']}{tag} | {sav} | {r['p90'] if r['p90'] and w >= 5 else '-'}")
        secs = "/".join(f"{res[m]['s']:.0f}" for m in MODES)
        print(f"| {name} | {w:.0f} | {' | '.join(cells)} | {secs} |", flush=True)


if __name__ == "__main__":
    main()
