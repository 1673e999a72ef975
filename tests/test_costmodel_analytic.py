"""Cost model against analytic answers: slicer volumes, a cube, a mushroom, slopes, position."""
from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh

import costmodel.mesh.support as support_mod
from costmodel import estimate, load_profile
from costmodel.mesh.cost import candidate_orientations, compare, rotation_to_z
from costmodel.mesh.slicer import contour_stats, layer_heights, rasterize_layers, slice_polygons
from costmodel.mesh.support import flow_spacing_mm

PLAIN = dict(support_style="snug", support_with_sheath=False, support_interface_layers=0,
             support_bottom_interface_layers=0, support_top_contact_mm=0.2, support_xy_gap_mm=0.6,
             support_threshold_deg=45.0, layer_height_mm=0.2, first_layer_height_mm=0.2,
             first_layer_extrusion_width_mm=0.4, support_extrusion_width_mm=0.4, support_spacing_mm=2.0)


@pytest.fixture
def bare_support(monkeypatch):
    """Support geometry without PrusaSlicer's extras (contact margin, first-layer flange)."""
    monkeypatch.setattr(support_mod, "CONTACT_MARGIN_MM", 0.0)
    monkeypatch.setattr(support_mod, "FIRST_LAYER_EXPANSION_MM", 0.0)
    monkeypatch.setattr(support_mod, "FIRST_LAYER_DENSITY", 0.0)
    return load_profile("prusa-mk4-pla").replace(**PLAIN)


def test_layer_heights():
    top, mid, th = layer_heights(1.0, layer_height_mm=0.3, first_layer_height_mm=0.35)
    assert np.allclose(top, [0.35, 0.65, 0.95, 1.25]) and np.allclose(mid, top - th / 2)


def test_raster_volume_of_sphere_and_contours():
    s = trimesh.creation.icosphere(subdivisions=4, radius=10.0)
    s.apply_translation(-s.bounds[0])
    top, mid, th = layer_heights(20.0, layer_height_mm=0.2, first_layer_height_mm=0.2)
    r = rasterize_layers(s.vertices, s.faces, mid, pixel_mm=0.2, threshold_deg=45, thickness=th)
    vol = float((r.occupied.sum(axis=(1, 2)) * r.pixel_area_mm2 * th).sum())
    assert vol == pytest.approx(s.volume, rel=0.01)
    length, area = contour_stats(s.vertices, s.faces, mid)
    k = len(mid) // 2
    radius = math.sqrt(max(100.0 - (mid[k] - 10.0) ** 2, 0))
    assert length[k] == pytest.approx(2 * math.pi * radius, rel=0.01)
    assert float((area * th).sum()) == pytest.approx(s.volume, rel=0.01)


def test_slice_polygons_box_with_hole():
    outer = trimesh.creation.box((20, 20, 10))
    hole = trimesh.creation.box((8, 8, 12))
    ring = outer.difference(hole)
    ring.apply_translation(-ring.bounds[0])
    polys = slice_polygons(ring.vertices, ring.faces, np.array([1.0, 5.0]))
    assert [round(p.area, 6) for p in polys] == [400.0 - 64.0] * 2


def test_cube_needs_no_support():
    cube = trimesh.creation.box((20, 20, 20))
    for name in ("prusa-mk4-pla", "prusaslicer-2.5-defaults", "ender3-pla"):
        c = estimate(cube, name, up=(0, 0, 1))
        assert c.support_volume_mm3 == 0 and c.support_filament_mm == 0
        assert c.model_filament_mm > 0 and c.time_s > 0


def _mushroom(cap_r=15.0, cap_t=3.0, stem_r=3.0, stem_h=20.0):
    stem = trimesh.creation.cylinder(radius=stem_r, height=stem_h, sections=128)
    stem.apply_translation([0, 0, stem_h / 2])
    cap = trimesh.creation.cylinder(radius=cap_r, height=cap_t, sections=128)
    cap.apply_translation([0, 0, stem_h + cap_t / 2])
    return stem.union(cap)


def test_mushroom_support_is_underside_times_height(bare_support):
    prof = bare_support
    m = _mushroom()
    c = estimate(m, prof, up=(0, 0, 1))
    h = prof.layer_height_mm
    fs = float(flow_spacing_mm(prof.support_extrusion_width_mm, h))
    density = fs / (prof.support_spacing_mm + fs)
    underside = math.pi * (15.0 ** 2 - (3.0 + prof.support_xy_gap_mm) ** 2)
    height = 20.0 - prof.support_top_contact_mm
    expected = underside * height * density
    assert c.support_volume_mm3 == pytest.approx(expected, rel=0.05)


