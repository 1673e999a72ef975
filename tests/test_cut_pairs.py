"""Pairs of planar cuts (3 parts; ``slicerplug.decompose.planarcut.best_cut_pairs``, not in the paper).

Ground truth: a double I-beam extruded along y — three flanges (z 0-4, 14-18, 28-32, 40 mm wide) joined
by two webs (8 mm wide). Among horizontal planes, one cut leaves a flange overhanging its web in one
half whichever way that half prints; two cuts at the upper flanges' undersides (z = 14 and z = 28) give
three inverted Ts that print without support — or, as each web-and-flange pair also prints as a T
standing on its flange, any two cuts at flange faces (z = 4, 14, 18 or 28) that leave no web between two
flanges. The beam is turned 45° about z so that no axis plane runs beside a web face (a vertical cut one
cell beside a web would let the web start within the base row's one-cell grace of eq. 4's raster).
"""
from __future__ import annotations

import numpy as np
import pytest
import trimesh

from slicerplug.decompose.alternatives import pareto_alternatives, support_cells
from slicerplug.decompose.pipeline import Params, decompose
from slicerplug.decompose.planarcut import best_cut_pairs, best_planar_cuts
from slicerplug.decompose.sampling import shape_grid
from slicerplug.decompose.slope import reach_cells
from slicerplug.geometry.grid import DirectionGrids
from slicerplug.input.shape import shape_from_mesh
from slicerplug.testing import paperlike

FLANGES_Z = ((0.0, 4.0), (14.0, 18.0), (28.0, 32.0))
WEBS_Z = ((4.0, 14.0), (18.0, 28.0))


def _double_i_beam() -> trimesh.Trimesh:
    boxes = []
    for lo, hi in FLANGES_Z:
        b = trimesh.creation.box(extents=[40.0, 20.0, hi - lo])
        b.apply_translation([0.0, 0.0, (lo + hi) / 2])
        boxes.append(b)
    for lo, hi in WEBS_Z:
        b = trimesh.creation.box(extents=[8.0, 20.0, hi - lo])
        b.apply_translation([0.0, 0.0, (lo + hi) / 2])
        boxes.append(b)
    beam = trimesh.boolean.union(boxes, engine="manifold")
    beam.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 4, [0.0, 0.0, 1.0]))
    return beam


FACES_Z = (4.0, 14.0, 18.0, 28.0)  # the flanges' faces inside the beam


def _at_a_face(cut, pitch) -> bool:
    return abs(abs(cut.normal[2]) - 1.0) < 1e-9 and min(abs(abs(cut.offset) - z) for z in FACES_Z) <= 1.5 * pitch


@pytest.fixture(scope="module")
def beam():
    shape = shape_from_mesh(_double_i_beam())
    grid = shape_grid(shape, 6000)
    return grid, DirectionGrids(grid)


def test_one_cut_is_not_enough_two_are(beam):
    grid, grids = beam
    reach = reach_cells(45.0)
    z_only = np.array([[0.0, 0.0, 1.0]])
    cuts = best_planar_cuts(grid, criterion="slope", top=2, reach=reach, grids=grids, normals=z_only)
    assert cuts and min(c.deficit for c in cuts) > 0.02 * grid.n  # every single cut leaves an overhang
    pairs = best_cut_pairs(grid, cuts, reach=reach, grids=grids, top=2, normals=z_only)
    assert pairs
    best = pairs[0]
    assert best.deficit <= 0.002 * grid.n  # nearly nothing to support
    assert best.deficit < min(c.deficit for c in cuts)
    assert _at_a_face(best.first, grid.pitch) and _at_a_face(best.second, grid.pitch)
    band = np.digitize(grid.samples[:, 2], FACES_Z)  # 0..4: flange, web, flange, web, flange
    for i in range(3):  # no part holds both webs
        assert len(set(band[best.labels == i].tolist()) & {1, 3}) <= 1


@pytest.mark.slow
def test_the_pipeline_offers_pairs_that_beat_every_single_cut_on_a_helix():
    """A coil (paperlike.helix, two turns): every single axis cut leaves part of the coil's underside
    overhanging in one half; cutting one half again at its own best plane roughly halves the support."""
    d = decompose(shape_from_mesh(paperlike.helix()), Params(samples=5000, bsp=False, slope_deg=45.0, max_parts=12))
    pairs = [s for s in d.alternatives if s.source == "cut_pair"]
    cuts = [s for s in d.alternatives if s.source == "planar_cut"]
    assert pairs and cuts and "cut_pairs" in d.timing_s
    # every part one solid piece: a plane through the coil leaves arcs, each a part of its own
    assert all(p.part_count >= 3 and len(p.planes) >= 2 and set(np.unique(p.labels)) == set(range(p.part_count))
               for p in pairs)
    assert all(c.part_count >= 2 for c in cuts)
    assert min(support_cells(d, p) for p in pairs) < 0.6 * min(support_cells(d, c) for c in cuts)
    assert pairs[0].saving > max(c.saving for c in cuts)  # eq. 5 agrees
    kept = pareto_alternatives(d)
    assert any(a.source == "cut_pair" for a in kept)  # and the ranking gets to cost it


def test_no_pairs_without_cuts_or_when_asked():
    shape = shape_from_mesh(_double_i_beam())
    for params in (Params(samples=3000, bsp=False, cut_pairs=0), Params(samples=3000, bsp=False, planar_cuts=0)):
        assert not any(s.source == "cut_pair" for s in decompose(shape, params).alternatives)
    with pytest.raises(ValueError, match="cut-pairs"):
        Params(cut_pairs=9)


def test_within_cuts_only_the_given_samples(beam):
    grid, grids = beam
    reach = reach_cells(45.0)
    half = grid.samples[:, 2] > 16.0
    cuts = best_planar_cuts(grid, criterion="slope", top=1, reach=reach, grids=grids, within=half,
                            normals=np.array([[0.0, 0.0, 1.0]]))
    assert cuts
    c = cuts[0]
    assert not (c.above & ~half).any() and not (c.below & ~half).any()
    assert (c.above | c.below).sum() == half.sum()
    assert c.deficit <= 0.002 * grid.n and _at_a_face(c, grid.pitch)  # an I-beam: one cut at a flange face
    with pytest.raises(ValueError, match="within"):
        best_planar_cuts(grid, criterion="slope", top=1, reach=reach, within=half[:-1])


def test_a_cut_through_four_legs_is_five_parts():
    """A side of a cut holding several solids is that many parts (each printed and glued on its own):
    the table's best horizontal cut, under the top, leaves the four legs below it."""
    from slicerplug.decompose.solutions import cut_solution

    shape = shape_from_mesh(paperlike.table_with_legs())
    grid = shape_grid(shape, 4000)
    grids = DirectionGrids(grid)
    cuts = best_planar_cuts(grid, criterion="slope", top=1, reach=reach_cells(45.0), grids=grids,
                            normals=np.array([[0.0, 0.0, 1.0]]))
    sol = cut_solution(grid, cuts[0], whole_waste=10**6, cell_vol=grid.pitch ** 3, grids=grids)
    sizes = np.bincount(sol.labels)
    assert sol.part_count == 5 and len(sizes) == 5
    legs = np.sort(sizes)[:4]
    assert legs.min() > 0.8 * legs.max()  # four equal legs and the top
    assert np.sort(sizes)[-1] > 2 * legs.max()
    assert all(abs(abs(p.normal[2]) - 1.0) < 1e-9 for p in sol.planes) and len(sol.planes) == 4
