"""``slicerplug verify``: real slicers on made-up models with a known answer.

- a mushroom (cylinder stem + wider domed cap, ~30 mm) cut at the cap's flat underside: both parts print
  without support, the whole does not -> measured saving ~1;
- a cube: the whole needs no support -> nothing to save (saving n/a), no crash;
- a garbage part file: reported in its row, the other parts keep their figures;
- a part lifted off the bed: reported, still sliced;
- no slicer: one line with an install hint, exit 2.

Slicer tests are skipped when the slicer (or Cura's definitions) is not installed; CI installs both.
"""
from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import trimesh

from slicerplug.cli import main
from slicerplug.errors import SlicerNotFound
from slicerplug.verify.slicers import SlicerKind, cura_resource_dirs, find_slicer
from slicerplug.testing.synthetic import cube_mesh, mushroom_mesh
from slicerplug.verify.compare import verify_summary

HAVE_PRUSA = shutil.which("prusa-slicer") is not None or shutil.which("PrusaSlicer") is not None
HAVE_CURA = shutil.which("CuraEngine") is not None and cura_resource_dirs() is not None
needs_prusa = pytest.mark.skipif(not HAVE_PRUSA, reason="prusa-slicer not installed")
needs_cura = pytest.mark.skipif(not HAVE_CURA, reason="CuraEngine or Cura definitions not installed")

STEM_H = 14.0
# coarse, quick prints: 0.3 mm layers, thin infill
PROFILE = ["layer_height_mm=0.3", "first_layer_height_mm=0.3", "infill_density=0.1"]


def _profile():
    from costmodel.profiles import load_profile

    return load_profile(None, overrides=PROFILE)


def _mushroom():
    return mushroom_mesh(stem_radius_mm=4.5, stem_height_mm=STEM_H, cap_radius_mm=15.0, cap_height_mm=9.0,
                         cap_rim_mm=2.0, segments=40)


def _cut_at(mesh, z: float):
    """(below, above) halves of ``mesh`` cut by the plane z = ``z``, above shifted down to z = 0."""
    import manifold3d as m3

    m = m3.Manifold(m3.Mesh(vert_properties=np.asarray(mesh.vertices, np.float32),
                            tri_verts=np.asarray(mesh.faces, np.uint32)))

    def back(x):
        out = x.to_mesh()
        return trimesh.Trimesh(np.asarray(out.vert_properties)[:, :3], np.asarray(out.tri_verts))

    below = back(m.trim_by_plane((0.0, 0.0, -1.0), -z))
    above = back(m.trim_by_plane((0.0, 0.0, 1.0), z)).apply_translation((0.0, 0.0, -z))
    return below, above


def _write_summary(folder, model, parts, *, estimated_saving):
    """A decomposition folder by the DESIGN.md contract: model, part files, summary.json."""
    folder.mkdir(parents=True, exist_ok=True)
    model.export(str(folder / "model.stl"))
    rows = []
    for i, part in enumerate(parts, start=1):
        name = f"part_{i:02d}.stl"
        if part is None:  # the exporter's "no volume left" part
            rows.append({"id": i, "up": [0.0, 0.0, 1.0], "file": None, "missing": "no volume left after the cuts"})
            continue
        if isinstance(part, bytes):
            (folder / name).write_bytes(part)
        else:
            part.export(str(folder / name))
        rows.append({"id": i, "up": [0.0, 0.0, 1.0], "file": name})
    doc = {"schema": "slicerplug.decomposition/1", "input": "model.stl", "dimension": 3,
           "part_count": len(rows), "parts": rows, "estimated_saving": estimated_saving}
    (folder / "summary.json").write_text(json.dumps(doc))
    return folder / "summary.json"


@pytest.fixture(scope="module")
def mushroom_dir(tmp_path_factory):
    mesh = _mushroom()
    stem, cap = _cut_at(mesh, STEM_H)
    return _write_summary(tmp_path_factory.mktemp("mushroom"), mesh, [stem, cap], estimated_saving=1.0)


