"""G-code evaluator vs the slicers' own figures (PrusaSlicer 2.5 and CuraEngine 4.13).

Makes small models with trimesh, slices each with PrusaSlicer (marlin2, absolute and relative E,
firmware retraction, several layer heights, supports, per-feature accelerations, machine limits
emitted or only used for the estimate …) and with CuraEngine, then compares
``costmodel.evaluate_gcode`` with ``; filament used [mm]`` / ``; estimated printing time (normal
mode)`` and with CuraEngine's stderr ("Print time (s):", "Filament (mm^3):"). Support filament is
checked against an independent line-by-line sum over the ``;TYPE:`` sections.

    python benchmarks/gcode_vs_slicers.py [--out DIR] [--keep]

Prints markdown tables. Also importable: :func:`make_models`, :func:`slice_prusa`,
:func:`slice_cura`, :data:`PRUSA_CASES`, :data:`CURA_CASES` (used to make the test fixtures).
"""
from __future__ import annotations

import argparse
import json
import math
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from slicerplug.verify.slicers import cura_resource_dirs  # noqa: E402

_CURA_DIRS = cura_resource_dirs()  # Debian's cura package: /usr/share/cura/resources
CURA_DEFS = Path(_CURA_DIRS[0]) / "fdmprinter.def.json" if _CURA_DIRS else Path("fdmprinter.def.json")


# ------------------------------------------------------------------------------------------ models
def make_models(out: Path) -> dict[str, Path]:
    """Small test models (mm), written as STL into ``out``; returns name -> path."""
    import trimesh
    from trimesh import creation

    out.mkdir(parents=True, exist_ok=True)

    def up(m):
        m = m.copy()
        m.apply_translation((0, 0, -m.bounds[0][2]))
        return m

    def union(*ms):
        return trimesh.boolean.union(list(ms), engine="manifold")

    def diff(a, b):
        return trimesh.boolean.difference([a, b], engine="manifold")

    def box(ext, at=(0, 0, 0)):
        m = creation.box(ext)
        m.apply_translation(np.asarray(at, float) + np.asarray(ext, float) / 2)
        return m

    models = {
        "box": box((20, 20, 10)),
        "cylinder": creation.cylinder(radius=10, height=15, sections=64),
        "sphere": creation.icosphere(subdivisions=3, radius=10),
        "tee": union(box((6, 6, 12), (7, 7, 0)), box((20, 20, 3), (0, 0, 12))),
        "tube": diff(creation.cylinder(radius=9, height=12, sections=64),
                     creation.cylinder(radius=7, height=14, sections=64)),
        "cone_down": creation.cone(radius=10, height=14, sections=48),
        "steps": union(box((24, 24, 3)), box((18, 18, 3), (3, 3, 3)), box((12, 12, 3), (6, 6, 6)),
                       box((6, 6, 3), (9, 9, 9))),
        "arch": diff(box((24, 10, 12)), box((14, 12, 7), (5, -1, -1))),
        "pins": union(*[creation.cylinder(radius=1.5, height=8, sections=24).apply_translation((x, y, 4))
                        for x in (0, 8, 16) for y in (0, 8, 16)], box((20, 20, 1.0), (-2, -2, 0))),
        "tower": union(box((6, 6, 30)), box((14, 2, 2), (-4, 2, 28))),
        "torus": creation.torus(major_radius=10, minor_radius=3, major_sections=48, minor_sections=16),
    }
    cone = models["cone_down"]
    cone.apply_transform(trimesh.transformations.rotation_matrix(math.pi, (1, 0, 0)))
    cone.apply_translation((0, 0, 14.5))
    models["cone_down"] = union(cone, creation.cylinder(radius=3, height=1.2, sections=32).apply_translation((0, 0, 0.6)))
    paths = {}
    for name, m in models.items():
        p = out / f"{name}.stl"
        up(m).export(p)
        paths[name] = p
    return paths


# ----------------------------------------------------------------------------------------- slicing
BASE_PRUSA = ["--gcode-flavor", "marlin2", "--center", "100,100", "--skirts", "1"]

