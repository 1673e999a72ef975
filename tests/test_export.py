"""Part export: exact planar cuts, placement, pins, plate (§4.5), on generated labelled shapes."""
from __future__ import annotations

import shutil
import subprocess
import zipfile

import numpy as np
import pytest
import trimesh
from manifold3d import Manifold

from slicerplug.testing.containment import points_inside
from slicerplug.parts.cutting import interface_patches, to_manifold, to_trimesh
from slicerplug.errors import ExportError
from slicerplug.parts.export import export_all, export_parts
from slicerplug.parts.placement import pack, rotation_to_z
from slicerplug.parts.threemf import PlateObject, plate_3mf_bytes

PRUSA = shutil.which("prusa-slicer")


# ---------------------------------------------------------------- fixtures: meshes + label grids

def _grid(mesh: trimesh.Trimesh, pitch: float):
    lo, hi = mesh.bounds
    axes = [np.arange(a + pitch / 2, b, pitch) for a, b in zip(lo, hi)]
    origin = np.array([a[0] for a in axes])
    g = np.stack(np.meshgrid(*axes, indexing="ij"), -1)
    inside = points_inside(mesh.vertices, mesh.faces, g.reshape(-1, 3)).reshape(g.shape[:3])
    return g, inside, origin


def mushroom():
    """Stem r=6 h=20 under a half-sphere cap r=15; labels: stem 0, cap 1 (cut at z=20)."""
    stem = Manifold.cylinder(20, 6, 6, 64)
    cap = Manifold.sphere(15, 96).trim_by_plane((0, 0, 1), 0).translate((0, 0, 20))
    mesh = to_trimesh(stem + cap)
    g, inside, origin = _grid(mesh, 1.0)
    labels = np.where(inside, (g[..., 2] > 20).astype(np.int16), -1).astype(np.int16)
    return mesh, labels, origin, 1.0, np.array([[0.03, 0.0, -1.0], [0.0, 0.05, 1.0]])


def tbeam():
    """T-beam (flange 60x20x4 on a web 60x4x26), labelled by the slanted plane x + z/2 = 25."""
    flange = Manifold.cube((60, 20, 4)).translate((0, 0, 26))
    web = Manifold.cube((60, 4, 26)).translate((0, 8, 0))
    mesh = to_trimesh(flange + web)
    g, inside, origin = _grid(mesh, 1.0)
    n = np.array([1.0, 0.0, 0.5]) / np.linalg.norm([1.0, 0.0, 0.5])
    labels = np.where(inside, (g @ n > 25).astype(np.int16), -1).astype(np.int16)
    return mesh, labels, origin, 1.0, np.array([-n + [0.0, 0.05, 0.0], n])


def table():
    """Slab 60x30x5 at z=20 on two 10 mm legs: legs 0 and 1, top 2."""
    top = Manifold.cube((60, 30, 5)).translate((0, 0, 20))
    legs = Manifold.cube((10, 30, 20)) + Manifold.cube((10, 30, 20)).translate((50, 0, 0))
    mesh = to_trimesh(top + legs)
    g, inside, origin = _grid(mesh, 1.0)
    lab = np.where(g[..., 2] > 20, 2, np.where(g[..., 0] < 30, 0, 1))
    labels = np.where(inside, lab, -1).astype(np.int16)
    return mesh, labels, origin, 1.0, np.array([[0, 0, 1.0], [0, 0, 1.0], [0, 0, -1.0]])


def ragged_l():
    """An L-bracket whose two labels meet along a noisy (voxel-jittered) boundary near x = 20."""
    mesh = to_trimesh(Manifold.cube((40, 20, 6)) + Manifold.cube((6, 20, 30)).translate((34, 0, 0)))
    g, inside, origin = _grid(mesh, 1.0)
    rng = np.random.default_rng(3)
    jitter = rng.integers(-1, 2, size=g.shape[:3])
    lab = (g[..., 0] + jitter > 20).astype(np.int16)
    labels = np.where(inside, lab, -1).astype(np.int16)
    return mesh, labels, origin, 1.0, np.array([[1.0, 0, 0], [-1.0, 0, 0]])


