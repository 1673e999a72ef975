"""The paper-like models (slicerplug/testing/paperlike.py): closed, the volume their dimensions give,
genus where it is the point, and support needed when printed whole in the cost model's best orientation.

No decomposition here (cheap). The support check runs the cost model with a coarser raster
(VOXEL_BUDGET 1e6 instead of 1.6e7: about 0.2 s per orientation); the supports it finds are
hundreds of mm³ or more, far from the 5 mm³ line, on either raster.
"""
from __future__ import annotations

import numpy as np
import pytest

import costmodel
import costmodel.mesh.cost as cm_cost
from slicerplug.testing import paperlike

NAMES = sorted(paperlike.MODELS)


@pytest.fixture(scope="module")
def models():
    return {name: paperlike.MODELS[name]() for name in NAMES}


@pytest.mark.parametrize("name", NAMES)
def test_closed_positive_about_80mm(models, name):
    mesh = models[name]
    assert mesh.is_watertight and mesh.is_winding_consistent
    assert mesh.volume > 0
    assert 60.0 <= float(max(mesh.extents)) <= 95.0
    assert abs(float(mesh.bounds[0][2])) < 1e-9  # resting on z = 0
    assert len(mesh.split(only_watertight=False)) == 1  # one body


@pytest.mark.parametrize("name", NAMES)
def test_volume_matches_dimensions(models, name):
    got, want = float(models[name].volume), paperlike.ANALYTIC[name]
    if name == "genus3":  # three tori minus the two lens-shaped regions where neighbours fuse
        assert 0.75 * want < got < want
    else:  # exact for prisms; spheres are polygonal (-1 %), the figure's neck is approximate
        assert got == pytest.approx(want, rel=0.01)


def test_genus():
    assert paperlike.genus3().euler_number == 2 - 2 * 3
    for name in ("figure_with_arms", "table_with_legs", "helix", "lamp", "h_extruded"):
        assert paperlike.MODELS[name]().euler_number == 2, name


def test_helix_turns():
    mesh = paperlike.helix()  # 2 turns over 80 mm: the section's centre goes round every 40 mm
    for z, angle in ((10.0, 90.0), (20.0, 180.0), (40.0, 360.0), (50.0, 450.0), (70.0, 630.0)):
        sec = mesh.section(plane_origin=[0, 0, z], plane_normal=[0, 0, 1])
        centre = sec.vertices.mean(axis=0)[:2]
        want = 30.0 * np.array([np.cos(np.radians(angle)), np.sin(np.radians(angle))])
        assert np.linalg.norm(centre - want) < 2.0 or np.linalg.norm(centre - want * [1, -1]) < 2.0, (z, centre)


def test_plain_h_is_a_prism():
    plain = paperlike.h_extruded(bar_depth=20.0)
    assert plain.volume == pytest.approx(2 * 14 * 20 * 80 + 38 * 20 * 14, rel=1e-9)


@pytest.mark.parametrize("name", NAMES)
def test_needs_support_whole(models, name, monkeypatch):
    monkeypatch.setattr(cm_cost, "VOXEL_BUDGET", 1_000_000)
    est = costmodel.estimate(models[name], None)  # best of the candidate orientations
    assert est.support_volume_mm3 > 5.0, (name, est.up)


def test_deterministic():
    a, b = paperlike.lamp(), paperlike.lamp()
    assert np.array_equal(a.vertices, b.vertices) and np.array_equal(a.faces, b.faces)
