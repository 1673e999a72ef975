"""The sides of planar cuts: which way each side prints, which planes are offered, which samples a side holds.

Ground truths built here:

- a box: every axis cut leaves two boxes, support-free along either normal, so the voxels tie and each side
  must stand on its flat cut face (below the plane up ``-n``, above it ``+n``); and every axis offers a cut;
- a slab with a block standing on it and, beside the block, a thin peg whose tip pokes just past a plane
  through the block's foot: on the voxels the tip is an island of the upper side that touches only the slab;
- an hourglass (two frustums, wide ends out, joined by a neck): cut through the neck, each side prints
  support-free only standing on its wide end, so a side given the other way round must be turned over by
  the cost model.
"""
from __future__ import annotations

import numpy as np
import pytest
import trimesh
from shapely.geometry import Polygon

from slicerplug.decompose.planarcut import PlanarCut, best_planar_cuts
from slicerplug.decompose.sampling import shape_grid
from slicerplug.decompose.slope import reach_cells
from slicerplug.decompose.solutions import cut_solution
from slicerplug.geometry.grid import DirectionGrids
from slicerplug.input.shape import shape_from_mesh

REACH = reach_cells(45.0)


def _grid(mesh, samples=4000):
    grid = shape_grid(shape_from_mesh(mesh), samples)
    return grid, DirectionGrids(grid)


@pytest.fixture(scope="module")
def box():
    return _grid(trimesh.creation.box(extents=[30.0, 20.0, 16.0]))


def test_on_a_tie_each_side_stands_on_its_cut_face(box):
    grid, grids = box
    cuts = best_planar_cuts(grid, criterion="slope", top=3, reach=REACH, grids=grids)
    assert cuts and all(c.deficit == 0 for c in cuts)  # a box: no side needs support either way
    for c in cuts:
        n = np.asarray(c.normal, dtype=float)
        np.testing.assert_allclose(c.ups[0], -n, atol=1e-9)  # below the plane: printed upside down
        np.testing.assert_allclose(c.ups[1], n, atol=1e-9)  # above it: on the cut face as it is


def test_every_direction_offers_its_best_cut_before_a_second_height(box):
    grid, grids = box
    cuts = best_planar_cuts(grid, criterion="slope", top=3, reach=REACH, grids=grids)
    normals = {tuple(np.round(np.abs(c.normal), 6)) for c in cuts}
    assert len(cuts) == 3 and len(normals) == 3, [(c.normal, c.offset) for c in cuts]
    assert [c.deficit for c in cuts] == sorted(c.deficit for c in cuts)  # still best first


def _slab_block_peg():
    slab = trimesh.creation.box(extents=[40.0, 24.0, 8.0])
    slab.apply_translation([0.0, 0.0, 4.0])  # z 0..8
    block = trimesh.creation.box(extents=[16.0, 16.0, 14.0])
    block.apply_translation([-10.0, 0.0, 15.0])  # z 8..22
    peg = trimesh.creation.box(extents=[1.6, 1.6, 2.6])
    peg.apply_translation([14.0, 0.0, 9.3])  # z 8..10.6, 8 mm from the block
    return trimesh.boolean.union([slab, block, peg], engine="manifold")


def test_a_tip_past_the_plane_stays_on_its_side():
    """The peg's tip above the plane is a voxel island of the upper side touching only the slab; joined to
    the slab it would be the lowest point of the slab printed on its cut face, and the slab would stand on
    it with the whole cut face in the air. Every part holds samples of one side only."""
    grid, grids = _grid(_slab_block_peg(), 6000)
    n = np.array([0.0, 0.0, 1.0])
    z = grid.samples[:, 2]
    off = 9.0
    above = z > off
    tip = above & (grid.samples[:, 0] > 12.0)
    assert 0 < tip.sum() < max(0.004 * grid.n, 4)  # an island smaller than a piece: it is joined somewhere
    cut = PlanarCut(normal=n, offset=off, above=above, ups=np.stack([-n, n]), deficit=0)
    sol = cut_solution(grid, cut, whole_waste=1.0, cell_vol=grid.pitch ** 3, grids=grids)
    for p in sol.parts:
        side = above[p.mask]
        assert side.all() or not side.any(), (p.index, int(side.sum()), int((~side).sum()))
    slab = next(p for p in sol.parts if not above[p.mask].any() and p.mask.sum() > 0.3 * grid.n)
    assert slab.waste == 0.0  # upside down on its cut face: nothing under it