SHAPES = {"mushroom": mushroom, "tbeam": tbeam, "table": table, "ragged_l": ragged_l}


def _back_to_input(part):
    m = part.mesh.copy()
    m.apply_transform(np.linalg.inv(np.asarray(part.to_print_frame)))
    return m


# ---------------------------------------------------------------- the judged properties

@pytest.mark.parametrize("name", sorted(SHAPES))
def test_parts_are_exact_planar_and_base_down(name, tmp_path):
    mesh, labels, origin, pitch, ups = SHAPES[name]()
    k = int(labels.max()) + 1
    res = export_all(mesh, labels, origin, pitch, ups, tmp_path, connectors="none")
    assert len(res.parts) == k
    vin = mesh.volume
    assert sum(p.volume_mm3 for p in res.parts) == pytest.approx(vin, rel=5e-3)
    back = [to_manifold(_back_to_input(p)) for p in res.parts]
    overlap = sum((back[i] ^ back[j]).volume() for i in range(k) for j in range(i + 1, k))
    assert overlap < 1e-3 * vin
    for p in res.parts:
        assert p.mesh.is_watertight
        assert p.mesh.vertices[:, 2].min() == pytest.approx(0.0, abs=1e-9)
        size = np.linalg.norm(np.ptp(p.mesh.vertices, axis=0))
        assert p.interfaces, f"part {p.index} has no interface"
        for f in p.interfaces:
            assert f["max_dev_mm"] <= 0.01 * size
        # the file on disk is the print-frame mesh
        disk = trimesh.load(tmp_path / p.file)
        assert disk.is_watertight and disk.volume == pytest.approx(p.volume_mm3, rel=1e-6)
    assert (tmp_path / "plate.3mf").exists()


def test_mushroom_cut_is_exactly_at_the_label_plane(tmp_path):
    mesh, labels, origin, pitch, ups = mushroom()
    parts = export_parts(mesh, labels, origin, pitch, ups, tmp_path, connectors="none")
    stem_vol = np.pi * 6**2 * 20
    cap_vol = 2 / 3 * np.pi * 15**3
    # polygonal stem / sphere: within the tessellation error, and exactly complementary
    assert parts[0].volume_mm3 == pytest.approx(stem_vol, rel=0.01)
    assert parts[1].volume_mm3 == pytest.approx(cap_vol, rel=0.01)
    for p, bottom_r in zip(parts, (6.0, 15.0)):
        # the up-vectors were 2-3 degrees off; both parts now rest exactly on the cut face z = 20
        assert p.up_source.startswith("interface")
        assert abs(abs(p.up[2]) - 1.0) < 1e-12
        f = p.interfaces[0]
        assert f["point"][2] == pytest.approx(20.0, abs=1e-9)
        assert f["area_mm2"] == pytest.approx(np.pi * 36, rel=0.01)
        # the cut face lies on the bed: the bottom layer is the stem disk / the whole flat cap
        section = p.mesh.section(plane_origin=(0, 0, 1e-6), plane_normal=(0, 0, 1))
        assert section is not None
        assert section.to_2D()[0].area == pytest.approx(np.pi * bottom_r**2, rel=0.02)


def test_slanted_interface_is_the_fitted_plane(tmp_path):
    mesh, labels, origin, pitch, ups = tbeam()
    parts = export_parts(mesh, labels, origin, pitch, ups, tmp_path, connectors="none")
    n = np.array([1.0, 0.0, 0.5]) / np.linalg.norm([1.0, 0.0, 0.5])
    f = parts[0].interfaces[0]
    assert np.degrees(np.arccos(np.clip(np.asarray(f["normal"]) @ n, -1, 1))) < 1.0
    assert np.asarray(f["point"]) @ n == pytest.approx(25.0, abs=0.5)
    # no voxel staircase: the interface is one plane, not hundreds of axis-aligned faces
    assert f["max_dev_mm"] < 1e-6