def _check_mushroom(doc):
    assert doc["complete"] and not [p for p in doc["problems"] if "failed" in p]
    whole, parts = doc["whole"], doc["parts"]
    assert whole["status"] == "ok" and whole["support_volume_mm3"] > 30.0  # the cap overhangs in every orientation
    # the orientation is the cost model's least-support candidate
    best = min(c["estimated_support_volume_mm3"] for c in whole["orientation_candidates"])
    assert whole["costmodel"]["support_volume_mm3"] == pytest.approx(best, abs=1e-3)
    assert [p["status"] for p in parts] == ["ok", "ok"]
    assert all(abs(p["min_z_mm"]) < 1e-3 and not p["notes"] for p in parts)
    assert doc["measured_saving"] >= 0.8
    assert doc["parts_total"]["support_volume_mm3"] <= 0.2 * whole["support_volume_mm3"]
    # totals add up and a mushroom's plastic is a few grams
    assert doc["parts_total"]["mass_g"] == pytest.approx(sum(p["mass_g"] for p in parts))
    assert 1.0 < doc["parts_total"]["mass_g"] < 20.0 and 1.0 < whole["mass_g"] < 20.0
    assert whole["time_s"] > 60 and doc["parts_total"]["time_s"] > 60
    assert doc["gap_points"] == pytest.approx(100.0 * (doc["measured_saving"] - 1.0), abs=0.01)
    assert doc["costmodel_saving"] is not None and doc["costmodel_saving"] >= 0.8


@needs_prusa
def test_mushroom_prusaslicer_cli(mushroom_dir, tmp_path, capsys):
    keep = tmp_path / "gcode"
    argv = ["verify", str(mushroom_dir), "--slicer", "prusaslicer", "--json", "--keep-gcode", str(keep)]
    for item in PROFILE:
        argv += ["--set", item]
    assert main(argv) == 0
    doc = json.loads(capsys.readouterr().out)
    _check_mushroom(doc)
    assert doc["slicer"]["name"] == "PrusaSlicer"
    assert json.loads((mushroom_dir.parent / "verify.json").read_text()) == doc
    assert sorted(p.name for p in keep.iterdir()) == ["part_01.gcode", "part_02.gcode", "whole.gcode"]
    assert doc["whole"]["gcode"] == str(keep / "whole.gcode")


@needs_cura
def test_mushroom_curaengine(mushroom_dir):
    doc = verify_summary(mushroom_dir, slicer="curaengine", profile=_profile(), write=False)
    assert doc["slicer"]["name"] == "CuraEngine"
    _check_mushroom(doc)


@pytest.mark.parametrize("slicer", [pytest.param("prusaslicer", marks=needs_prusa),
                                    pytest.param("curaengine", marks=needs_cura)])
def test_cube_nothing_to_save(tmp_path, slicer):
    cube = cube_mesh(18.0)
    summary = _write_summary(tmp_path / "cube", cube, [cube], estimated_saving=0.0)
    doc = verify_summary(summary, slicer=slicer, profile=_profile())
    assert doc["complete"]
    assert doc["whole"]["support_volume_mm3"] < 5.0 and doc["parts_total"]["support_volume_mm3"] < 5.0
    assert doc["measured_saving"] is None and "nothing to save" in doc["measured_saving_note"]
    assert doc["gap_points"] is None
    # an 18 mm cube of PLA at 10 % infill: walls + skins, between 2 and 8 g
    assert 2.0 < doc["whole"]["mass_g"] < 8.0
    assert doc["whole"]["mass_g"] == pytest.approx(doc["parts_total"]["mass_g"], rel=0.1)
    assert (tmp_path / "cube" / "verify.json").is_file()


@needs_prusa
def test_bad_parts_reported_per_row(tmp_path, capsys):
    stem, cap = _cut_at(_mushroom(), STEM_H)
    lifted = cap.copy().apply_translation((0.0, 0.0, 4.0))
    garbage = b"solid x\nnot an stl\nendsolid\n"
    summary = _write_summary(tmp_path / "bad", cube_mesh(15.0), [stem, garbage, lifted, None],
                             estimated_saving=0.5)
    argv = ["verify", str(summary), "--slicer", "prusaslicer"]
    for item in PROFILE:
        argv += ["--set", item]
    assert main(argv) == 1  # written, but incomplete
    out = capsys.readouterr().out
    assert "failed" in out
    doc = json.loads((tmp_path / "bad" / "verify.json").read_text())
    good, garbage, floating, empty = doc["parts"]
    assert empty["status"] == "skipped" and empty["notes"] == ["no volume left after the cuts"]
    assert good["status"] == "ok" and good["filament_mm"] > 0
    assert garbage["status"] == "failed" and "PrusaSlicer" in garbage["error"]
    assert any("unreadable" in n or "no triangles" in n for n in garbage["notes"])
    assert floating["status"] == "ok" and floating["min_z_mm"] == pytest.approx(4.0, abs=1e-3)
    assert any("does not touch the bed" in n for n in floating["notes"])
    assert floating["support_volume_mm3"] < 5.0  # dropped on the bed, not held up by support
    assert not doc["complete"] and doc["measured_saving"] is None
    assert any("part_02.stl" in p for p in doc["problems"])


