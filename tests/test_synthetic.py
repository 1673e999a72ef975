"""Synthetic 2PD ground truth (slicerplug.testing.synthetic) and the independent pyramidality evaluator."""
from __future__ import annotations

import numpy as np
import pytest
import shapely
import shapely.affinity
import trimesh

from slicerplug.testing.synthetic import (FAMILIES_2D, FAMILIES_3D, best_pyramidality, candidate_ups, coverage_and_overlap,
                                  cube_mesh, generate, mushroom_mesh, pyramidal_measures, pyramidality, random_2pd,
                                  random_rotation)

# ----------------------------------------------------------------------------- the evaluator


def test_pyramidality_of_simple_shapes_is_analytic():
    box = shapely.box(0, 0, 3, 1)
    assert pyramidality(box, (0, 1)) == pytest.approx(1.0)
    assert pyramidality(box, (-1, 0)) == pytest.approx(1.0)
    # a disc: projected area = 2r*r + pi r^2 / 2 over area pi r^2
    disc = shapely.Point(0, 0).buffer(1.0, quad_segs=256)
    assert pyramidality(disc, (0, 1), pitch=0.002) == pytest.approx(np.pi / (2 + np.pi / 2), abs=2e-3)
    # an upside-down T (bar 2 x 0.3 on top of a 0.4 x 1 stem): deficit = the two 0.8 x 1 gaps
    t = shapely.union_all([shapely.box(-1, 0, 1, 0.3), shapely.box(-0.2, -1, 0.2, 0)])
    assert pyramidality(t, (0, -1)) == pytest.approx(1.0)
    assert pyramidality(t, (0, 1)) == pytest.approx(1.0 / 2.6, abs=2e-3)
    m = pyramidal_measures(t, (0, 1), pitch=0.001)
    assert m.size == pytest.approx(1.0, abs=2e-3) and m.deficit == pytest.approx(1.6, abs=3e-3)


def test_pyramidality_3d_is_analytic():
    box = trimesh.creation.box(extents=(2, 3, 4))
    assert pyramidality(box, (0, 0, 1)) == pytest.approx(1.0)
    sphere = trimesh.creation.icosphere(subdivisions=5)
    # projected volume pi + 2 pi / 3 (base at the south pole) over 4 pi / 3
    assert pyramidality(sphere, (0, 0, 1), pitch=0.01) == pytest.approx(0.8, abs=3e-3)
    hemi = sphere.slice_plane((0, 0, 0), (0, 0, 1), cap=True)
    assert pyramidality(hemi, (0, 0, 1), pitch=0.01) == pytest.approx(1.0, abs=1e-3)
    assert pyramidality(hemi, (0, 0, -1), pitch=0.01) == pytest.approx(2 / 3, abs=3e-3)


def test_pyramidality_is_invariant_under_rigid_motion():
    rng = np.random.default_rng(7)
    poly, truth = generate("house", rng, dimension=2, rotate=False)
    base = [pyramidality(p, u) for p, u in zip(truth.parts, truth.ups)] + [pyramidality(poly, (0, 1))]
    for _ in range(3):
        rot = random_rotation(rng, 2)
        shift = rng.uniform(-50, 50, 2)
        coeffs = [rot[0, 0], rot[0, 1], rot[1, 0], rot[1, 1], *shift]
        moved = [pyramidality(shapely.affinity.affine_transform(p, coeffs), rot @ u) for p, u in zip(truth.parts, truth.ups)]
        moved.append(pyramidality(shapely.affinity.affine_transform(poly, coeffs), rot @ np.array([0, 1.0])))
        np.testing.assert_allclose(moved, base, atol=5e-3)
    mesh = mushroom_mesh()
    up = np.array([0.3, -0.2, 1.0])
    ref = pyramidality(mesh, up)
    for _ in range(2):
        m = np.eye(4)
        m[:3, :3] = random_rotation(rng, 3)
        m[:3, 3] = rng.uniform(-50, 50, 3)
        assert pyramidality(mesh.copy().apply_transform(m), m[:3, :3] @ up) == pytest.approx(ref, abs=5e-3)