def test_to_print_frame_maps_input_onto_file(tmp_path):
    mesh, labels, origin, pitch, ups = table()
    parts = export_parts(mesh, labels, origin, pitch, ups, tmp_path, connectors="none")
    for p in parts:
        t = np.asarray(p.to_print_frame)
        assert np.allclose(t[:3, :3] @ t[:3, :3].T, np.eye(3), atol=1e-12)
        assert np.linalg.det(t[:3, :3]) == pytest.approx(1.0)
        up = np.asarray(p.up)
        assert np.allclose(t[:3, :3] @ up, [0, 0, 1], atol=1e-9)
    # the back-transformed parts rebuild the input
    total = trimesh.util.concatenate([_back_to_input(p) for p in parts])
    assert total.volume == pytest.approx(mesh.volume, rel=1e-9)


def test_pins_are_vertical_matching_and_parts_stay_closed(tmp_path):
    mesh, labels, origin, pitch, ups = mushroom()
    res = export_all(mesh, labels, origin, pitch, ups, tmp_path, connectors="pins")
    assert len(res.pins) >= 1
    pin = res.pins[0]
    assert (tmp_path / pin.file).exists()
    assert pin.mesh.is_watertight and pin.mesh.vertices[:, 2].min() == pytest.approx(0.0)
    conn = res.parts[0].connectors[0]
    assert conn["hole_diameter_mm"] == pytest.approx(conn["diameter_mm"] + 2 * 0.15)
    assert pin.length_mm < sum(conn["depth_mm"])
    for p in res.parts:
        assert p.mesh.is_watertight
        # the hole opens at the bed (both parts stand on the cut face): the bottom layer has a hole
        poly = p.mesh.section(plane_origin=(0, 0, 0.5), plane_normal=(0, 0, 1)).to_2D()[0].polygons_full
        assert sum(len(g.interiors) for g in poly) == len(p.connectors)
    removed = mesh.volume - sum(p.volume_mm3 for p in res.parts)
    assert removed > 0


def test_no_pins_on_slanted_or_thin_interfaces(tmp_path):
    mesh, labels, origin, pitch, ups = tbeam()
    res = export_all(mesh, labels, origin, pitch, ups, tmp_path, connectors="pins")
    assert res.pins == [] and res.skipped_connectors


def test_plate_items_do_not_overlap_and_fit_bed(tmp_path):
    mesh, labels, origin, pitch, ups = table()
    from costmodel.profiles import PrinterProfile

    prof = PrinterProfile(bed_x_mm=120.0, bed_y_mm=60.0)
    res = export_all(mesh, labels, origin, pitch, ups, tmp_path, connectors="pins", profile=prof)
    with zipfile.ZipFile(tmp_path / res.plates[0]) as zf:
        assert "3D/3dmodel.model" in zf.namelist()
    boxes = []
    for plate in res.plates:
        got = trimesh.load(tmp_path / plate, force="scene")
        for geom_name in got.graph.nodes_geometry:
            t, g = got.graph[geom_name]
            m = got.geometry[g].copy()
            m.apply_transform(t)
            lo, hi = m.bounds
            assert lo[0] >= -1e-6 and lo[1] >= -1e-6 and hi[0] <= 120 + 1e-6 and hi[1] <= 60 + 1e-6
            assert lo[2] == pytest.approx(0.0, abs=1e-6)
            boxes.append((plate, lo[:2], hi[:2]))
    assert len(boxes) == len(res.parts) + len(res.pins)
    for i in range(len(boxes)):
        for j in range(i + 1, len(boxes)):
            if boxes[i][0] != boxes[j][0]:
                continue
            (_, lo1, hi1), (_, lo2, hi2) = boxes[i], boxes[j]
            assert (hi1 <= lo2 + 1e-6).any() or (hi2 <= lo1 + 1e-6).any()


# ---------------------------------------------------------------- building blocks

def test_points_inside_matches_analytic_sphere():
    sphere = trimesh.creation.icosphere(subdivisions=4, radius=10.0)
    rng = np.random.default_rng(0)
    pts = rng.uniform(-11, 11, size=(20000, 3))
    r = np.linalg.norm(pts, axis=1)
    got = points_inside(sphere.vertices, sphere.faces, pts)
    clear = (r < 9.8) | (r > 10.01)  # the tessellation lies between r = 9.81 and 10
    assert np.array_equal(got[clear], r[clear] < 9.8)


