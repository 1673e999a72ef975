"""G-code evaluator: filament per feature against the slicers' own figures and hand-computed files."""
from __future__ import annotations

import gzip
import json
import math
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from costmodel.errors import GcodeError
from costmodel.gcode.reference import reference_type_sums
from costmodel.gcode import evaluate_gcode
from costmodel.profiles import PrinterProfile

DATA = Path(__file__).parent / "data" / "gcode"
PRUSA = sorted(DATA.glob("prusa_*.gcode.gz"))
CURA = sorted(DATA.glob("cura_*.gcode.gz"))
AREA_175 = math.pi * 1.75 ** 2 / 4


def _read_text(path: Path) -> str:
    if str(path).endswith(".gz"):
        with gzip.open(path, "rt") as fh:
            return fh.read()
    return path.read_text()


def independent_type_sums(text: str) -> dict[str, float]:
    """Positive E of XY moves per ``;TYPE:`` section, by the plain reference loop (no shared code)."""
    return reference_type_sums(text.splitlines())


# ------------------------------------------------------------------------ real slicer fixtures
@pytest.mark.parametrize("path", PRUSA, ids=lambda p: p.name)
def test_prusa_fixture_filament_support_time(path):
    c = evaluate_gcode(path)
    rep = c.slicer_reported
    assert c.slicer == "PrusaSlicer" and c.junction == "prusa"
    assert c.filament_mm == pytest.approx(rep["filament_mm"], rel=1e-4, abs=0.006)
    ind = independent_type_sums(_read_text(path))
    sup = sum(v for k, v in ind.items() if k.startswith("Support material"))
    assert c.support_filament_mm == pytest.approx(sup, rel=1e-3, abs=1e-6)
    # per-feature totals add up; per-layer support adds up to the support total
    assert sum(f["filament_mm"] for f in c.per_feature.values()) == pytest.approx(c.filament_mm, rel=1e-9)
    assert sum(l["support_filament_mm"] for l in c.layers) == pytest.approx(c.support_filament_mm, rel=1e-9)
    assert sum(l["filament_mm"] for l in c.layers) == pytest.approx(c.filament_mm, rel=1e-9)
    assert c.volume_mm3 == pytest.approx(c.filament_mm * AREA_175)
    # PrusaSlicer prints its estimate to the second; ours mirrors its planner
    assert c.time_s == pytest.approx(rep["time_s"], rel=0.03)
    assert not c.truncated and c.unknown_commands == {}
    zs = [l["z_mm"] for l in c.layers if l["z_mm"] is not None]
    assert zs == sorted(zs)


def test_prusa_fixture_has_supports_and_modes():
    names = {p.name for p in PRUSA}
    assert "prusa_sphere_support.gcode.gz" in names
    c = evaluate_gcode(DATA / "prusa_torus_support_fw.gcode.gz")
    text = _read_text(DATA / "prusa_torus_support_fw.gcode.gz")
    assert "\nG10" in text and "\nM83" in text  # firmware retraction and relative E
    assert c.support_filament_mm > 0


@pytest.mark.parametrize("path", CURA, ids=lambda p: p.name)
def test_cura_fixture_volume_and_time(path):
    side = json.loads(Path(str(path) + ".json").read_text())
    c = evaluate_gcode(path, profile=PrinterProfile(filament_diameter_mm=side["material_diameter_mm"]))
    assert c.slicer == "Cura" and c.junction == "cura"
    # CuraEngine prints whole mm^3
    assert c.volume_mm3 == pytest.approx(side["filament_mm3"], abs=1.5)
    assert c.time_s == pytest.approx(side["print_time_s"], rel=0.05)
    ind = independent_type_sums(_read_text(path))
    sup = sum(v for k, v in ind.items() if k.startswith("SUPPORT"))
    assert c.support_filament_mm == pytest.approx(sup, rel=1e-3, abs=1e-6)
    assert c.custom_gcode_filament_mm == pytest.approx(3.0)  # the prime of Cura's default start G-code
    assert c.slicer_reported.get("time_s") is None  # the CLI's ";TIME:6666" placeholder is not a figure