def test_coverage_and_overlap_3d_and_2d():
    whole = cube_mesh(10.0)
    lower = trimesh.creation.box(extents=(10, 10, 4)).apply_translation((5, 5, 2))
    upper = trimesh.creation.box(extents=(10, 10, 6)).apply_translation((5, 5, 7))
    assert coverage_and_overlap(whole, [lower, upper], pitch=0.25) == pytest.approx((0.0, 0.0), abs=1e-9)
    # lift the upper part by 1 mm: a 1 mm gap at z = 4..5 and 1 mm sticking out above z = 10
    lifted = upper.copy().apply_translation((0, 0, 1))
    cov, ovl = coverage_and_overlap(whole, [lower, lifted], pitch=0.25)
    assert cov == pytest.approx(0.1 + 0.1) and ovl == pytest.approx(0.0, abs=1e-9)
    sunk = upper.copy().apply_translation((0, 0, -1))
    cov, ovl = coverage_and_overlap(whole, [lower, sunk], pitch=0.25, up=(1, 2, 3))
    assert cov == pytest.approx(0.1, abs=0.01) and ovl == pytest.approx(0.1, abs=0.01)
    square = shapely.box(0, 0, 2, 2)
    cov, ovl = coverage_and_overlap(square, [shapely.box(0, 0, 1.5, 2), shapely.box(1, 0, 2, 1)])
    assert cov == pytest.approx(0.5 / 4) and ovl == pytest.approx(0.5 / 4)


def test_evaluator_rejects_bad_input():
    with pytest.raises(ValueError):
        pyramidality(shapely.box(0, 0, 1, 1), (0, 0))
    with pytest.raises(ValueError):
        pyramidality(shapely.box(0, 0, 1, 1), (0, 1, 0))
    with pytest.raises(TypeError):
        pyramidality("square", (0, 1))


# ----------------------------------------------------------------------------- ground truth, 2D


def _side(geom, point, normal):
    c = np.asarray(geom.centroid.coords[0]) if isinstance(geom, shapely.Geometry) else geom.center_mass
    return float(np.dot(c - point, normal))


@pytest.mark.parametrize("family", FAMILIES_2D)
@pytest.mark.parametrize("seed", [0, 1])
def test_2d_ground_truth(family, seed):
    poly, truth = generate(family, seed, dimension=2, size_mm=40.0)
    assert poly.is_valid and isinstance(poly, shapely.Polygon)
    assert truth.family == family and truth.dimension == 2
    extent = max(np.ptp(np.asarray(poly.bounds).reshape(2, 2), axis=0))
    canonical, _ = generate(family, seed, dimension=2, size_mm=40.0, rotate=False)
    assert max(np.ptp(np.asarray(canonical.bounds).reshape(2, 2), axis=0)) == pytest.approx(40.0)
    # the parts tile the shape, on either side of the cut line
    a, b = truth.parts
    assert a.area + b.area == pytest.approx(poly.area, rel=1e-9)
    assert a.intersection(b).area < 1e-9 * poly.area
    assert shapely.union_all([a, b]).symmetric_difference(poly).area < 1e-6 * poly.area
    assert _side(a, truth.cut_point, truth.cut_normal) < 0 < _side(b, truth.cut_point, truth.cut_normal)
    tol = 1e-9 * extent
    assert ((shapely.get_coordinates(a) - truth.cut_point) @ truth.cut_normal).max() < tol
    assert ((shapely.get_coordinates(b) - truth.cut_point) @ truth.cut_normal).min() > -tol
    assert np.linalg.norm(truth.cut_normal) == pytest.approx(1.0)
    np.testing.assert_allclose(np.linalg.norm(truth.ups, axis=1), 1.0)
    # the cut is not along an axis (random rotation)
    assert np.abs(truth.cut_normal).min() > 1e-3
    for part, up in zip(truth.parts, truth.ups):
        assert pyramidality(part, up, pitch=extent / 500) >= 0.99
    whole, _ = best_pyramidality(poly, pitch=extent / 300)
    assert whole < 0.9


def test_2d_analytic_areas():
    poly, truth = generate("cross", 3, dimension=2, rotate=False)
    p = truth.params
    scale = truth.transform[0, 0]
    a, w, bar = p["half_width"], p["arm"], p["bar"]
    expected = 2 * a * (p["below"] + bar + p["above"]) + 2 * w * bar - 2 * a * bar
    assert poly.area == pytest.approx(expected * scale**2, rel=1e-12)
    poly, truth = generate("hourglass", 4, dimension=2, rotate=False)
    p = truth.params
    scale = truth.transform[0, 0]
    h1, h2 = poly.bounds[1] / -scale, poly.bounds[3] / scale
    expected = (p["bottom"] + p["waist"]) * h1 + (p["top"] + p["waist"]) * h2
    assert poly.area == pytest.approx(expected * scale**2, rel=1e-9)


