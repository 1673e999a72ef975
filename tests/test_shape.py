"""Input loading (slicerplug.input.shape): formats, repairs and every failure mode, on generated fixtures."""
from __future__ import annotations

import json

import numpy as np
import pytest
import shapely
import trimesh
from PIL import Image

from slicerplug.errors import InputError
from slicerplug.input.shape import SUPPORTED_SUFFIXES, Shape, load_shape, shape_from_mesh, shape_from_polygon
from slicerplug.testing.synthetic import cube_mesh, mushroom_mesh

# ----------------------------------------------------------------------------- helpers


def _write_obj(path, vertices, faces):
    lines = [f"v {x} {y} {z}" for x, y, z in vertices] + [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces]
    path.write_text("\n".join(lines) + "\n")
    return path


def _problem(excinfo):
    return excinfo.value.problem


# ----------------------------------------------------------------------------- 3D formats


@pytest.mark.parametrize("suffix", [".stl", ".obj", ".off", ".ply", ".3mf"])
def test_mesh_formats_round_trip(tmp_path, suffix):
    mesh = mushroom_mesh()
    path = tmp_path / f"mushroom{suffix}"
    mesh.export(path)
    shape = load_shape(path)
    assert isinstance(shape, Shape)
    assert shape.dimension == 3 and shape.polygon is None and shape.bodies == 1
    assert shape.mesh.is_watertight and shape.mesh.is_winding_consistent
    assert shape.size == pytest.approx(mesh.volume, rel=1e-5)
    assert shape.bounds.shape == (2, 3)
    np.testing.assert_allclose(shape.bounds, mesh.bounds, atol=1e-4)
    assert shape.path == str(path)


def test_3mf_scene_objects_are_combined(tmp_path):
    scene = trimesh.Scene()
    scene.add_geometry(cube_mesh(10.0), node_name="a")
    scene.add_geometry(cube_mesh(10.0), node_name="b", transform=trimesh.transformations.translation_matrix((30, 0, 0)))
    path = tmp_path / "plate.3mf"
    scene.export(path)
    shape = load_shape(path)
    assert shape.bodies == 2 and shape.size == pytest.approx(2000.0)
    assert shape.bounds[1, 0] == pytest.approx(40.0)  # the placement transform was applied


def test_cube_volume_is_exact(tmp_path):
    path = tmp_path / "cube.stl"
    cube_mesh(20.0).export(path)
    shape = load_shape(path)
    assert shape.size == pytest.approx(8000.0, rel=1e-9)
    assert shape.notes == []
    np.testing.assert_allclose(shape.bounds, [[0, 0, 0], [20, 20, 20]])


def test_unmerged_triangle_soup_is_merged():
    cube = cube_mesh(10.0)
    soup = trimesh.Trimesh(cube.triangles.reshape(-1, 3), np.arange(36).reshape(-1, 3), process=False)
    shape = shape_from_mesh(soup)
    assert shape.size == pytest.approx(1000.0)
    assert len(shape.mesh.vertices) == 8


def test_inverted_normals_are_flipped_or_refused():
    cube = cube_mesh(10.0)
    inverted = trimesh.Trimesh(cube.vertices, cube.faces[:, ::-1], process=False)
    shape = shape_from_mesh(inverted)
    assert shape.size == pytest.approx(1000.0)
    assert any("flipped" in n for n in shape.notes)
    with pytest.raises(InputError, match="inwards"):
        shape_from_mesh(inverted, repair=False)


def test_inconsistent_winding_is_fixed():
    sphere = trimesh.creation.icosphere(subdivisions=3)
    faces = sphere.faces.copy()
    faces[::7] = faces[::7, ::-1]
    shape = shape_from_mesh(trimesh.Trimesh(sphere.vertices, faces, process=False))
    assert shape.mesh.is_winding_consistent
    assert shape.size == pytest.approx(sphere.volume, rel=1e-9)