def _hourglass() -> trimesh.Trimesh:
    """Two frustums (radius 20 -> 4 over 10 mm, then 4 -> 20) joined by a neck (radius 4, z 10..14): 32
    degrees from the horizontal, an overhang all round for a frustum standing on its narrow end."""
    profile = Polygon([(0.0, 0.0), (20.0, 0.0), (4.0, 10.0), (4.0, 14.0), (20.0, 24.0), (0.0, 24.0)])
    return trimesh.creation.revolve(np.array(profile.exterior.coords)[:-1], sections=48)


def test_a_side_printed_the_wrong_way_is_turned_over_by_the_cost_model(monkeypatch):
    from dataclasses import replace

    from slicerplug.app import slope_params
    from slicerplug.decompose.pipeline import Params, decompose
    from slicerplug.result import ranking
    from slicerplug.result.ranking import rank_result
    from slicerplug.result.summary import result_from_decomposition

    mesh = _hourglass()
    assert mesh.is_volume
    params = slope_params(Params(samples=3000, max_parts=3, time_limit_s=2, bsp=False), 3)
    decomp = decompose(shape_from_mesh(mesh), params)
    cut = next(s for s in decomp.alternatives if s.source == "planar_cut" and s.part_count == 2
               and abs(abs(s.planes[0].normal[2]) - 1.0) < 1e-6)
    whole = next(s for s in decomp.alternatives if s.part_count == 1)
    top = max(cut.parts, key=lambda p: decomp.grid.samples[p.mask, 2].mean())
    assert top.up[2] < -0.99  # the engine prints the upper frustum on its wide end
    top.up = -top.up  # given the wrong way: on the 8 mm neck, the cone overhanging all round
    z_cut = cut.planes[0].offset * np.sign(cut.planes[0].normal[2])
    assert 10.0 - decomp.grid.pitch < z_cut < 14.0 + decomp.grid.pitch  # through the neck (to a voxel)

    def ranked():
        res = result_from_decomposition(replace(decomp, alternatives=[whole, cut], best=whole), params=params)
        return next(a for a in rank_result(res, mesh, jobs=1).alternatives if a.source == "planar_cut")

    with monkeypatch.context() as m:  # costed only the way the engine gave it: the neck-down side needs support
        m.setattr(ranking, "TWO_SIDED", frozenset())
        as_given = ranked()
    assert as_given.flipped == [] and as_given.cost["totals"]["support_volume_mm3"] > 20.0
    alt = ranked()
    assert alt.flipped == [top.index + 1]
    turned = next(p for p in alt.parts if p.id == top.index + 1)
    assert turned.up[2] < -0.99  # back on its wide end
    assert alt.cost["totals"]["support_volume_mm3"] < 1.0  # both sides support-free: costed turned over
    assert alt.to_dict()["flipped"] == [top.index + 1]
    kept = next(p for p in alt.parts if p.id != top.index + 1)
    assert kept.up[2] > 0.99  # the lower frustum was right and stays


def _grooved_box() -> trimesh.Trimesh:
    """A 20 mm box with three grooves 0.6 mm wide and 1 mm deep, each all round it: about z (at z 12..12.6),
    about x and about y. Finer than the voxels (a ~1.3 mm pitch at 3000 samples), so every voxel cut ties;
    however the box is turned one groove is horizontal and its ceiling needs a ring of support. Upright and
    cut at the top of the z groove, the lower part ends in a step and the other grooves stand vertical:
    support-free."""
    from slicerplug.testing.synthetic import grooved_box

    return grooved_box(20.0, ((2, 12.3), (0, 4.3), (1, -3.7)))


def test_the_cost_model_finds_the_cut_the_voxels_cannot_see(ranked_costed_cuts):
    found, result = ranked_costed_cuts(_grooved_box(), max_parts=3)
    assert [s.source for s in found][:1] == ["planar_cut"]
    cut = next(a for a in result.alternatives if a.source == "planar_cut")
    assert cut.cost["whole"]["support_volume_mm3"] > 20.0  # the groove's ceiling, printed whole
    assert cut.cost["totals"]["support_volume_mm3"] < 1.0  # the exported parts: what was costed is printed
    assert result.best is cut