# ------------------------------------------------------------------------ hand-written files
def test_orca_bambu_features_and_layers():
    c = evaluate_gcode(DATA / "orca_features.gcode")
    f = {k: v["filament_mm"] for k, v in c.per_feature.items()}
    expect = {"external_perimeter": 2.0, "perimeter": 0.5, "infill": 0.25, "support": 0.2,
              "support_interface": 0.1, "top_solid_infill": 0.3, "bridge": 0.4, "wipe_tower": 0.05,
              "gap_fill": 0.06, "skirt_brim": 0.07, "overhang_perimeter": 0.08, "solid_infill": 0.09}
    for k, v in expect.items():
        assert f[k] == pytest.approx(v, abs=1e-9), k
    assert c.filament_mm == pytest.approx(4.10, abs=1e-9)
    assert c.slicer_reported["filament_mm"] == pytest.approx(4.10)
    assert c.density_g_cm3 == pytest.approx(1.27) and c.cost_per_kg == pytest.approx(20)
    assert c.mass_g == pytest.approx(4.10 * AREA_175 * 1.27 / 1000)
    assert [round(l["z_mm"], 3) for l in c.layers] == [0.2, 0.4]
    assert [round(l["support_filament_mm"], 6) for l in c.layers] == [0.3, 0.0]
    assert c.unknown_commands == {} and not c.truncated
    assert c.slicer == "BambuStudio" and c.junction == "prusa"  # Orca/Bambu estimate like PrusaSlicer
    assert c.slicer_reported["model_time_s"] == 62 and c.slicer_reported["time_s"] == 90


def test_superslicer_markers_absolute_e_and_retraction():
    c = evaluate_gcode(DATA / "superslicer_markers.gcode")
    f = {k: v["filament_mm"] for k, v in c.per_feature.items() if v["filament_mm"]}
    assert f == pytest.approx({"perimeter": 2.5, "external_perimeter": 1.0, "bridge": 0.5, "top_solid_infill": 0.2,
                               "support": 0.5, "support_interface": 0.25, "other": 0.25})
    assert c.slicer == "SuperSlicer" and c.density_g_cm3 == pytest.approx(1.25)
    assert len(c.layers) == 2


def test_arcs_length_and_time():
    fast = PrinterProfile(max_accel_mm_s2=1e8, max_accel_travel_mm_s2=1e8, max_accel_x_mm_s2=1e9,
                          max_accel_y_mm_s2=1e9, jerk_x_mm_s=1e6, jerk_y_mm_s=1e6, jerk_e_mm_s=1e6)
    c = evaluate_gcode(DATA / "arcs.gcode", profile=fast, junction="marlin_jerk")
    assert c.filament_mm == pytest.approx(13.0)
    length = 10 + 1.5 * math.pi * 10 + 0.5 * math.pi * 10 + math.pi * 10 + 2 * math.pi * 5 + 10
    assert c.time_s == pytest.approx(length / 10.0, rel=2e-3)  # F600 = 10 mm/s, chords of 1 mm


def test_firmware_retraction_relative_e_inches_g92():
    c = evaluate_gcode(DATA / "fwretract_relative.gcode")
    assert c.filament_mm == pytest.approx(1.5 + 1.5 + 2.54 + 0.5 + 1.0 + 0.25)
    assert c.unknown_commands == {}


def test_profile_material_used_without_config():
    p = PrinterProfile(filament_density_g_cm3=2.0, filament_cost_per_kg=40.0, filament_diameter_mm=2.85)
    c = evaluate_gcode(DATA / "arcs.gcode", profile=p, planner=False)
    vol = 13.0 * math.pi * 2.85 ** 2 / 4
    assert c.volume_mm3 == pytest.approx(vol)
    assert c.mass_g == pytest.approx(vol * 2.0 / 1000)
    assert c.cost == pytest.approx(vol * 2.0 / 1e6 * 40.0)
    assert math.isnan(c.time_s)