def test_small_hole_is_filled():
    sphere = trimesh.creation.icosphere(subdivisions=3)
    around = (sphere.faces == 0).any(axis=1)  # the 5 triangles around vertex 0: one pentagonal hole
    holed = trimesh.Trimesh(sphere.vertices, sphere.faces[~around], process=False)
    assert not holed.is_watertight
    shape = shape_from_mesh(holed)
    assert shape.mesh.is_watertight
    assert shape.size == pytest.approx(sphere.volume, rel=0.01)
    assert any("filled" in n and "hole" in n for n in shape.notes)
    with pytest.raises(InputError, match="not a closed volume.*repair is off"):
        shape_from_mesh(holed, repair=False)


def test_holes_touching_at_a_vertex_are_filled_separately():
    sphere = trimesh.creation.icosphere(subdivisions=3)
    around = np.flatnonzero((sphere.faces == 0).any(axis=1))
    # two of the triangles around vertex 0 that share only that vertex: two holes pinched together
    pair = next((a, b) for a in around for b in around
                if a < b and len(set(sphere.faces[a]) & set(sphere.faces[b])) == 1)
    holed = trimesh.Trimesh(sphere.vertices, np.delete(sphere.faces, pair, axis=0), process=False)
    shape = shape_from_mesh(holed)
    assert shape.mesh.is_watertight
    assert "filled 2 small holes" in shape.notes
    assert shape.size == pytest.approx(sphere.volume, rel=0.01)


def test_open_surface_that_cannot_be_repaired(tmp_path):
    # a hemispherical shell: its one boundary loop (the equator) is far too large to be a "small hole"
    sphere = trimesh.creation.icosphere(subdivisions=3)
    keep = sphere.triangles_center[:, 2] > 0.05
    shell = trimesh.Trimesh(sphere.vertices, sphere.faces[keep])
    shell.remove_unreferenced_vertices()
    path = tmp_path / "shell.stl"
    shell.export(path)
    with pytest.raises(InputError) as excinfo:
        load_shape(path)
    assert str(excinfo.value).startswith(str(path) + ": ")
    assert "open surface" in _problem(excinfo) and "could not be repaired" in _problem(excinfo)


def test_disjoint_bodies_are_kept_together(tmp_path):
    mesh = trimesh.util.concatenate([cube_mesh(10.0), cube_mesh(10.0, center=(40, 0, 0))])
    path = tmp_path / "two.stl"
    mesh.export(path)
    shape = load_shape(path)
    assert shape.bodies == 2
    assert shape.size == pytest.approx(2000.0)
    assert any("2 disjoint bodies" in n for n in shape.notes)


def test_a_shell_enclosing_no_volume_is_dropped(tmp_path):
    # a closed, consistently wound tetrahedron squashed flat (zero volume) beside a cube: nothing to print
    flat = trimesh.Trimesh([[30, 0, 0], [31, 0, 0], [30, 1, 0], [30.5, 0.5, 0]],
                           [[0, 2, 1], [0, 1, 3], [1, 2, 3], [2, 0, 3]], process=False)
    path = tmp_path / "sliver.stl"
    trimesh.util.concatenate([cube_mesh(10.0), flat]).export(path)
    shape = load_shape(path)
    assert shape.bodies == 1
    assert shape.size == pytest.approx(1000.0)
    assert len(shape.mesh.faces) == 12
    assert any("1 shell enclosing no volume" in n for n in shape.notes)


def test_hollow_body_keeps_its_cavity():
    outer = trimesh.creation.icosphere(subdivisions=3)
    inner = trimesh.creation.icosphere(subdivisions=3)
    inner.vertices *= 0.5
    inner.invert()  # a void: inward-facing shell inside the outer one
    shape = shape_from_mesh(trimesh.util.concatenate([outer, inner]))
    assert shape.bodies == 1
    assert shape.size == pytest.approx(outer.volume * (1 - 0.125), rel=1e-9)