def test_mushroom_with_prusaslicer_extras_costs_more(bare_support):
    bare = estimate(_mushroom(), bare_support, up=(0, 0, 1)).support_volume_mm3
    support_mod.CONTACT_MARGIN_MM = 1.5  # restored by monkeypatch
    grown = estimate(_mushroom(), bare_support, up=(0, 0, 1)).support_volume_mm3
    # the contact margin widens the underside ring by 1.5 mm outward
    ratio = (math.pi * (16.5 ** 2 - 3.6 ** 2)) / (math.pi * (15.0 ** 2 - 3.6 ** 2))
    assert grown / bare == pytest.approx(ratio, rel=0.05)


def _leaning_block(angle_deg, height=15.0, width=10.0, depth=10.0):
    d = height / math.tan(math.radians(angle_deg))
    pts = [(0, 0, 0), (width, 0, 0), (width + d, 0, height), (d, 0, height)]
    pts = pts + [(x, depth, z) for x, _, z in pts]
    return trimesh.convex.convex_hull(np.array(pts, dtype=float))


@pytest.mark.parametrize("threshold", [45.0, 40.0, 50.0])
def test_slope_flips_at_threshold(bare_support, threshold):
    prof = bare_support.replace(support_threshold_deg=threshold)
    shallow = estimate(_leaning_block(30.0), prof, up=(0, 0, 1))  # 30 deg from horizontal: needs support
    steep = estimate(_leaning_block(60.0), prof, up=(0, 0, 1))
    assert shallow.support_volume_mm3 > 100.0
    assert steep.support_volume_mm3 == 0.0
    low = estimate(_leaning_block(60.0), prof.replace(support_threshold_deg=65.0), up=(0, 0, 1))
    assert low.support_volume_mm3 > 30.0  # a 65 deg threshold asks for support under 60 deg


def test_independent_of_position():
    m = _mushroom()
    a = estimate(m, "prusaslicer-2.5-defaults", up=(0, 0, 1))
    moved = m.copy()
    moved.apply_translation([123.4, -56.7, 89.0])
    b = estimate(moved, "prusaslicer-2.5-defaults", up=(0, 0, 1))
    for key in ("support_volume_mm3", "model_filament_mm", "time_s"):
        assert getattr(b, key) == pytest.approx(getattr(a, key), rel=2e-3)


def test_upside_down_mushroom_needs_less_and_best_orientation_reported():
    m = _mushroom()
    up = estimate(m, "prusa-mk4-pla", up=(0, 0, 1))
    down = estimate(m, "prusa-mk4-pla", up=(0, 0, -1))
    assert down.support_volume_mm3 < 0.1 * up.support_volume_mm3
    best = estimate(m, "prusa-mk4-pla")
    assert best.support_volume_mm3 <= down.support_volume_mm3 + 1e-9
    assert len(best.candidates) == len(candidate_orientations(m)) >= 6
    d = best.to_dict()
    for key in ("support_filament_mm", "support_volume_mm3", "model_filament_mm", "filament_mm", "mass_g",
                "cost", "time_s", "up", "layer_support_area_mm2", "layer_support_volume_mm3"):
        assert key in d
    assert len(d["layer_support_area_mm2"]) == best.layers


def test_rotation_to_z():
    for u in [(1, 0, 0), (0, -1, 0), (0, 0, -1), (1, 2, 3)]:
        r = rotation_to_z(u)
        v = np.asarray(u, float) / np.linalg.norm(u)
        assert np.allclose(r @ v, [0, 0, 1]) and np.allclose(r @ r.T, np.eye(3))


def test_compare_saving():
    m = _mushroom()
    stem = trimesh.creation.cylinder(radius=3.0, height=20.0, sections=64)
    stem.apply_translation([0, 0, 10])
    cap = trimesh.creation.cylinder(radius=15.0, height=3.0, sections=64)
    cap.apply_translation([0, 0, 1.5])
    cmp = compare(m, [stem, cap], "prusa-mk4-pla", whole_up=(0, 0, 1))
    assert cmp.saving > 0.95
    assert cmp.parts_filament_mm < cmp.whole.filament_mm
    assert cmp.to_dict()["saving"] == cmp.saving


def test_bad_mesh():
    from costmodel.errors import MeshError

    with pytest.raises(MeshError):
        estimate(trimesh.Trimesh(), "prusa-mk4-pla", up=(0, 0, 1))
    with pytest.raises(ValueError):
        estimate(trimesh.creation.box((1, 1, 1)), "prusa-mk4-pla", up=(0, 0, 0))


