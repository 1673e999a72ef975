"""Printer profiles: shipped TOML, validation, PrusaSlicer / Cura import and export."""
from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import pytest

from costmodel.errors import ProfileError
from costmodel.profiles import PrinterProfile, available_profiles, load_profile
from costmodel.profiles.slicer_settings import to_curaengine_settings, to_prusaslicer_ini

DATA = Path(__file__).parent / "data" / "profiles"
SHIPPED = {"prusa-mk4-pla", "ender3-pla", "bambu-x1c-pla", "bambu-x1c-petg", "prusaslicer-2.5-defaults"}


def test_shipped_profiles_load():
    assert SHIPPED <= set(available_profiles())
    for name in SHIPPED:
        p = load_profile(name)
        assert p.name == name
    assert load_profile(None).name == "prusa-mk4-pla"


def test_petg_inherits_pla_and_overrides():
    pla, petg = load_profile("bambu-x1c-pla"), load_profile("bambu-x1c-petg")
    assert petg.bed_x_mm == pla.bed_x_mm == 256
    assert petg.filament_density_g_cm3 == 1.27 and pla.filament_density_g_cm3 == 1.24


def test_unknown_name_lists_available():
    with pytest.raises(ProfileError) as exc:
        load_profile("no-such-printer")
    msg = str(exc.value)
    assert "no-such-printer" in msg and all(n in msg for n in SHIPPED)


def test_toml_rejects_unknown_key(tmp_path):
    f = tmp_path / "p.toml"
    f.write_text('layer_height_mm = 0.2\nlayer_hieght_mm = 0.3\n')
    with pytest.raises(ProfileError, match="layer_hieght_mm"):
        load_profile(f)


def test_toml_out_of_range_names_key(tmp_path):
    f = tmp_path / "p.toml"
    f.write_text('infill_density = 1.5\n')
    with pytest.raises(ProfileError, match="infill_density.*out of range"):
        load_profile(f)
    f.write_text('support_threshold_deg = 95\n')
    with pytest.raises(ProfileError, match="support_threshold_deg"):
        load_profile(f)


def test_toml_malformed_names_line(tmp_path):
    f = tmp_path / "p.toml"
    f.write_text('layer_height_mm = 0.2\nperimeters = = 3\n')
    with pytest.raises(ProfileError, match="line 2"):
        load_profile(f)


def test_toml_wrong_type_names_key(tmp_path):
    f = tmp_path / "p.toml"
    f.write_text('perimeters = "many"\n')
    with pytest.raises(ProfileError, match="perimeters"):
        load_profile(f)


def test_overrides_our_keys():
    p = load_profile("prusa-mk4-pla", overrides=["layer_height_mm=0.1", "support_threshold_deg=55"])
    assert p.layer_height_mm == 0.1 and p.support_threshold_deg == 55
    with pytest.raises(ProfileError, match="layer_height_mm"):
        load_profile("prusa-mk4-pla", overrides={"layer_height_mm": "-1"})
    with pytest.raises(ProfileError, match="bogus_key"):
        load_profile("prusa-mk4-pla", overrides={"bogus_key": "1"})


def test_auto_threshold_is_half_perimeter_step():
    p = PrinterProfile(layer_height_mm=0.2, external_perimeter_width_mm=0.4, support_threshold_deg=0)
    assert math.isclose(p.effective_threshold_deg, 45.0)
    assert PrinterProfile(support_threshold_deg=30).effective_threshold_deg == 30


@pytest.mark.parametrize("name", sorted(SHIPPED))
def test_prusaslicer_ini_round_trip(tmp_path, name):
    p = load_profile(name)
    f = tmp_path / "x.ini"
    f.write_text(to_prusaslicer_ini(p))
    q = load_profile(f)
    diff = {k for k in PrinterProfile.__dataclass_fields__ if getattr(p, k) != getattr(q, k)}
    # the .ini does not carry our profile name; Klipper has no PrusaSlicer 2.5 flavour
    assert diff <= {"name", "gcode_flavor", "junction_deviation_mm", "square_corner_velocity_mm_s"}