def test_points_inside_lattice_on_grid_aligned_box():
    box = trimesh.creation.box((10.0, 10.0, 10.0))
    ax = np.arange(-4.5, 5.0, 1.0)
    pts = np.stack(np.meshgrid(ax, ax, ax, indexing="ij"), -1).reshape(-1, 3)
    assert points_inside(box.vertices, box.faces, pts).all()
    assert not points_inside(box.vertices, box.faces, pts + [10.0, 0, 0]).any()


def test_interface_patch_plane_of_a_staircase():
    mesh, labels, origin, pitch, _ = tbeam()
    patches = interface_patches(labels, origin, pitch)
    big = patches[0]
    n = np.array([1.0, 0.0, 0.5]) / np.linalg.norm([1.0, 0.0, 0.5])
    assert (big.a, big.b) == (0, 1)
    assert big.normal @ n > np.cos(np.radians(1.0))


def test_rotation_to_z():
    for up in ([0, 0, 1], [0, 0, -1], [1, 2, 3], [0.1, -0.3, -0.9]):
        u = np.asarray(up, float) / np.linalg.norm(up)
        r = rotation_to_z(u)
        assert np.allclose(r @ u, [0, 0, 1]) and np.linalg.det(r) == pytest.approx(1.0)


def test_pack_spills_to_second_plate():
    slots = pack(np.array([[100.0, 80.0]] * 5), bed_x_mm=250.0, bed_y_mm=210.0, gap_mm=5.0)
    assert max(s.plate for s in slots) == 1  # 4 fit on one bed (2 x 2), the fifth on a second
    assert all(s.fits for s in slots)
    big = pack(np.array([[300.0, 50.0]]), bed_x_mm=250.0, bed_y_mm=210.0)
    assert not big[0].fits


def test_plate_3mf_round_trip():
    box = trimesh.creation.box((10, 20, 30))
    t = np.eye(4)
    t[:3, 3] = (50, 60, 15)
    data = plate_3mf_bytes([PlateObject("box", box.vertices, box.faces, t)])
    import io

    scene = trimesh.load(io.BytesIO(data), file_type="3mf", force="scene")
    m = scene.to_geometry() if hasattr(scene, "to_geometry") else scene.dump(concatenate=True)
    assert m.volume == pytest.approx(6000.0)
    assert np.allclose(m.bounds, [[45, 50, 0], [55, 70, 30]])


# ---------------------------------------------------------------- errors

def test_open_mesh_raises_export_error(tmp_path):
    mesh, labels, origin, pitch, ups = mushroom()
    broken = mesh.copy()
    broken.update_faces(np.arange(len(broken.faces)) > 5)
    with pytest.raises(ExportError, match="not a closed manifold"):
        export_parts(broken, labels, origin, pitch, ups, tmp_path)
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("bad", [
    dict(pitch=0.0), dict(ups=np.zeros((2, 3))), dict(ups=np.ones((1, 3))), dict(connectors="glue"),
    dict(origin=np.zeros(2)),
])
def test_bad_arguments_raise_value_error(bad, tmp_path):
    mesh, labels, origin, pitch, ups = mushroom()
    kw = dict(origin=origin, pitch=pitch, ups=ups)
    kw.update({k: v for k, v in bad.items() if k in kw})
    conn = bad.get("connectors", "none")
    with pytest.raises(ValueError):
        export_parts(mesh, labels, kw["origin"], kw["pitch"], kw["ups"], tmp_path, connectors=conn)


# ---------------------------------------------------------------- a real slicer