def test_overlapping_bodies_are_united():
    mesh = trimesh.util.concatenate([cube_mesh(10.0), cube_mesh(10.0, center=(10, 5, 5))])  # half overlap
    shape = shape_from_mesh(mesh)
    assert shape.bodies == 1
    assert shape.size == pytest.approx(1500.0, rel=1e-6)
    assert shape.mesh.is_watertight


@pytest.mark.parametrize("bad", ["nan", "inf"])
def test_nan_or_inf_coordinates(tmp_path, bad):
    cube = cube_mesh(1.0)
    verts = cube.vertices.astype(object)
    verts[3, 1] = bad
    path = _write_obj(tmp_path / "bad.obj", verts, cube.faces)
    with pytest.raises(InputError) as excinfo:
        load_shape(path)
    assert "NaN or infinite" in _problem(excinfo)


def test_zero_volume_mesh():
    # a closed tetrahedron whose four corners are coplanar (plane x + y + z = 1): encloses nothing
    verts = np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1], [1 / 3, 1 / 3, 1 / 3 + 1e-15]], dtype=float)
    verts[3] = [0.5, 0.25, 0.25]
    faces = np.array([[0, 1, 2], [0, 3, 1], [1, 3, 2], [2, 3, 0]])
    with pytest.raises(InputError, match="zero volume"):
        shape_from_mesh(trimesh.Trimesh(verts, faces, process=False))


def test_mesh_without_triangles(tmp_path):
    path = tmp_path / "points.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\n")
    with pytest.raises(InputError, match="no triangles"):
        load_shape(path)


def test_garbage_mesh_file(tmp_path):
    path = tmp_path / "junk.ply"
    path.write_bytes(b"this is not a ply file at all\n" * 3)
    with pytest.raises(InputError) as excinfo:
        load_shape(path)
    assert str(excinfo.value).startswith(str(path))


def test_planar_obj_is_read_as_polygon(tmp_path):
    # a 2 x 1 rectangle with a 0.5 x 0.5 square hole, triangulated, at z = 0
    outer = shapely.box(0, 0, 2, 1).difference(shapely.box(0.25, 0.25, 0.75, 0.75))
    tris = shapely.get_parts(shapely.delaunay_triangles(outer))
    tris = [t for t in tris if outer.contains(t.representative_point())]
    verts, faces = [], []
    for t in tris:
        xy = np.asarray(t.exterior.coords)[:3]
        faces.append([len(verts), len(verts) + 1, len(verts) + 2])
        verts.extend([(x, y, 0.0) for x, y in xy])
    path = _write_obj(tmp_path / "planar.obj", verts, faces)
    shape = load_shape(path)
    assert shape.dimension == 2 and shape.mesh is None
    assert shape.size == pytest.approx(2.0 - 0.25)
    assert len(shape.polygon.geoms[0].interiors) == 1
    assert any("planar mesh" in n for n in shape.notes)


# ----------------------------------------------------------------------------- file-level failures


def test_missing_file(tmp_path):
    path = tmp_path / "nope.stl"
    with pytest.raises(InputError) as excinfo:
        load_shape(path)
    assert str(excinfo.value) == f"{path}: file not found"


def test_directory(tmp_path):
    with pytest.raises(InputError, match="directory"):
        load_shape(tmp_path)


@pytest.mark.parametrize("suffix", [".stl", ".png", ".geojson", ".svg", ".wkt"])
def test_empty_file(tmp_path, suffix):
    path = tmp_path / f"empty{suffix}"
    path.write_bytes(b"")
    with pytest.raises(InputError) as excinfo:
        load_shape(path)
    assert str(excinfo.value) == f"{path}: the file is empty"


def test_unknown_extension_lists_supported(tmp_path):
    path = tmp_path / "model.step"
    path.write_text("ISO-10303-21;")
    with pytest.raises(InputError) as excinfo:
        load_shape(path)
    msg = _problem(excinfo)
    assert "unsupported file type '.step'" in msg
    for suffix in SUPPORTED_SUFFIXES:
        assert suffix in msg