PRUSA_CASES = [
    # name, model, extra args
    ("box_abs_02", "box", ["--layer-height", "0.2"]),
    ("box_rel_03", "box", ["--layer-height", "0.3", "--use-relative-e-distances", "--fill-density", "40%"]),
    ("cylinder_fwretract", "cylinder", ["--layer-height", "0.15", "--use-firmware-retraction"]),
    ("sphere_support", "sphere", ["--layer-height", "0.2", "--support-material", "--use-relative-e-distances"]),
    ("tee_support_emit", "tee", ["--layer-height", "0.2", "--support-material", "--machine-limits-usage",
                                 "emit_to_gcode"]),
    ("tube_accel", "tube", ["--layer-height", "0.1", "--default-acceleration", "1000", "--perimeter-acceleration",
                            "800", "--infill-acceleration", "2000", "--bridge-acceleration", "600",
                            "--first-layer-acceleration", "500"]),
    ("cone_support_rel", "cone_down", ["--layer-height", "0.25", "--support-material",
                                       "--use-relative-e-distances", "--wipe", "--retract-lift", "0.4"]),
    ("steps_gyroid", "steps", ["--layer-height", "0.2", "--fill-pattern", "gyroid", "--fill-density", "25%"]),
    ("arch_bridge", "arch", ["--layer-height", "0.2", "--perimeters", "3", "--machine-limits-usage",
                             "emit_to_gcode", "--machine-max-acceleration-extruding", "1000"]),
    ("pins_retracts", "pins", ["--layer-height", "0.15", "--avoid-crossing-perimeters", "--retract-length", "1.5"]),
    ("tower_fast", "tower", ["--layer-height", "0.3", "--perimeter-speed", "80", "--infill-speed", "150",
                             "--travel-speed", "200", "--machine-max-jerk-x", "8"]),
    ("cylinder_vase", "cylinder", ["--layer-height", "0.2", "--spiral-vase", "--perimeters", "1", "--top-solid-layers", "0", "--fill-density", "0%"]),
    ("torus_support_fw", "torus", ["--layer-height", "0.2", "--support-material", "--use-firmware-retraction",
                                   "--use-relative-e-distances"]),
    ("steps_ironing_brim", "steps", ["--layer-height", "0.15", "--ironing", "--brim-width", "5"]),
    ("sphere_012_first03", "sphere", ["--layer-height", "0.12", "--first-layer-height", "0.3",
                                      "--extrusion-multiplier", "1.05", "--support-material", "--support-material-auto"]),
    ("tube_limits_emit", "tube", ["--layer-height", "0.2", "--machine-limits-usage", "emit_to_gcode",
                                  "--machine-max-jerk-x", "15", "--machine-max-jerk-y", "15",
                                  "--machine-max-acceleration-extruding", "2000",
                                  "--machine-max-acceleration-travel", "3000", "--travel-speed", "250"]),
]

CURA_CASES = [
    ("box_02", "box", {"layer_height": "0.2"}),
    ("sphere_support", "sphere", {"layer_height": "0.2", "support_enable": "true"}),
    ("tee_rel_accel", "tee", {"layer_height": "0.15", "support_enable": "true", "relative_extrusion": "true",
                              "acceleration_enabled": "true", "jerk_enabled": "true"}),
    ("cylinder_03", "cylinder", {"layer_height": "0.3", "infill_sparse_density": "40"}),
    ("pins_01", "pins", {"layer_height": "0.1"}),
    ("arch_fast", "arch", {"layer_height": "0.2", "speed_print": "90", "speed_travel": "200"}),
]


def slice_prusa(model: Path, args: list[str], out: Path) -> Path:
    if "--use-relative-e-distances" in args:
        args = [*args, "--layer-gcode", "G92 E0"]
    cmd = ["prusa-slicer", "--export-gcode", *BASE_PRUSA, *args, "--output", str(out), str(model)]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    if res.returncode != 0 or not out.exists():
        raise RuntimeError(f"prusa-slicer failed on {model.name}: {res.stderr[-500:]}")
    return out


def slice_cura(model: Path, settings: dict[str, str], out: Path) -> tuple[Path, dict]:
    """Slice with CuraEngine; the stderr figures go to ``out`` + ``.json`` (the sidecar)."""
    cmd = ["CuraEngine", "slice", "-v", "-j", str(CURA_DEFS)]
    for k, v in settings.items():
        cmd += ["-s", f"{k}={v}"]
    cmd += ["-s", "machine_width=200", "-s", "machine_depth=200", "-s", "machine_height=200",
            "-l", str(model), "-o", str(out)]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    if res.returncode != 0 or not out.exists():
        raise RuntimeError(f"CuraEngine failed on {model.name}: {res.stderr[-300:]}")
    t = re.search(r"Print time \(s\):\s*([\d.]+)", res.stderr)
    f = re.search(r"Filament \(mm\^3\):\s*([\d.]+)", res.stderr)
    side = {"engine": "CuraEngine 4.13", "print_time_s": float(t.group(1)) if t else None,
            "filament_mm3": float(f.group(1)) if f else None, "settings": settings,
            "material_diameter_mm": 2.85}
    Path(str(out) + ".json").write_text(json.dumps(side, indent=1))
    return out, side