def _bridge():
    left = trimesh.creation.box((5, 10, 10))
    left.apply_translation([-12.5, 0, 5])
    right = left.copy()
    right.apply_translation([25, 0, 0])
    span = trimesh.creation.box((30, 10, 2))
    span.apply_translation([0, 0, 11])
    return trimesh.boolean.union([left, right, span])


def test_bridges_supported_only_when_asked():
    prof = load_profile("prusaslicer-2.5-defaults")
    assert not prof.support_bridges  # PrusaSlicer default: dont_support_bridges = 1
    free = estimate(_bridge(), prof, up=(0, 0, 1))
    held = estimate(_bridge(), prof.replace(support_bridges=True), up=(0, 0, 1))
    assert free.support_volume_mm3 == 0.0
    # 20 x 10 mm span, 10 mm high, at least the base density
    assert held.support_volume_mm3 > 20 * 10 * 9.5 * 0.1


def test_build_plate_only_drops_columns_on_the_model():
    base = trimesh.creation.box((30, 30, 4))
    base.apply_translation([0, 0, 2])
    post = trimesh.creation.box((4, 4, 12))
    post.apply_translation([0, 0, 10])
    roof = trimesh.creation.box((12, 12, 2))
    roof.apply_translation([0, 0, 17])  # overhangs the post, above the base plate
    m = trimesh.boolean.union([base, post, roof])
    prof = load_profile("prusa-mk4-pla")
    everywhere = estimate(m, prof, up=(0, 0, 1))
    plate = estimate(m, prof.replace(support_on_build_plate_only=True), up=(0, 0, 1))
    assert everywhere.support_volume_mm3 > 50 and plate.support_volume_mm3 == 0.0


def test_an_island_too_narrow_for_the_lines_prints_its_outline():
    """A 0.8 x 14 mm strip prints as its loop (~29.4 mm unshrunk: the mean of the pixel-edge and rim counts),
    a 20 mm square as its lines (no excess); two islands in one layer add up; a strip narrower than a line
    prints no loop, and the loop runs half a line inside the outline (2 pi half widths shorter)."""
    px = 0.1
    base = np.zeros((2, 260, 420), dtype=bool)
    base[1, 10:18, 10:150] = True  # the strip, 8 x 140 px
    base[1, 40:240, 200:400] = True  # the square, 200 x 200 px
    lines_per_mm = np.array([0.5, 0.5])
    excess = support_mod._loop_excess_mm(base, px, lines_per_mm, 0.0)
    strip_outline = 0.5 * (2 * (8 + 140) + (2 * 140 + 2 * 8 - 4)) * px
    assert excess[0] == 0.0
    assert excess[1] == pytest.approx(strip_outline - 0.8 * 14.0 * 0.5, abs=1e-9)
    shrunk = support_mod._loop_excess_mm(base, px, lines_per_mm, 2.0)[1]  # the loop 0.2 mm inside
    assert shrunk == pytest.approx(strip_outline - 2 * math.pi * 0.2 - 0.8 * 14.0 * 0.5, abs=1e-9)
    thin = np.zeros_like(base)
    thin[1, 10:12, 10:150] = True  # 0.2 mm: narrower than a 0.4 mm line
    assert support_mod._loop_excess_mm(thin, px, lines_per_mm, 2.0)[1] == 0.0
    base[1, 10:18, 10:150] = False  # the square alone: filled by lines
    assert support_mod._loop_excess_mm(base, px, lines_per_mm, 2.0)[1] == 0.0
    # grown to the grid, the strip's loop (measured before the snap) against the fill of what it grew to
    snapped = np.zeros_like(base)
    snapped[1, 0:30, 0:160] = True  # 3 x 16 mm
    strip = np.zeros_like(base)
    strip[1, 10:18, 10:150] = True
    got = support_mod._loop_excess_mm(snapped, px, lines_per_mm, 0.0, strip)[1]
    assert got == pytest.approx(strip_outline - 3.0 * 16.0 * 0.5, abs=1e-9)


def test_the_strip_under_a_groove_ceiling_is_a_loop_per_layer():
    """A 20 mm cube with a 12 x 1 x 1 mm groove in one side at mid height: the contact margin grows the
    groove's ceiling 1.5 mm into the air beside the face, and that strip, a column down to the bed, is too
    narrow for the grid's lines. PrusaSlicer 2.5 (this profile, grid style) prints a loop round it on every
    layer: 109.7 mm³ of support; counted as lines at the base density it was 17.8 mm³."""
    cube = trimesh.creation.box(extents=[20.0, 20.0, 20.0])
    cube.apply_translation([0.0, 0.0, 10.0])
    groove = trimesh.creation.box(extents=[12.0, 2.0, 1.0])
    groove.apply_translation([0.0, 10.0, 10.0])
    part = trimesh.boolean.difference([cube, groove], engine="manifold")
    sup = estimate(part, "prusa-mk4-pla", up=(0.0, 0.0, 1.0)).support_volume_mm3
    assert 90.0 < sup < 130.0