# ----------------------------------------------------------------------------- 2D formats

_HOLED = shapely.Polygon([(0, 0), (10, 0), (10, 6), (0, 6)], [[(2, 2), (4, 2), (4, 4), (2, 4)]])


def test_geojson_bare_feature_and_collection(tmp_path):
    geom = shapely.geometry.mapping(_HOLED)
    variants = {
        "bare": geom,
        "feature": {"type": "Feature", "properties": {}, "geometry": geom},
        "collection": {"type": "FeatureCollection", "features": [
            {"type": "Feature", "properties": {}, "geometry": geom},
            {"type": "Feature", "properties": {}, "geometry": shapely.geometry.mapping(shapely.box(20, 0, 21, 1))}]},
    }
    for name, obj in variants.items():
        path = tmp_path / f"{name}.geojson"
        path.write_text(json.dumps(obj))
        shape = load_shape(path)
        assert shape.dimension == 2 and shape.mesh is None
        expected = 56.0 + (1.0 if name == "collection" else 0.0)
        assert shape.size == pytest.approx(expected)
        assert shape.bodies == (2 if name == "collection" else 1)
        assert len(shape.polygon.geoms[0].interiors) == 1
        np.testing.assert_allclose(shape.bounds, [[0, 0], [21 if name == "collection" else 10, 6]])
    assert any("2 disjoint bodies" in n for n in load_shape(tmp_path / "collection.geojson").notes)


def test_geojson_overlapping_features_are_united(tmp_path):
    features = [{"type": "Feature", "properties": {}, "geometry": shapely.geometry.mapping(shapely.box(0, 0, 2, 2))},
                {"type": "Feature", "properties": {}, "geometry": shapely.geometry.mapping(shapely.box(1, 1, 3, 3))}]
    path = tmp_path / "overlap.geojson"
    path.write_text(json.dumps({"type": "FeatureCollection", "features": features}))
    shape = load_shape(path)
    assert shape.bodies == 1 and shape.size == pytest.approx(7.0)


def test_geojson_without_polygons(tmp_path):
    path = tmp_path / "line.geojson"
    path.write_text(json.dumps({"type": "LineString", "coordinates": [[0, 0], [1, 1]]}))
    with pytest.raises(InputError, match="contains no polygons"):
        load_shape(path)


def test_geojson_nan(tmp_path):
    path = tmp_path / "nan.geojson"
    path.write_text('{"type": "Polygon", "coordinates": [[[0, 0], [1, 0], [NaN, 1], [0, 0]]]}')
    with pytest.raises(InputError, match="NaN or infinite"):
        load_shape(path)


def test_geojson_not_json(tmp_path):
    path = tmp_path / "bad.geojson"
    path.write_text("{not json")
    with pytest.raises(InputError, match="cannot be read as GEOJSON"):
        load_shape(path)


def test_wkt_with_hole(tmp_path):
    path = tmp_path / "s.wkt"
    path.write_text(_HOLED.wkt)
    shape = load_shape(path)
    assert shape.size == pytest.approx(56.0)


def test_wkt_self_intersection_repaired_or_refused(tmp_path):
    path = tmp_path / "bowtie.wkt"
    path.write_text("POLYGON ((0 0, 2 2, 2 0, 0 2, 0 0))")
    shape = load_shape(path)
    assert shape.size == pytest.approx(2.0)  # two triangles of area 1
    assert shape.bodies == 2
    assert any("repaired" in n for n in shape.notes)
    with pytest.raises(InputError, match="invalid polygon"):
        load_shape(path, repair=False)


def test_wkt_zero_area(tmp_path):
    path = tmp_path / "flat.wkt"
    path.write_text("POLYGON ((0 0, 1 1, 2 2, 0 0))")
    with pytest.raises(InputError, match="zero area"):
        load_shape(path)