@pytest.mark.slicer
@pytest.mark.skipif(PRUSA is None, reason="prusa-slicer not on PATH")
def test_prusaslicer_slices_plate_and_parts_need_no_support(tmp_path):
    mesh, labels, origin, pitch, ups = mushroom()
    res = export_all(mesh, labels, origin, pitch, ups, tmp_path, connectors="pins")
    assert len(res.plates) == 1 and res.pins
    out = tmp_path / "plate.gcode"
    # the whole plate (every part and pin, as written, at our layout) slices with auto supports
    # enabled and gets none
    run = subprocess.run([PRUSA, "--export-gcode", str(tmp_path / "plate.3mf"), "--dont-arrange",
                          "--bed-shape", "0x0,250x0,250x210,0x210", "--support-material", "--support-material-auto",
                          "-o", str(out)], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr[-2000:]
    gcode = out.read_text()
    assert ";TYPE:External perimeter" in gcode
    assert ";TYPE:Support material" not in gcode


def _box_with_a_micro_edge(gap_mm: float) -> trimesh.Trimesh:
    """A watertight 10 mm box at x, y ~ 100 mm whose first edge is split by a vertex ``gap_mm`` from its end:
    closed in double precision; in an STL's float32 (a spacing of ~8 µm at 100 mm) the two coincide."""
    box = trimesh.creation.box(extents=[10.0, 10.0, 10.0])
    box.apply_translation([100.0, 100.0, 5.0])
    v, f = box.vertices.copy(), box.faces.copy()
    a, b = f[0][0], f[0][1]
    p = v[a] + gap_mm * (v[b] - v[a]) / np.linalg.norm(v[b] - v[a])
    v = np.vstack([v, p])
    k = len(v) - 1
    out = []
    for tri in f:
        tri = list(tri)
        if a in tri and b in tri:  # split the triangle across the edge (a, b) at p
            i, j = tri.index(a), tri.index(b)
            t1, t2 = tri.copy(), tri.copy()
            t1[j], t2[i] = k, k
            out += [t1, t2]
        else:
            out.append(tri)
    return trimesh.Trimesh(v, np.array(out), process=False)


def test_a_part_that_single_precision_would_open_is_written_closed():
    from slicerplug.parts.export import _as_written

    pm = _box_with_a_micro_edge(1e-7)
    assert pm.is_watertight
    read = trimesh.Trimesh(pm.vertices.astype(np.float32).astype(np.float64), pm.faces, process=True)
    assert not read.is_watertight  # what an STL reader would get
    out, still_open = _as_written(pm, what="part 1")
    assert not still_open
    read = trimesh.Trimesh(out.vertices.astype(np.float32).astype(np.float64), out.faces, process=True)
    assert read.is_watertight and out.volume == pytest.approx(1000.0, abs=1e-3)
    ok = trimesh.creation.box(extents=[10.0, 10.0, 10.0])
    assert _as_written(ok, what="part 2")[0] is ok  # a part that is closed in single precision stays as it is


def test_bodies_touching_at_an_edge_are_reported_not_simplified():
    from slicerplug.parts.export import _as_written

    a = trimesh.creation.box(extents=[10.0, 10.0, 10.0])
    b = a.copy()
    b.apply_translation([10.0, 10.0, 0.0])  # shares the vertical edge x = y = 5 with a
    pm = trimesh.util.concatenate([a, b])  # two closed shells, their shared vertices kept apart
    assert pm.is_watertight
    out, still_open = _as_written(pm, what="part 1")
    assert still_open and out is pm


def test_the_ranking_costs_the_cut_parts_without_closing_them(monkeypatch):
    """The ranking only costs an alternative's parts (nothing is written), so it skips the float32 closing:
    the parts it costs are the cut's own, and the closing runs only where a part is written."""
    import slicerplug.parts.export as export_mod
    from costmodel import load_profile
    from slicerplug.result.ranking import _cut_and_cost

    mesh, labels, origin, pitch, ups = mushroom()
    written = export_all(mesh, labels, origin, pitch, ups, None, connectors="none", plate=False)

    def refuse(pm, *, what):
        raise AssertionError(f"{what} closed for the ranking")

    monkeypatch.setattr(export_mod, "_as_written", refuse)
    raw = export_all(mesh, labels, origin, pitch, ups, None, connectors="none", plate=False, as_written=False)
    assert [len(p.mesh.faces) for p in raw.parts] == [len(p.mesh.faces) for p in written.parts]
    prof = load_profile("prusa-mk4-pla")
    costs, flipped = _cut_and_cost(mesh.vertices, mesh.faces, labels, origin, pitch, ups, False, prof)
    assert len(costs) == len(written.parts) and flipped == []
    with pytest.raises(AssertionError, match="closed for the ranking"):
        export_all(mesh, labels, origin, pitch, ups, None, connectors="none", plate=False)
