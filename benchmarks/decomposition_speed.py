"""Speed and memory of the decomposition engine (issue 2 targets), per stage, medians.

2D: n = 5000, m = 36 end to end (load -> summary.json) on synthetic 2PD shapes and a Kimia-99 silhouette.
3D: a ~50k-triangle mesh at default settings. Each run is a fresh child process so that peak RSS
(``ru_maxrss``) is the run's own.

    python benchmarks/decomposition_speed.py [--repeat 5]
"""
from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data"

CHILD = r"""
import json, resource, sys, time
t0 = time.perf_counter()
from slicerplug.app import Options, decompose_model
from slicerplug.decompose.pipeline import Params
t1 = time.perf_counter()
doc = decompose_model(sys.argv[1], sys.argv[2], Options(params=Params(), export=sys.argv[3] == "1", picture=False)).to_summary()
t2 = time.perf_counter()
print(json.dumps({"import_s": t1 - t0, "run_s": t2 - t1, "stages": doc["timing_s"], "parts": doc["part_count"],
                  "peak_rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""


def make_inputs(tmp: Path) -> dict[str, Path]:

    sys.path.insert(0, str(ROOT))
    from slicerplug.testing import synthetic

    out = {}
    for i, fam in enumerate(("letter_h", "house", "dumbbell")):
        geom, _ = synthetic.generate(fam, 100 + i, dimension=2)
        p = tmp / f"{fam}.wkt"
        p.write_text(geom.wkt)
        out[f"2D {fam}"] = p
    kimia = DATA / "shapes2d" / "kimia99"
    if kimia.exists():
        out["2D kimia99 " + sorted(kimia.glob("*"))[0].name] = sorted(kimia.glob("*"))[0]
    # a ~50k-triangle mesh: a 2PD mushroom, subdivided
    mesh, _ = synthetic.generate("mushroom", 7, dimension=3)
    while len(mesh.faces) < 50_000:
        mesh = mesh.subdivide()
    p = tmp / f"mushroom_{len(mesh.faces)}.stl"
    mesh.export(p)
    out[f"3D mushroom {len(mesh.faces)} tri"] = p
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmpdir:
        tmp = Path(tmpdir)
        inputs = make_inputs(tmp)
        print("| input | runs | median end-to-end s | median per stage s | peak RSS MiB (max) | parts |")
        print("|---|---|---|---|---|---|")
        for name, path in inputs.items():
            runs = []
            for r in range(args.repeat):
                res = subprocess.run([sys.executable, "-c", CHILD, str(path), str(tmp / f"out{r}"), "0"],
                                     capture_output=True, text=True, cwd=ROOT, check=True)
                runs.append(json.loads(res.stdout.strip().splitlines()[-1]))
            med = statistics.median(x["run_s"] for x in runs)
            stages = {k: statistics.median(x["stages"][k] for x in runs) for k in runs[0]["stages"]
                      if k not in ("total", "end_to_end")}
            st = ", ".join(f"{k} {v:.2f}" for k, v in stages.items())
            print(f"| {name} | {len(runs)} | {med:.2f} | {st} | {max(x['peak_rss_mib'] for x in runs):.0f} "
                  f"| {runs[0]['parts']} |", flush=True)


if __name__ == "__main__":
    main()