def test_svg_paths_holes_transforms_and_units(tmp_path):
    svg = """<svg xmlns="http://www.w3.org/2000/svg" width="100mm" height="50mm" viewBox="0 0 200 100">
      <g transform="translate(10,0)">
        <path fill-rule="evenodd" d="M0 0 H100 V100 H0 Z M25 25 v50 h50 v-50 z"/>
      </g>
      <polygon points="150,10 190,10 190,50"/>
      <defs><rect x="0" y="0" width="500" height="500"/></defs>
    </svg>"""
    path = tmp_path / "d.svg"
    path.write_text(svg)
    shape = load_shape(path)
    # square frame (100^2 - 50^2) and a triangle (800), in a 0.5 mm/unit document
    assert shape.size == pytest.approx((7500 + 800) * 0.25)
    assert shape.bodies == 2
    frame = max(shape.polygon.geoms, key=lambda p: p.area)
    assert len(frame.interiors) == 1
    # y flipped: the triangle's right-angle corner (190, 50) is at the bottom, (150, 10) at the top
    tri = min(shape.polygon.geoms, key=lambda p: p.area)
    assert tri.bounds == pytest.approx((75, 25, 95, 45))
    assert any("converted to mm" in n for n in shape.notes)


def test_svg_nonzero_rule_and_curves(tmp_path):
    # same-direction inner square fills (nonzero); a circle from two arcs; a quadratic curve
    svg = """<svg xmlns="http://www.w3.org/2000/svg">
      <path d="M0 0 H10 V10 H0 Z M2 2 H8 V8 H2 Z"/>
      <path d="M20 5 a5 5 0 1 0 10 0 a5 5 0 1 0 -10 0 z"/>
      <path d="M40 0 L50 0 Q45 10 40 0 Z"/>
    </svg>"""
    path = tmp_path / "c.svg"
    path.write_text(svg)
    shape = load_shape(path)
    areas = sorted(p.area for p in shape.polygon.geoms)
    assert areas[2] == pytest.approx(100.0)
    assert areas[1] == pytest.approx(np.pi * 25, rel=0.01)
    assert areas[0] == pytest.approx(10 * 5 * 2 / 3, rel=0.01)  # parabola segment: 2/3 of w * h/2


def test_svg_without_shapes_and_malformed(tmp_path):
    empty = tmp_path / "none.svg"
    empty.write_text('<svg xmlns="http://www.w3.org/2000/svg"><text>hi</text></svg>')
    with pytest.raises(InputError, match="no polygons"):
        load_shape(empty)
    broken = tmp_path / "broken.svg"
    broken.write_text("<svg><path d='M0 0 L1")
    with pytest.raises(InputError, match="cannot be read as SVG"):
        load_shape(broken)


def _ring_image(h=120, w=160, *, dark_on_light=True):
    yy, xx = np.mgrid[:h, :w]
    mask = ((xx - 60) ** 2 + (yy - 40) ** 2 < 30**2) & ((xx - 60) ** 2 + (yy - 40) ** 2 >= 12**2)
    mask |= (np.abs(xx - 130) < 10) & (np.abs(yy - 95) < 15)  # a block low in the image
    img = np.where(mask, 0, 255) if dark_on_light else np.where(mask, 255, 0)
    return img.astype(np.uint8), mask


@pytest.mark.parametrize("suffix,dark", [(".png", True), (".gif", False), (".pgm", True)])
def test_silhouette_images(tmp_path, suffix, dark):
    img, mask = _ring_image(dark_on_light=dark)
    path = tmp_path / f"sil{suffix}"
    Image.fromarray(img).save(path)
    shape = load_shape(path)
    assert shape.dimension == 2 and shape.bodies == 2
    assert shape.size == pytest.approx(mask.sum(), rel=0.02)
    ring = max(shape.polygon.geoms, key=lambda p: p.area)
    assert len(ring.interiors) == 1
    # y axis flipped: the ring (rows ~10-70) is above the block (rows ~80-110); pixel units
    block = min(shape.polygon.geoms, key=lambda p: p.area)
    assert ring.centroid.y == pytest.approx(120 - 40 - 0.5, abs=1.0)
    assert block.centroid.y == pytest.approx(120 - 95 - 0.5, abs=1.0)
    assert ring.centroid.x == pytest.approx(60.5, abs=1.0)
    expect = "dark pixels" if dark else "light pixels"
    assert any(expect in n for n in shape.notes)