def test_missing_slicer_exit_2(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("PATH", str(tmp_path))
    summary = _write_summary(tmp_path / "c", cube_mesh(10.0), [cube_mesh(10.0)], estimated_saving=0.0)
    assert main(["verify", str(summary), "--slicer", "prusaslicer"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("slicerplug: error: PrusaSlicer not found")
    assert "apt install prusa-slicer" in err[0]
    assert main(["verify", str(summary)]) == 2
    assert "no slicer found" in capsys.readouterr().err
    assert main(["verify", str(summary), "--slicer-path", str(tmp_path / "nope")]) == 2
    assert "not an executable" in capsys.readouterr().err
    assert not (tmp_path / "c" / "verify.json").exists()


def test_find_slicer_kinds(tmp_path, monkeypatch):
    fake = tmp_path / "CuraEngine"
    fake.write_text("#!/bin/sh\nexit 0\n")
    fake.chmod(0o755)
    monkeypatch.setenv("PATH", str(tmp_path))
    monkeypatch.setenv("CURA_ENGINE_SEARCH_PATH", str(tmp_path))
    with pytest.raises(ValueError, match="valid choices"):
        find_slicer("slic3r")
    if cura_resource_dirs() is None:
        with pytest.raises(SlicerNotFound, match="definitions"):
            find_slicer("auto")
    else:
        assert find_slicer("auto").kind is SlicerKind.CURAENGINE
        assert find_slicer(path=str(fake)).kind is SlicerKind.CURAENGINE


def test_bad_summary(tmp_path):
    (tmp_path / "summary.json").write_text(json.dumps({"schema": "something/1"}))
    with pytest.raises(ValueError, match="not a slicerplug decomposition"):
        verify_summary(tmp_path, slicer_path=shutil.which("sh"), slicer="prusaslicer")


@needs_prusa
def test_model_input_decomposes_first(tmp_path, monkeypatch, capsys):
    """Given a MODEL, verify runs decompose_model into --out (here a stand-in writing a known one-part result)."""
    import slicerplug.app

    calls = []

    def fake_decompose(src, out, options, **kw):
        calls.append((str(src), str(out), options.params.samples, options.rank.value))
        cube = cube_mesh(12.0)
        return _write_summary(Path(out), cube, [cube], estimated_saving=0.0)

    monkeypatch.setattr(slicerplug.app, "decompose_model", fake_decompose)
    model = tmp_path / "cube.stl"
    cube_mesh(12.0).export(str(model))
    argv = ["verify", str(model), "--slicer", "prusaslicer", "--samples", "300", "-o", str(tmp_path / "out"),
            "--json"]
    for item in PROFILE:
        argv += ["--set", item]
    assert main(argv) == 0
    doc = json.loads(capsys.readouterr().out)
    from slicerplug.app import DEFAULT_RANK

    assert calls == [(str(model), str(tmp_path / "out"), 300, DEFAULT_RANK.value)]  # ranked like `decompose`
    assert doc["complete"] and doc["measured_saving"] is None
    assert (tmp_path / "out" / "verify.json").is_file()


# -- the profile as CuraEngine settings ------------------------------------------------------------------
def test_cura_settings_follow_profile():
    from costmodel.profiles import load_profile
    from costmodel.profiles.slicer_settings import to_curaengine_settings
    from costmodel.mesh.support import CONTACT_MARGIN_MM, FIRST_LAYER_DENSITY

    prof = load_profile(None, overrides=["layer_height_mm=0.3", "support_threshold_deg=55"])
    s = to_curaengine_settings(prof)
    assert float(s["support_angle"]) == pytest.approx(35.0)  # Cura measures from the vertical
    auto = to_curaengine_settings(prof.replace(support_threshold_deg=0.0))
    assert float(auto["support_angle"]) == pytest.approx(90.0 - prof.auto_threshold_deg, abs=1e-4)
    assert float(auto["support_angle"]) == pytest.approx(90.0 - np.degrees(np.arctan2(0.3, 0.225)), abs=1e-4)
    # PrusaSlicer semantics: no wall unless a sheath, xy gap everywhere, no towers, contact margin, zigzag lines
    assert s["support_wall_count"] == "0" and s["support_xy_overrides_z"] == "xy_overrides_z"
    assert s["support_use_towers"] == "false" and s["support_pattern"] == "zigzag"
    assert float(s["support_offset"]) == pytest.approx(CONTACT_MARGIN_MM)
    assert to_curaengine_settings(prof.replace(support_with_sheath=True))["support_wall_count"] == "1"
    assert to_curaengine_settings(prof.replace(support_pattern="rectilinear-grid"))["support_pattern"] == "grid"
    # base lines: spacing + width apart; first layer at PrusaSlicer's first-layer density
    assert float(s["support_line_distance"]) == pytest.approx(prof.support_spacing_mm + prof.support_extrusion_width_mm)
    w0 = prof.support_extrusion_width_mm * prof.first_layer_extrusion_width_mm / prof.extrusion_width_mm
    assert float(s["support_initial_layer_line_distance"]) == pytest.approx(w0 / FIRST_LAYER_DENSITY, rel=1e-5)
    assert float(s["support_xy_distance"]) == pytest.approx(prof.support_xy_gap_mm)


def test_resolve_cura_formulas(tmp_path):
    """Formulas evaluated on our leaf values, as the Cura front end would (CuraEngine never does)."""
    from costmodel.profiles.slicer_settings import resolve_cura_settings

    defs = {"settings": {"support": {"children": {
        "pat": {"type": "enum", "default_value": "lines"},
        "width": {"type": "float", "default_value": 0.4, "children": {
            "roof_width": {"type": "float", "default_value": 0.4, "value": "extruderValue(0, 'width')"}}},
        "walls": {"type": "int", "default_value": 1, "value": "1 if pat == 'grid' else 0"},
        "thick": {"type": "float", "default_value": 0.1, "value": "resolveOrValue('width') * 2"},
        "angles": {"type": "[int]", "default_value": "[ ]", "value": "[0, 90] if walls else []"},
        "on": {"type": "bool", "default_value": False, "value": "any(extruderValues('walls'))"},
        "broken": {"type": "float", "default_value": 3.0, "value": "no_such_function(1)"},
        "plain": {"type": "float", "default_value": 7.0}}}}}
    path = tmp_path / "fdmprinter.def.json"
    path.write_text(json.dumps(defs))
    out = resolve_cura_settings({"width": "0.36", "pat": "zigzag"}, path)
    assert out == {"width": "0.36", "pat": "zigzag", "roof_width": "0.36", "walls": "0", "thick": "0.72",
                   "angles": "[]", "on": "false"}  # broken keeps its default (left out), plain needs nothing
    grid = resolve_cura_settings({"pat": "grid", "walls": "2"}, [path])
    assert grid["walls"] == "2" and grid["angles"] == "[0, 90]" and grid["on"] == "true"  # leaf wins


@needs_cura
def test_cura_command_resolves_leaked_defaults():
    """fdmprinter's default_value leaks (support_wall_count 1, concentric roofs) are replaced by formulas."""
    from slicerplug.verify.slicers import cura_settings, slicer_command

    prof = _profile()
    tool = find_slicer("curaengine")
    s = cura_settings(tool, prof)
    assert s["support_enable"] == "true" and s["support_wall_count"] == "0"
    assert s["support_roof_pattern"] == "lines" and s["support_bottom_pattern"] == "lines"
    assert float(s["support_roof_line_width"]) == pytest.approx(prof.support_extrusion_width_mm)
    assert float(s["support_infill_sparse_thickness"]) == pytest.approx(prof.layer_height_mm)
    assert float(s["speed_support_roof"]) == pytest.approx(prof.support_interface_speed_mm_s)
    argv = slicer_command(tool, "in.stl", "out.gcode", None, prof)
    assert f"support_angle={s['support_angle']}" in argv and "support_wall_count=0" in argv
    assert argv.count("-e0") == 1 and argv[-1] == "out.gcode"
