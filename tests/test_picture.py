"""The decomposition picture (``slicerplug.report.picture``): what decompose writes and the report shows.

Fixture: a mushroom (a cap on a stem, trimesh primitives joined by manifold3d) cut in two at the
cap's underside by ``trimesh.intersections.slice_mesh_plane``; the stem is printed upside down on
its cut face, the cap on its cut face. Pictures are decoded with PIL and checked by their pixels.
"""
from __future__ import annotations

import io

import numpy as np
import pytest
import trimesh

from slicerplug.report.picture import (PALETTE, PicturePart, cluster_decimate, decomposition_picture,
                                       part_thumbnail, parts_from_labels, parts_from_print_frame,
                                       polygon_picture, voxel_surface)

CUT_Z = 20.0


def _mushroom() -> trimesh.Trimesh:
    stem = trimesh.creation.cylinder(radius=4.0, height=CUT_Z + 2.0, sections=48)
    stem.apply_translation([0, 0, (CUT_Z + 2.0) / 2])
    cap = trimesh.creation.icosphere(subdivisions=4, radius=16.0)
    cap.apply_scale([1.0, 1.0, 0.6])
    cap = trimesh.intersections.slice_mesh_plane(cap, [0, 0, 1], [0, 0, 0], cap=True)
    cap.apply_translation([0, 0, CUT_Z])
    return trimesh.boolean.union([stem, cap], engine="manifold")


def _cut(mesh: trimesh.Trimesh) -> list[PicturePart]:
    """[stem, cap] in the input frame with their print frames (base on z = 0)."""
    stem = trimesh.intersections.slice_mesh_plane(mesh, [0, 0, -1], [0, 0, CUT_Z], cap=True)
    cap = trimesh.intersections.slice_mesh_plane(mesh, [0, 0, 1], [0, 0, CUT_Z], cap=True)
    flip = np.diag([1.0, -1.0, -1.0, 1.0])  # half turn about x: the stem stands on its cut face
    flip[2, 3] = CUT_Z
    lift = np.eye(4)
    lift[2, 3] = -CUT_Z
    return [PicturePart(stem.vertices, stem.faces, PALETTE[0], flip),
            PicturePart(cap.vertices, cap.faces, PALETTE[1], lift)]


@pytest.fixture(scope="module")
def parts() -> list[PicturePart]:
    return _cut(_mushroom())


@pytest.fixture(scope="module")
def picture(parts) -> np.ndarray:
    return _rgb(decomposition_picture(parts, title="mushroom: 2 part(s), estimated saving 44.0%"))


def _rgb(png: bytes) -> np.ndarray:
    from PIL import Image

    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=np.float64) / 255.0


def _mask(img: np.ndarray, color: str) -> np.ndarray:
    """(h, w) bool: pixels that are ``color`` under some shading (same chromaticity, not near black)."""
    import matplotlib.colors as mcolors

    c = np.array(mcolors.to_rgb(color))
    norm = np.linalg.norm(img, axis=2, keepdims=True)
    chroma = np.divide(img, norm, out=np.zeros_like(img), where=norm > 0)
    return (np.linalg.norm(chroma - c / np.linalg.norm(c), axis=2) < 0.03) & (norm[..., 0] > 0.3 * np.linalg.norm(c))


def test_picture_is_not_blank_and_shows_every_part_colour(picture, parts):
    distinct = len(np.unique((picture * 255).astype(np.uint8).reshape(-1, 3), axis=0))
    assert distinct > 300, f"only {distinct} colours: shading missing or picture blank"
    for p in parts:
        assert _mask(picture, p.color).sum() > 2000, f"part colour {p.color} barely present"
    assert _mask(picture, PALETTE[2]).sum() < 50, "a colour no part has"