def test_silhouette_grey_levels_threshold_at_128(tmp_path):
    img = np.full((50, 50), 200, np.uint8)
    img[10:30, 10:20] = 127   # just dark: foreground
    img[10:30, 30:40] = 128   # just light: background
    path = tmp_path / "grey.png"
    Image.fromarray(img).save(path)
    shape = load_shape(path)
    assert shape.bodies == 1
    assert shape.size == pytest.approx(200, rel=0.03)


def test_16_bit_pgm(tmp_path):
    img = np.full((40, 40), 60000, np.uint16)
    img[10:20, 10:30] = 1000  # dark on light at 16 bits: threshold at mid-grey of the bit depth
    path = tmp_path / "deep.pgm"
    Image.fromarray(img).save(path)
    shape = load_shape(path)
    assert shape.size == pytest.approx(200, rel=0.01)


def test_single_colour_image(tmp_path):
    path = tmp_path / "blank.png"
    Image.fromarray(np.full((20, 20), 255, np.uint8)).save(path)
    with pytest.raises(InputError, match="single colour"):
        load_shape(path)


def test_corrupt_image(tmp_path):
    path = tmp_path / "bad.png"
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + b"\x00" * 20)
    with pytest.raises(InputError, match="cannot be read as PNG"):
        load_shape(path)


def test_shape_from_polygon():
    shape = shape_from_polygon(_HOLED)
    assert shape.path == "<memory>" and shape.size == pytest.approx(56.0)
    assert isinstance(shape.polygon, shapely.MultiPolygon)
    assert shape.polygon.geoms[0].exterior.is_ccw
    with pytest.raises(InputError, match="expected a shapely polygon"):
        shape_from_polygon([(0, 0), (1, 0), (0, 1)])
    with pytest.raises(InputError, match="zero area|no polygons"):
        shape_from_polygon(shapely.Polygon())


# ----------------------------------------------------------------------------- CLI exit code


def _decompose_available():
    from slicerplug.cli import build_parser

    try:
        parser = build_parser()
    except Exception:  # noqa: BLE001  # a command module under construction must not break this file
        return False
    sub = next((a for a in parser._actions if a.dest == "command"), None)
    return sub is not None and "decompose" in sub.choices


@pytest.mark.skipif(not _decompose_available(), reason="the decompose command is not available yet")
@pytest.mark.parametrize("case", ["missing", "empty", "unknown", "nan", "open"])
def test_cli_bad_input_exits_2(tmp_path, capsys, case):
    from slicerplug.cli import main

    if case == "missing":
        path = tmp_path / "missing.stl"
    elif case == "empty":
        path = tmp_path / "empty.stl"
        path.write_bytes(b"")
    elif case == "unknown":
        path = tmp_path / "model.xyz"
        path.write_text("1 2 3")
    elif case == "nan":
        cube = cube_mesh(1.0)
        verts = cube.vertices.astype(object)
        verts[0, 0] = "nan"
        path = _write_obj(tmp_path / "nan.obj", verts, cube.faces)
    else:
        sphere = trimesh.creation.icosphere(subdivisions=2)
        shell = trimesh.Trimesh(sphere.vertices, sphere.faces[sphere.triangles_center[:, 2] > 0.05])
        path = tmp_path / "open.stl"
        shell.export(path)
    out = tmp_path / "out"
    code = main(["decompose", str(path), "-o", str(out), "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and err[0].startswith(f"slicerplug: error: {path}: ")
    assert not (out / "summary.json").exists()