def test_generators_are_reproducible_and_validate_arguments():
    a, ta = generate("letter_h", 11, dimension=2)
    b, tb = generate("letter_h", np.random.default_rng(11), dimension=2)
    assert a.equals_exact(b, 0.0)
    np.testing.assert_array_equal(ta.ups, tb.ups)
    shape, truth = random_2pd(5, dimension=2)
    assert truth.family in FAMILIES_2D
    with pytest.raises(ValueError, match="unknown"):
        generate("teapot", 0, dimension=2)
    with pytest.raises(ValueError, match="dimension"):
        generate("mushroom", 0, dimension=4)


def test_some_2d_cases_have_holes():
    holes = [len(generate(f, s, dimension=2)[0].interiors) for f in ("frame", "letter_h") for s in range(6)]
    assert min(holes[:6]) == 1 and max(holes[6:]) == 1


# ----------------------------------------------------------------------------- ground truth, 3D


@pytest.mark.parametrize("family", FAMILIES_3D)
def test_3d_ground_truth(family):
    mesh, truth = generate(family, 2, dimension=3, size_mm=40.0)
    assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0
    canonical, _ = generate(family, 2, dimension=3, size_mm=40.0, rotate=False)
    assert canonical.extents.max() == pytest.approx(40.0)
    a, b = truth.parts
    assert a.is_watertight and b.is_watertight
    assert a.volume + b.volume == pytest.approx(mesh.volume, rel=1e-9)
    assert _side(a, truth.cut_point, truth.cut_normal) < 0 < _side(b, truth.cut_point, truth.cut_normal)
    # each part lies on its side of the cut plane and has its cut face in it
    d0 = (a.vertices - truth.cut_point) @ truth.cut_normal
    d1 = (b.vertices - truth.cut_point) @ truth.cut_normal
    assert d0.max() < 1e-9 * 40 and d1.min() > -1e-9 * 40
    assert np.abs(d0).min() < 1e-9 * 40 and np.abs(d1).min() < 1e-9 * 40
    for part, up in zip(truth.parts, truth.ups):
        assert pyramidality(part, up, pitch=0.4) >= 0.99
    whole, _ = best_pyramidality(mesh, ups=candidate_ups(mesh, n=96, boundary=24), pitch=1.0)
    assert whole < 0.9


def test_3d_analytic_volumes():
    mesh, truth = generate("cross", 0, dimension=3, rotate=False)
    p = truth.params
    s = truth.transform[0, 0]
    a, d, w, bar = p["post"], p["bar_depth"], p["arm"], p["bar"]
    expected = 4 * a * a * (p["below"] + bar + p["above"]) + 4 * w * d * bar - 4 * a * a * bar
    assert mesh.volume == pytest.approx(expected * s**3, rel=1e-9)
    assert cube_mesh(20.0).volume == pytest.approx(8000.0)
    np.testing.assert_allclose(cube_mesh(2.0, center=(1, 2, 3)).bounds, [[0, 1, 2], [2, 3, 4]])


def test_mushroom_mesh():
    mesh = mushroom_mesh(stem_radius_mm=6, stem_height_mm=18, cap_radius_mm=20, cap_height_mm=12, cap_rim_mm=3)
    assert mesh.is_watertight and mesh.volume > 0
    expected = np.pi * (36 * 18 + 400 * 3) + 2 / 3 * np.pi * 400 * 12
    assert mesh.volume == pytest.approx(expected, rel=0.01)  # 64-gon vs circle: 0.16 % short
    np.testing.assert_allclose(mesh.bounds[:, 2], [0, 33], atol=1e-9)
    stem = mesh.slice_plane((0, 0, 18), (0, 0, -1), cap=True)
    cap = mesh.slice_plane((0, 0, 18), (0, 0, 1), cap=True)
    assert pyramidality(stem, (0, 0, 1)) > 0.99 and pyramidality(cap, (0, 0, 1)) > 0.99
    assert pyramidality(mesh, (0, 0, 1)) < 0.9 and pyramidality(mesh, (0, 0, -1)) < 0.9
    disc = mushroom_mesh(cap="cylinder")
    assert disc.volume == pytest.approx(np.pi * (36 * 18 + 400 * 12), rel=0.01)
    with pytest.raises(ValueError):
        mushroom_mesh(stem_radius_mm=30)