def _no_step_rule(monkeypatch):
    """The support model with the slope test on the triangles only (step 1b off)."""
    monkeypatch.setattr(support_mod, "unsupported", lambda occ, reach_px: np.zeros_like(occ))


def _tilted(mesh, angle_deg, axis):
    m = mesh.copy()
    m.apply_transform(trimesh.transformations.rotation_matrix(math.radians(angle_deg), axis))
    m.apply_translation([0.0, 0.0, -m.bounds[0, 2]])
    return m


def test_a_tip_in_the_air_gets_a_column(monkeypatch):
    """A cone pointing down, every face 70 deg steep, its tip 10 mm above the bed beside a cube: the slope
    test sees nothing, the tip's first layer has nothing under it, and PrusaSlicer supports it."""
    cube = trimesh.creation.box((10.0, 10.0, 10.0))
    cube.apply_translation([0.0, 0.0, 5.0])
    cone = trimesh.creation.cone(radius=3.0, height=3.0 * math.tan(math.radians(70.0)), sections=64)
    cone.apply_transform(trimesh.transformations.rotation_matrix(math.pi, [1, 0, 0]))
    cone.apply_translation([20.0, 0.0, 10.0 - cone.bounds[0, 2]])
    m = trimesh.util.concatenate([cube, cone])
    prof = load_profile("prusa-mk4-pla")
    with_rule = estimate(m, prof, up=(0, 0, 1))
    # a column at least the contact margin's disk wide, at the base density, from the bed to the tip
    fs = float(flow_spacing_mm(prof.support_extrusion_width_mm, prof.layer_height_mm))
    least = math.pi * 1.0 ** 2 * 9.0 * fs / (prof.support_spacing_mm + fs)
    assert with_rule.support_volume_mm3 > least
    _no_step_rule(monkeypatch)
    assert estimate(m, prof, up=(0, 0, 1)).support_volume_mm3 == 0.0


def test_a_disc_tilted_within_the_threshold_is_held_at_its_rim():
    """A 24 x 4 mm disc tilted 44 deg: its faces are all steeper than the auto threshold (41.6 deg), but
    where the rim meets the flat faces near the bottom the edge is shallower than the threshold and each
    layer sticks out past the one below. PrusaSlicer 2.5 (this profile) prints 125 mm³ of support there,
    the model 64 mm³ (it flags only what sticks out a whole pixel); the triangles' slope test alone found
    none. Tilted about its own flat face's edge, a slab of the same angle has no such edge and needs none."""
    prof = load_profile("prusa-mk4-pla")
    disc = _tilted(trimesh.creation.cylinder(radius=12.0, height=4.0, sections=128), 44.0, [1, 0, 0])
    assert 30.0 < estimate(disc, prof, up=(0, 0, 1)).support_volume_mm3 < 250.0
    slab = _tilted(trimesh.creation.box((30.0, 30.0, 4.0)), 44.0, [1, 0, 0])
    assert estimate(slab, prof, up=(0, 0, 1)).support_volume_mm3 == 0.0


@pytest.mark.parametrize("seed", range(3))
def test_steep_faces_stay_unsupported_in_any_placement(seed):
    """Faces 3 deg steeper than the threshold need nothing, whatever their direction on the raster: the
    leaning block (only its leaning face overhangs; its edges are as steep) and an upside-down cone frustum
    (its rim is level with the top), turned about z and moved by fractions of a pixel."""
    rng = np.random.default_rng(seed)
    prof = load_profile("prusa-mk4-pla")
    steep = prof.effective_threshold_deg + 3.0
    r_top, h = 12.0, 10.0
    r_bot = r_top - h / math.tan(math.radians(steep))
    ring = np.linspace(0.0, 2 * math.pi, 96, endpoint=False)
    pts = [(r * math.cos(a), r * math.sin(a), z) for r, z in ((r_bot, 0.0), (r_top, h)) for a in ring]
    frustum = trimesh.convex.convex_hull(np.array(pts))
    for mesh in (_leaning_block(steep), frustum):
        m = mesh.copy()
        m.apply_transform(trimesh.transformations.rotation_matrix(rng.uniform(0, 2 * math.pi), [0, 0, 1]))
        m.apply_translation([*rng.uniform(0.0, 1.0, 2), 0.0])
        assert estimate(m, prof, up=(0, 0, 1)).support_volume_mm3 == 0.0
