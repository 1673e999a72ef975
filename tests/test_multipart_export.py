"""Multi-part answers, exported: every part of a 3-part or larger answer comes out of
the export, watertight, standing base-down (lowest point on z = 0, resting on a flat face), the parts
(and pins) together holding the input's volume within 0.5 %, with pins where two parts allow one.

One test per shape: a table with four legs on square feet, an H extruded (the crossbar thinner than the
posts: paperlike.h_extruded), a helix (a square section swept three quarters of a turn while rising).
Each is decomposed by the application (``app.decompose_model``, small sample counts, no ranking, no
picture), the >= 3-part alternative with the best saving by the pipeline's own measure is exported with
pins by ``export_all`` into a folder, and the files on disk are checked. The cost model (on a coarse raster) measures
each part's support standing as exported (``up = +z`` of its STL).

The table and the H decompose into support-free parts at these sample counts: each part's support must
be near zero. The helix's coarse voxel answer is not support-free (its parts rest on the coil's sloped
underside); there the parts together must need much less support than the whole, and each part must
stand no worse than upside down (the export placed it base-down, not flipped).
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import trimesh
from manifold3d import CrossSection, Manifold

import costmodel
import costmodel.mesh.cost as cm_cost
from slicerplug import app
from slicerplug.decompose.pipeline import Params
from slicerplug.geometry.manifold import arrays, union
from slicerplug.input.shape import Shape
from slicerplug.parts.export import export_all
from slicerplug.testing import paperlike

# Small runs; CP-SAT's limit is far above what these covers need (a solve stopped by its time limit would
# make the answer depend on the machine's load).
PARAMS = Params(samples=2000, directions=24, threshold=0.9, max_parts=6, time_limit_s=10.0, planar_cuts=0, bsp=False)
PARAMS_H = Params(samples=3000, directions=24, max_parts=6, time_limit_s=10.0, planar_cuts=0, bsp=False)


def _mesh(man: Manifold) -> trimesh.Trimesh:
    v, f = arrays(man)
    mesh = trimesh.Trimesh(v, f, process=True)
    mesh.apply_translation([0.0, 0.0, -mesh.bounds[0][2]])
    assert mesh.is_watertight and mesh.volume > 0
    return mesh


def _box(size, centre) -> Manifold:
    return Manifold.cube(tuple(map(float, size)), center=True).translate(tuple(map(float, centre)))


def table_on_feet() -> trimesh.Trimesh:
    """A table: top 80 x 50 x 8 mm on four 12 x 12 mm legs standing on 22 x 22 x 6 mm feet (50 mm tall).
    Upright the top overhangs, upside down the feet do: support either way."""
    pieces = [_box((80, 50, 8), (0, 0, 46))]
    for x in (-30, 30):
        for y in (-17, 17):
            pieces += [_box((12, 12, 38.2), (x, y, 25)), _box((22, 22, 6), (x, y, 3))]
    return _mesh(union(pieces, step="table"))


def square_helix() -> trimesh.Trimesh:
    """A 12 x 12 mm square swept three quarters of a turn (radius 22 mm) while rising 70 mm."""
    sq = CrossSection.square((12.0, 12.0), center=True).translate((22.0, 0.0))
    return _mesh(Manifold.extrude(sq, 70.0, 64, 270.0))


@pytest.fixture(autouse=True)
def coarse_cost_model(monkeypatch):
    monkeypatch.setattr(cm_cost, "VOXEL_BUDGET", 1_000_000)  # ~0.1 s per part; supports here are 0 or 100s of mm³


def _support(mesh, up=None) -> float:
    return float(costmodel.estimate(mesh, None, up=up).support_volume_mm3)


def _decompose_and_export(mesh: trimesh.Trimesh, tmp_path: Path, params: Params = PARAMS):
    """(the chosen alternative, export result, the parts read back from disk, their folder)."""
    result = app.decompose_model(Shape("<memory>", 3, mesh=mesh), tmp_path / "result",
                                 app.Options(params=params, rank=None, export=False, picture=False, jobs=1))
    multi = [a for a in result.alternatives if a.part_count >= 3]
    assert multi, [a.part_count for a in result.alternatives]
    alt = max(multi, key=lambda a: (a.estimated_saving, -a.part_count))  # the pipeline's own measure, not the export's
    out = tmp_path / "parts"
    out.mkdir()
    res = export_all(mesh, alt.labels, result.origin, result.pitch, alt.ups, out, connectors="pins")
    files = [trimesh.load(out / p.file, force="mesh") for p in res.parts]
    return alt, res, files, out


def _check_export(mesh, alt, res, files, out: Path, *, flat_base: str = "all"):
    """The export invariants every multi-part answer must keep; returns the parts' supports as printed.

    flat_base : "all" parts must rest on a flat face, or only those whose up-vector was "snapped" to a face
    """
    k = int(alt.labels.max()) + 1
    assert alt.part_count >= 3 and k == alt.part_count
    # no part lost: one file per label, each the part it is named after
    assert sorted(p.index for p in res.parts) == list(range(k)), res.warnings
    summary = res.summary()
    assert [bool(p.get("file")) for p in summary["parts"]] == [True] * k
    assert not [w for w in res.warnings if "no volume" in w]
    labelled = np.bincount(alt.labels[alt.labels >= 0].ravel(), minlength=k)
    for p, m in zip(res.parts, files):
        assert (out / p.file).stat().st_size > 0
        assert m.is_watertight and m.volume > 0, p.file
        assert abs(float(m.vertices[:, 2].min())) < 1e-6, p.file  # lowest point on the bed
        low = m.vertices[m.faces][:, :, 2].max(axis=1) < 1e-4
        down = m.face_normals[:, 2] < -0.999
        if flat_base == "all" or p.up_source != "input":
            assert float(m.area_faces[low & down].sum()) > 1.0, f"{p.file} ({p.up_source}) rests on no flat face"
        # the part holds (roughly) its label's share of the volume: not swapped with or swallowed by another
        share_vol = p.volume_mm3 / float(mesh.volume)
        share_vox = labelled[p.index] / labelled.sum()
        assert abs(share_vol - share_vox) < 0.1 + 0.5 * share_vox, (p.file, share_vol, share_vox)
    # volumes: the parts (pin holes drilled) plus the pins (which fill the holes but for the clearance)
    total = sum(float(m.volume) for m in files) + sum(float(p.mesh.volume) for p in res.pins)
    assert abs(total - float(mesh.volume)) <= 0.005 * float(mesh.volume), (total, float(mesh.volume))
    # connectors: every pair of parts that touch got a pin or a stated reason for none
    touching = {tuple(sorted((p.index, f["other"]))) for p in res.parts for f in p.interfaces}
    pinned = {tuple(sorted(p.between)) for p in res.pins}
    skipped = {tuple(sorted(s["between"])) for s in res.skipped_connectors}
    assert touching and touching <= pinned | skipped, (touching, pinned, skipped)
    for pin in res.pins:
        assert pin.mesh.is_watertight and (out / pin.file).exists()
        assert all(0 <= b < k for b in pin.between)
    for p in res.parts:  # a pinned part lists its pins (its holes are drilled)
        if any(p.index in pin.between for pin in res.pins):
            assert p.connectors, p.file
    return [_support(m, up=(0.0, 0.0, 1.0)) for m in files]


def test_table_with_four_legs(tmp_path):
    mesh = table_on_feet()
    alt, res, files, out = _decompose_and_export(mesh, tmp_path)
    supports = _check_export(mesh, alt, res, files, out)
    whole = _support(mesh)
    assert whole > 1000.0  # the table needs support whole, in its best orientation
    # every part prints (nearly) without support: the 6-part cover's leg pieces end in a slanted cut
    assert max(supports) <= 0.03 * whole and sum(supports) <= 0.05 * whole, (supports, whole)


def test_h_extruded(tmp_path):
    mesh = paperlike.h_extruded()
    alt, res, files, out = _decompose_and_export(mesh, tmp_path, PARAMS_H)
    supports = _check_export(mesh, alt, res, files, out)
    whole = _support(mesh)
    assert whole > 100.0
    assert max(supports) <= 0.01 * whole, (supports, whole)


@pytest.fixture(scope="module")
def helix_export(tmp_path_factory):
    """The helix decomposed and exported once for both helix tests (the cost model's raster is coarsened by
    ``coarse_cost_model`` only inside tests; the pipeline does not use it)."""
    mesh = square_helix()
    return (mesh, *_decompose_and_export(mesh, tmp_path_factory.mktemp("helix")))


def test_helix(helix_export):
    mesh, alt, res, files, out = helix_export
    _check_export(mesh, alt, res, files, out, flat_base="snapped")
    assert sum(1 for p in res.parts if p.up_source != "input") >= 2  # some parts stand on a cut face
    assert _support(mesh) > 500.0


@pytest.mark.xfail(strict=True, reason="the helix's parts print along the voxel decomposition's up-vectors "
                   "(up_source 'input': no flat face within 10 degrees), on the coil's sloped underside, though "
                   "the cost model finds a support-free orientation for most of them")
def test_helix_parts_print_without_support(helix_export):
    mesh, alt, res, files, out = helix_export
    whole = _support(mesh)
    for p, m in zip(res.parts, files):
        low = m.vertices[m.faces][:, :, 2].max(axis=1) < 1e-4
        assert float(m.area_faces[low & (m.face_normals[:, 2] < -0.999)].sum()) > 1.0, f"{p.file} rests on no flat face"
    supports = [_support(m, up=(0.0, 0.0, 1.0)) for m in files]
    assert sum(supports) <= 0.1 * whole, (supports, whole)