# ------------------------------------------------------------------------ streaming and inputs
def test_chunking_and_sources_agree(tmp_path):
    path = DATA / "prusa_box_rel_03.gcode.gz"
    ref = evaluate_gcode(path)
    text = _read_text(path)
    small = evaluate_gcode(path, chunk_bytes=4096)
    lines = evaluate_gcode(iter(text.splitlines(keepends=True)))
    raw = evaluate_gcode(text.encode())
    plain = tmp_path / "x.gcode"
    plain.write_text(text)
    for other in (small, lines, raw, evaluate_gcode(plain)):
        assert other.filament_mm == pytest.approx(ref.filament_mm, rel=1e-12)
        assert other.time_s == pytest.approx(ref.time_s, rel=1e-6)
        assert other.per_feature["support"]["filament_mm"] == pytest.approx(ref.per_feature["support"]["filament_mm"])
        assert len(other.layers) == len(ref.layers)


def test_truncated_file_is_flagged(tmp_path):
    text = _read_text(DATA / "prusa_box_rel_03.gcode.gz")
    cut = tmp_path / "cut.gcode"
    cut.write_text(text[: len(text) // 2])
    c = evaluate_gcode(cut)
    assert c.truncated
    assert 0 < c.filament_mm < evaluate_gcode(DATA / "prusa_box_rel_03.gcode.gz").filament_mm
    assert not evaluate_gcode(DATA / "prusa_box_rel_03.gcode.gz").truncated


def test_unknown_commands_counted_not_fatal():
    c = evaluate_gcode([b"G1 X1 E1 F600\n", b"M9999 S1\n", b"M9999\n", b"FOO_BAR X=1\n", b"G77\n"])
    assert c.unknown_commands == {"FOO_BAR": 1, "G77": 1, "M9999": 2}
    assert c.filament_mm == pytest.approx(1.0)


def test_binary_garbage_and_missing_file(tmp_path):
    junk = tmp_path / "junk.gcode"
    junk.write_bytes(bytes(range(256)) * 50)
    with pytest.raises(GcodeError, match="junk.gcode"):
        evaluate_gcode(junk)
    with pytest.raises(GcodeError, match="nope.gcode"):
        evaluate_gcode(tmp_path / "nope.gcode")
    bg = tmp_path / "binary.bgcode"
    bg.write_bytes(b"GCDE\x01\x00\x00\x00" + b"\x00" * 100)
    with pytest.raises(GcodeError, match="bgcode"):
        evaluate_gcode(bg)


def test_empty_input():
    c = evaluate_gcode(b"")
    assert c.filament_mm == 0 and c.time_s == 0 and c.layers == []


def test_to_dict_contract():
    d = evaluate_gcode(DATA / "orca_features.gcode").to_dict()
    for key in ("filament_mm", "volume_mm3", "mass_g", "cost", "time_s", "per_feature", "layers",
                "slicer_reported", "unknown_commands", "truncated", "slicer", "flavor"):
        assert key in d
    for row in d["per_feature"].values():
        assert set(row) >= {"filament_mm", "volume_mm3", "mass_g", "cost", "time_s"}
    assert set(d["layers"][0]) >= {"z_mm", "filament_mm", "time_s", "support_filament_mm"}
    json.dumps(d, allow_nan=False)


# ------------------------------------------------------------------------ the CLI
def _cli(*args):
    return subprocess.run([sys.executable, "-m", "slicerplug", *args], capture_output=True, text=True, timeout=120)


def test_cli_json_and_table():
    res = _cli("cost", str(DATA / "orca_features.gcode"), "--json")
    assert res.returncode == 0, res.stderr
    d = json.loads(res.stdout)
    assert d["filament_mm"] == pytest.approx(4.10)
    res = _cli("cost", str(DATA / "superslicer_markers.gcode"))
    assert res.returncode == 0 and "external_perimeter" in res.stdout and "total" in res.stdout


def test_cli_binary_garbage_exit_2(tmp_path):
    junk = tmp_path / "junk.gcode"
    junk.write_bytes(b"\x00\x01\x02\xff" * 1000)
    res = _cli("cost", str(junk))
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("slicerplug: error:") and "junk.gcode" in lines[0]


# ------------------------------------------------------------------------ live slicer (CI has it)
@pytest.mark.slicer
@pytest.mark.skipif(shutil.which("prusa-slicer") is None, reason="prusa-slicer not installed")
def test_live_prusaslicer_box(tmp_path):
    import trimesh

    stl = tmp_path / "b.stl"
    m = trimesh.creation.box((12, 8, 4))
    m.apply_translation((0, 0, 2))
    m.export(stl)
    out = tmp_path / "b.gcode"
    subprocess.run(["prusa-slicer", "--export-gcode", "--gcode-flavor", "marlin2", "--layer-height", "0.25",
                    "--use-relative-e-distances", "--layer-gcode", "G92 E0", "--output", str(out), str(stl)],
                   check=True, capture_output=True, timeout=300)
    c = evaluate_gcode(out)
    assert c.filament_mm == pytest.approx(c.slicer_reported["filament_mm"], rel=1e-4, abs=0.006)
    assert c.time_s == pytest.approx(c.slicer_reported["time_s"], rel=0.03, abs=1.0)
    assert np.isfinite(c.time_s)


def test_cura_header_setting3_and_features():
    c = evaluate_gcode(DATA / "cura_setting3.gcode")
    assert c.slicer == "Cura"
    assert c.filament_diameter_mm == pytest.approx(1.75)  # from ;SETTING_3 (extruder_quality)
    f = {k: v["filament_mm"] for k, v in c.per_feature.items() if v["filament_mm"]}
    assert f == pytest.approx({"external_perimeter": 2.0, "perimeter": 1.0, "solid_infill": 1.0, "support": 0.5,
                               "infill": 1.5, "support_interface": 0.5, "skirt_brim": 0.5, "wipe_tower": 0.5})
    assert c.filament_mm == pytest.approx(7.5)
    assert c.custom_gcode_filament_mm == pytest.approx(3.0)  # the prime in the start G-code
    assert c.slicer_reported["filament_mm"] == pytest.approx(13.5)  # ";Filament used: 0.0135m" (its own header)
    assert c.slicer_reported["time_s"] == pytest.approx(120)
    assert [round(l["support_filament_mm"], 6) for l in c.layers] == [0.5, 0.5]
    assert c.custom_gcode_time_excluded_s > 0  # start and end G-code are not in Cura's estimate
    # the limits of the SETTING_3 block drive the planner: a slower machine takes longer
    fast = evaluate_gcode((DATA / "cura_setting3.gcode").read_text().split(";SETTING_3")[0].encode())
    assert c.time_s > fast.time_s


def test_cli_no_time_json_and_set():
    res = _cli("cost", str(DATA / "arcs.gcode"), "--no-time", "--json", "--set", "filament_density_g_cm3=2.0")
    assert res.returncode == 0, res.stderr
    d = json.loads(res.stdout)
    assert d["time_s"] is None
    assert d["mass_g"] == pytest.approx(13.0 * AREA_175 * 2.0 / 1000)


def test_cura_file_with_only_custom_moves():
    # every move is Cura start G-code (before ";LAYER:0"): its time is left out, nothing breaks
    c = evaluate_gcode(b";Generated with Cura_SteamEngine 4.13.1\n;FLAVOR:Marlin\nG1 X10 E1 F600\n")
    assert c.time_s == 0 and c.custom_gcode_time_excluded_s == pytest.approx(1.0, rel=0.05)
    assert c.custom_gcode_filament_mm == pytest.approx(1.0) and c.filament_mm == 0


def test_junction_models_follow_profile_and_klipper_commands():
    square = b"".join(b"G1 X%d Y%d E0.5 F6000\n" % xy for xy in [(20, 0), (20, 20), (0, 20), (0, 0)] * 20)
    prog = b"M83\n" + square
    jd = evaluate_gcode(prog, profile=PrinterProfile(junction_deviation_mm=0.05))
    kl = evaluate_gcode(prog, profile=PrinterProfile(gcode_flavor="klipper"))
    assert jd.junction == "junction_deviation" and kl.junction == "klipper"
    slow = evaluate_gcode(b"M83\nSET_VELOCITY_LIMIT ACCEL=200 SQUARE_CORNER_VELOCITY=1\n" + square,
                          profile=PrinterProfile(gcode_flavor="klipper"))
    assert slow.time_s > kl.time_s * 1.2
    assert slow.unknown_commands == {}
    # M204 in a plain file lowers the acceleration: longer
    m204 = evaluate_gcode(b"M83\nM204 P300 T300\n" + square)
    assert m204.time_s > evaluate_gcode(prog).time_s