# ------------------------------------------------------------------------------- independent sums
def independent_sums(path: Path) -> dict[str, float]:
    """Filament per ``;TYPE:`` section by the plain reference loop (no code shared with the reader)."""
    import gzip

    from costmodel.gcode.reference import reference_type_sums

    opener = gzip.open if str(path).endswith(".gz") else open
    with opener(path, "rt") as fh:
        return reference_type_sums(fh)


# -------------------------------------------------------------------------------------------- main
def _pct(a, b):
    if a is None or b is None or not b:
        return float("nan")
    return 100.0 * (a - b) / b


def run(outdir: Path) -> dict:
    from costmodel.gcode import evaluate_gcode
    from costmodel.profiles import PrinterProfile

    models = make_models(outdir / "models")
    rows = []
    if shutil.which("prusa-slicer"):
        for name, model, args in PRUSA_CASES:
            g = slice_prusa(models[model], args, outdir / f"prusa_{name}.gcode")
            t0 = time.perf_counter()
            c = evaluate_gcode(g)
            dt = time.perf_counter() - t0
            ind = independent_sums(g)
            sup_ind = sum(v for k, v in ind.items() if k.startswith("Support material"))
            rows.append({"slicer": "PrusaSlicer 2.5", "case": name, "lines": c.lines,
                         "fil": c.filament_mm, "fil_ref": c.slicer_reported.get("filament_mm"),
                         "sup": c.support_filament_mm, "sup_ref": sup_ind,
                         "t": c.time_s, "t_ref": c.slicer_reported.get("time_s"), "eval_s": dt})
    if shutil.which("CuraEngine") and CURA_DEFS.exists():
        prof = PrinterProfile(filament_diameter_mm=2.85)
        for name, model, settings in CURA_CASES:
            g, side = slice_cura(models[model], settings, outdir / f"cura_{name}.gcode")
            t0 = time.perf_counter()
            c = evaluate_gcode(g, profile=prof)
            dt = time.perf_counter() - t0
            ind = independent_sums(g)
            sup_ind = sum(v for k, v in ind.items() if k.startswith("SUPPORT"))
            rows.append({"slicer": "CuraEngine 4.13", "case": name, "lines": c.lines,
                         "fil": c.volume_mm3, "fil_ref": side["filament_mm3"],
                         "sup": c.support_filament_mm, "sup_ref": sup_ind,
                         "t": c.time_s, "t_ref": side["print_time_s"], "eval_s": dt})
    return {"rows": rows}


def table(result: dict) -> str:
    out = ["| slicer | case | lines | filament ours | slicer | Δ % | support ours | indep. sum | Δ % |"
           " time ours s | slicer s | Δ % |",
           "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in result["rows"]:
        unit = "mm³" if r["slicer"].startswith("Cura") else "mm"
        out.append(f"| {r['slicer']} | {r['case']} | {r['lines']} | {r['fil']:.2f} {unit} | {r['fil_ref']:.2f} | "
                   f"{_pct(r['fil'], r['fil_ref']):+.4f} | {r['sup']:.2f} | {r['sup_ref']:.2f} | "
                   f"{_pct(r['sup'], r['sup_ref']) if r['sup_ref'] else 0.0:+.4f} | {r['t']:.0f} | {r['t_ref']:.0f} | "
                   f"{_pct(r['t'], r['t_ref']):+.2f} |")
    for sl in ("PrusaSlicer 2.5", "CuraEngine 4.13"):
        errs = np.array([abs(_pct(r["t"], r["t_ref"])) for r in result["rows"] if r["slicer"] == sl])
        ferr = np.array([abs(_pct(r["fil"], r["fil_ref"])) for r in result["rows"] if r["slicer"] == sl])
        if errs.size:
            out.append("")
            out.append(f"{sl}: {errs.size} files; time |Δ| median {np.median(errs):.2f} %, max {errs.max():.2f} %;"
                       f" filament |Δ| max {ferr.max():.4f} %")
    return "\n".join(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=None, help="keep the sliced files in this directory")
    args = ap.parse_args(argv)
    if args.out is not None:
        res = run(args.out)
    else:
        with tempfile.TemporaryDirectory(prefix="gcode_vs_slicers_") as tmp:
            res = run(Path(tmp))
    print(table(res))
    return 0


if __name__ == "__main__":
    sys.exit(main())