def test_prusaslicer_ini_is_complete():
    text = to_prusaslicer_ini(load_profile("prusa-mk4-pla"))
    keys = dict(line.split(" = ", 1) for line in text.splitlines() if " = " in line and not line.startswith("#"))
    assert keys["support_material"] == "1" and keys["support_material_auto"] == "1"
    assert keys["support_material_style"] == "grid" and keys["layer_height"] == "0.2"
    assert len(keys) > 250  # every PrusaSlicer 2.5 print/filament/printer key


def test_bundle_flattens_inherits():
    p = load_profile(DATA / "bundle.ini")
    assert p.layer_height_mm == 0.15  # child wins over *common*
    assert p.perimeters == 2 and p.top_solid_layers == 7  # from parent / own
    assert p.infill_density == pytest.approx(0.15)
    assert p.support_threshold_deg == 50
    assert p.support_xy_gap_mm == pytest.approx(0.3)  # 60% of the 0.5 mm external perimeter
    assert p.external_perimeter_speed_mm_s == pytest.approx(20.0)  # 50% of 40
    assert p.filament_density_g_cm3 == 1.27 and p.filament_cost_per_kg == 30
    assert (p.bed_x_mm, p.bed_y_mm) == (180, 170) and p.max_accel_mm_s2 == 1200


def test_bundle_choose_other_preset():
    from costmodel.profiles.importers import load_prusaslicer_ini

    p, ignored = load_prusaslicer_ini(DATA / "bundle.ini", print_preset="0.30mm DRAFT")
    assert p.layer_height_mm == 0.3 and "some_unknown_key" in ignored
    with pytest.raises(ProfileError, match="0.10mm"):
        load_prusaslicer_ini(DATA / "bundle.ini", print_preset="0.10mm")


def test_ini_verbose_lists_ignored(capsys):
    load_profile(DATA / "bundle.ini", verbose=True)
    assert "some_unknown_key" in capsys.readouterr().err


def test_ini_malformed_names_line():
    with pytest.raises(ProfileError, match="line 2"):
        load_profile(DATA / "bad_line.ini")


def test_ini_foreign_override():
    p = load_profile(DATA / "bundle.ini", overrides=["fill_density=40%"])
    assert p.infill_density == pytest.approx(0.4)


def test_cura_json_angle_from_vertical_and_expressions():
    p = load_profile(DATA / "tiny_printer.def.json")
    assert p.support_threshold_deg == pytest.approx(30.0)  # Cura 60 deg from vertical
    assert p.nozzle_diameter_mm == 0.5  # overrides win over settings
    assert p.extrusion_width_mm == pytest.approx(0.55)  # value expression: nozzle * 1.1
    assert p.external_perimeter_width_mm == pytest.approx(0.55)
    assert p.support_spacing_mm == pytest.approx(2.5)  # line distance - line width
    assert (p.bed_x_mm, p.bed_y_mm, p.max_height_mm) == (150, 140, 130)
    q = load_profile(DATA / "tiny_printer.def.json", overrides={"support_angle": "50", "machine_nozzle_size": "0.6"})
    assert q.support_threshold_deg == pytest.approx(40.0) and q.extrusion_width_mm == pytest.approx(0.66)


def test_cura_missing_parent(tmp_path):
    f = tmp_path / "child.def.json"
    f.write_text('{"name": "x", "inherits": "no_such_parent", "overrides": {}}')
    with pytest.raises(ProfileError, match="no_such_parent"):
        load_profile(f)
    f.write_text('{"name": "x", ')
    with pytest.raises(ProfileError, match="line 1"):
        load_profile(f)


def test_curaengine_settings():
    s = to_curaengine_settings(load_profile("ender3-pla"))
    assert s["support_angle"] == "45" and s["support_enable"] == "true"
    assert s["layer_height"] == "0.2" and all(isinstance(v, str) for v in s.values())
    auto = to_curaengine_settings(load_profile("prusa-mk4-pla"))
    assert float(auto["support_angle"]) == pytest.approx(90 - load_profile("prusa-mk4-pla").effective_threshold_deg, abs=1e-4)


def test_profile_is_frozen():
    p = load_profile("ender3-pla")
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.layer_height_mm = 0.3  # type: ignore[misc]