def test_both_panels_show_both_parts_and_differ(picture, parts):
    h, w, _ = picture.shape
    left, right = picture[:, : w // 2], picture[:, w - w // 2:]
    for half, name in ((left, "exploded view"), (right, "plate")):
        for p in parts:
            assert _mask(half, p.color).sum() > 500, f"{name}: part colour {p.color} missing"
    assert np.abs(left - right).mean() > 0.03, "the two panels look the same"
    # the plate panel draws a bed under the parts; the exploded view has none
    bed = (np.abs(picture - np.array([0.86, 0.87, 0.88])).max(axis=2) < 0.015)
    assert bed[:, w // 2:].sum() > 20 * bed[:, : w // 2].sum() + 1000


def test_exploded_view_shows_the_cut_as_a_gap(picture, parts):
    """In panel 1 the stem (below) and the cap (above) are pulled apart: background rows between them."""
    h, w, _ = picture.shape
    left = picture[:, : w // 2]
    stem_rows = np.nonzero(_mask(left, parts[0].color).any(axis=1))[0]
    cap_rows = np.nonzero(_mask(left, parts[1].color).any(axis=1))[0]
    assert cap_rows.max() < stem_rows.min(), "cap and stem overlap in the exploded view: no gap at the cut"
    together = _rgb(decomposition_picture(parts, title="x", explode=0.0))[:, : w // 2]
    stem_rows = np.nonzero(_mask(together, parts[0].color).any(axis=1))[0]
    cap_rows = np.nonzero(_mask(together, parts[1].color).any(axis=1))[0]
    assert cap_rows.max() >= stem_rows.min(), "without explode the parts touch"


def test_plate_panel_lays_each_part_base_down(parts):
    """Panel 2 follows ``to_print_frame`` (the stem laid on its side instead: panel 2 changes), panel 1 not."""
    side = np.array([[1.0, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 4.0], [0, 0, 0, 1]])  # quarter turn about x
    lying = [PicturePart(parts[0].vertices, parts[0].faces, parts[0].color, side), parts[1]]
    a = _rgb(decomposition_picture(parts, title="x"))
    b = _rgb(decomposition_picture(lying, title="x"))
    w = a.shape[1]
    assert np.abs(a[:, : w // 2] - b[:, : w // 2]).mean() < 0.002
    assert np.abs(a[:, w // 2:] - b[:, w // 2:]).mean() > 0.005


def test_parts_from_print_frame_round_trips(parts):
    printed = [(p.vertices @ p.to_print_frame[:3, :3].T + p.to_print_frame[:3, 3], p.faces) for p in parts]
    assert min(v[:, 2].min() for v, _ in printed) == pytest.approx(0.0, abs=1e-9)
    back = parts_from_print_frame(printed, [p.to_print_frame for p in parts])
    for a, b in zip(parts, back):
        np.testing.assert_allclose(b.vertices, a.vertices, atol=1e-9)
    assert [b.color for b in back] == PALETTE[:2]


def test_large_mesh_is_decimated_and_drawn():
    """Decimation keeps the shape; a large two-part mesh is drawn (its render time is measured in
    benchmarks/picture_gallery.py, not here: timed unit tests are noise on a shared machine)."""
    sphere = trimesh.creation.icosphere(subdivisions=7, radius=10.0)  # 327,680 faces
    v, f = cluster_decimate(sphere.vertices, sphere.faces, max_faces=20000)
    assert 5000 < len(f) <= 20000
    small = trimesh.Trimesh(v, f, process=False)
    assert abs(small.volume / sphere.volume - 1) < 0.02, "decimation changed the shape"
    big = trimesh.creation.icosphere(subdivisions=6, radius=10.0)  # 81,920 faces, two halves
    halves = [trimesh.intersections.slice_mesh_plane(big, [0, 0, s], [0, 0, 0], cap=True) for s in (1, -1)]
    pieces = [PicturePart(h.vertices, h.faces, PALETTE[i], np.eye(4)) for i, h in enumerate(halves)]
    img = _rgb(decomposition_picture(pieces, title="two hemispheres"))
    assert _mask(img, PALETTE[0]).sum() > 1000 and _mask(img, PALETTE[1]).sum() > 1000


def test_voxel_parts_are_closed_boxes_with_their_volume():
    occ = np.zeros((4, 5, 6), dtype=bool)
    occ[1:3, 1:4, 1:5] = True
    v, f = voxel_surface(occ)
    m = trimesh.Trimesh(v, f, process=True)
    assert m.is_watertight and m.volume == pytest.approx(occ.sum())
    labels = np.where(occ, 0, -1)
    labels[1:3, 1:4, 3:5] = 1
    pieces = parts_from_labels(labels, np.zeros(3), 2.0, np.array([[0, 0, 1.0], [0, 0, -1.0]]))
    assert len(pieces) == 2
    for p in pieces:
        z = p.vertices @ p.to_print_frame[:3, :3].T + p.to_print_frame[:3, 3]
        assert z[:, 2].min() == pytest.approx(0.0)
        assert trimesh.Trimesh(p.vertices, p.faces).volume == pytest.approx(2 * 3 * 2 * 8.0)
    img = _rgb(decomposition_picture(pieces, title="voxels"))
    assert _mask(img, PALETTE[0]).sum() > 500 and _mask(img, PALETTE[1]).sum() > 500


def test_thumbnail_draws_the_part_on_its_bed(parts):
    p = parts[1]
    v = p.vertices @ p.to_print_frame[:3, :3].T + p.to_print_frame[:3, 3]
    img = _rgb(part_thumbnail(v, p.faces, color=p.color, size_px=180))
    assert img.shape[:2] == (180, 180)
    assert _mask(img, p.color).sum() > 1500
    bed = (np.abs(img - np.array([0.86, 0.87, 0.88])).max(axis=2) < 0.015)
    assert bed.sum() > 300


def test_polygon_picture_shows_each_part_and_its_base():
    import shapely

    polys = [shapely.box(0, 0, 10, 4), shapely.box(3, 4, 7, 12)]
    img = _rgb(polygon_picture(polys, [(0.0, 1.0), (0.0, 1.0)], title="two boxes"))
    for i in range(2):
        assert _mask(img, PALETTE[i]).sum() > 2000
    black = (img.max(axis=2) < 0.15)
    rows = np.nonzero(black.sum(axis=1) > 0.25 * img.shape[1])[0]  # the long thick base of the bottom box
    assert len(rows) >= 3, "no thick base line drawn"


def test_bad_input_is_refused(parts):
    with pytest.raises(ValueError, match="at least one part"):
        decomposition_picture([], title="x")
    bad = PicturePart(parts[0].vertices, parts[0].faces, PALETTE[0], np.eye(3))
    with pytest.raises(ValueError, match="to_print_frame"):
        decomposition_picture([bad], title="x")
    with pytest.raises(ValueError, match="faces index"):
        decomposition_picture([PicturePart(np.zeros((3, 3)), np.array([[0, 1, 5]]), PALETTE[0], np.eye(4))])
    with pytest.raises(ValueError, match="up-vectors"):
        polygon_picture([], [(0, 1)])


@pytest.mark.slow
def test_decompose_titles_the_picture_with_the_summarys_saving(tmp_path, monkeypatch):
    """decomposition.png is drawn after the cost-model ranking: its title quotes summary.json's
    ``estimated_saving`` (an older title quoted the eq. 5 deficit saving) and it shows the
    exported part files."""
    import json

    from slicerplug.app import Options, decompose_model
    from slicerplug.decompose.pipeline import Params
    from slicerplug.report import picture

    seen = []
    real = picture.decomposition_picture

    def spy(parts, *, title="", **kw):
        seen.append((title, len(parts)))
        return real(parts, title=title, **kw)

    monkeypatch.setattr(picture, "decomposition_picture", spy)
    model = tmp_path / "mushroom.stl"
    _mushroom().export(model)
    params = Params(samples=1000, directions=16, max_parts=3, time_limit_s=1.0, planar_cuts=2)
    doc = decompose_model(model, tmp_path / "out", Options(params=params, connectors="none", rank="saving_per_part",
                                                           strict_pyramidal=True)).to_summary()
    on_disk = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert on_disk["estimated_saving"] == doc["estimated_saving"]
    assert "deficit_saving" in on_disk  # ranked: estimated_saving is the cost model's
    assert len(seen) == 1
    title, n = seen[0]
    assert f"estimated saving {on_disk['estimated_saving']:.1%}" in title
    assert n == sum(1 for p in on_disk["parts"] if p.get("file"))
    img = _rgb((tmp_path / "out" / "decomposition.png").read_bytes())
    assert _mask(img, PALETTE[0]).sum() > 500
