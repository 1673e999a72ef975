"""A few cost-model estimates checked against PrusaSlicer 2.5 itself (skipped without prusa-slicer).

Same mesh, same placement, same settings (``to_prusaslicer_ini``); support filament counted from the
G-code (``;TYPE:Support material`` + interface, forward extrusion only) by the benchmark's reader.
"""
from __future__ import annotations

import importlib.util
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
import trimesh

from costmodel import estimate, load_profile
from costmodel.mesh.cost import place
from costmodel.profiles.slicer_settings import to_prusaslicer_ini

pytestmark = [pytest.mark.slicer,
              pytest.mark.skipif(shutil.which("prusa-slicer") is None, reason="prusa-slicer not on PATH")]


def _counter():
    path = Path(__file__).resolve().parents[1] / "benchmarks" / "costmodel_vs_prusaslicer.py"
    spec = importlib.util.spec_from_file_location("_cm_bench", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.count_gcode


def _slice(mesh, profile, tmp_path):
    ini = tmp_path / "p.ini"
    ini.write_text(to_prusaslicer_ini(profile))
    stl = tmp_path / "m.stl"
    trimesh.Trimesh(place(np.asarray(mesh.vertices), (0, 0, 1)), mesh.faces).export(stl)
    out = tmp_path / "m.gcode"
    subprocess.run(["prusa-slicer", "--export-gcode", "--load", str(ini), str(stl), "-o", str(out)],
                   capture_output=True, check=True, timeout=300)
    return _counter()(out)


def _table():
    stem = trimesh.creation.cylinder(radius=3.0, height=20.0, sections=48)
    stem.apply_translation([0, 0, 10])
    cap = trimesh.creation.cylinder(radius=14.0, height=3.0, sections=96)
    cap.apply_translation([0, 0, 21.5])
    return stem.union(cap)


def _arch():
    block = trimesh.creation.box((36, 12, 16))
    block.apply_translation([0, 0, 8])
    hole = trimesh.creation.cylinder(radius=10.0, height=14.0, sections=96)
    hole.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    return block.difference(hole)


def _ball_on_pole():
    pole = trimesh.creation.cylinder(radius=2.5, height=18.0, sections=48)
    pole.apply_translation([0, 0, 9])
    ball = trimesh.creation.icosphere(subdivisions=3, radius=9.0)
    ball.apply_translation([0, 0, 26])
    return pole.union(ball)


@pytest.mark.parametrize("make", [_table, _arch, _ball_on_pole])
def test_support_and_filament_close_to_prusaslicer(tmp_path, make):
    prof = load_profile("prusaslicer-2.5-defaults")
    mesh = make()
    ps = _slice(mesh, prof, tmp_path)
    ours = estimate(mesh, prof, up=(0, 0, 1))
    assert ps["support_mm"] > 50
    assert ours.support_filament_mm == pytest.approx(ps["support_mm"], rel=0.35)
    assert ours.filament_mm == pytest.approx(ps["filament_mm"], rel=0.15)
    assert ours.time_s == pytest.approx(ps["time_s"], rel=0.35)


def test_no_support_when_prusaslicer_prints_none(tmp_path):
    prof = load_profile("prusaslicer-2.5-defaults")
    cone = trimesh.creation.cone(radius=12.0, height=20.0, sections=96)  # 59 deg walls: self-supporting
    ps = _slice(cone, prof, tmp_path)
    ours = estimate(cone, prof, up=(0, 0, 1))
    assert ps["support_mm"] == 0 and ours.support_filament_mm == 0
