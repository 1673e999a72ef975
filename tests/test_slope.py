"""Slope-aware pyramidality, the best single planar cuts and the alternatives worth costing."""
from __future__ import annotations

import numpy as np
import pytest
import trimesh

from slicerplug.decompose.alternatives import pareto_alternatives, support_cells
from slicerplug.decompose.pipeline import Params, decompose
from slicerplug.decompose.planarcut import best_planar_cuts
from slicerplug.decompose.pyramidality import mask_deficit
from slicerplug.decompose.slope import reach_cells, slope_deficit_batch, slope_measures
from slicerplug.geometry.grid import base_grid, direction_grid, voxelize_mesh
from slicerplug.input.shape import shape_from_mesh


def test_reach_of_common_slopes():
    assert reach_cells(45.0) == pytest.approx(1.0)
    assert reach_cells(60.0) == pytest.approx(1 / np.sqrt(3))
    for bad in (0.0, 90.0, -5.0):
        with pytest.raises(ValueError, match="slope threshold"):
            reach_cells(bad)


def _rows(widths, W=41):
    a = np.zeros((len(widths), W), dtype=bool)
    for h, w in enumerate(widths):
        a[h, W // 2 - w:W // 2 + w + 1] = True
    return a


def test_slope_deficit_known_answers_2d():
    H = 20
    # an upside-down pyramid at exactly 45 deg steps one cell per row: no support
    d, proj = slope_deficit_batch(_rows(range(H))[None], 1.0)
    # projected region: the tip column (20 rows) and 38 columns from row 1 (the base grace) up: 19 rows
    assert d[0] == 0 and proj[0] == 20 + 38 * 19
    # twice as shallow (2 cells per row): every row overhangs by one cell on each side beyond reach
    d, _ = slope_deficit_batch(_rows([2 * h for h in range(H)])[None], 1.0)
    assert d[0] > 0
    # a T: bar of 41 x 10 on a 5-wide stem of height 10. The stem's neighbours (one cell either side)
    # are within reach; the other 34 bar columns need support down to row 1 (row 0, the base row, is
    # forgiven as in eq. 4): 9 cells each
    t = np.zeros((H, 41), dtype=bool)
    t[:10, 18:23] = True
    t[10:] = True
    d, proj = slope_deficit_batch(t[None], 1.0)
    assert d[0] == 34 * 9
    assert proj[0] == 5 * 20 + 36 * 19  # wing columns start at row 1 (base grace)


def test_slope_deficit_known_answers_3d():
    # mushroom: 5x5 stem 10 high under a 21x21 cap; 4-neighbour reach keeps the 20-cell ring
    m = np.zeros((20, 21, 21), dtype=bool)
    m[:10, 8:13, 8:13] = True
    m[10:] = True
    # the same cap floating 3 rows above a shorter stem: all 441 cap columns overhang
    f = np.zeros_like(m)
    f[3:10, 8:13, 8:13] = True
    f[13:] = True
    d, _ = slope_deficit_batch(np.stack([m, f]), 1.0)
    assert d[0] == 9 * (441 - 25 - 20)
    assert d[1] == 25 * 3 + (441 - 25) * 9
    # a wider reach (30 deg slope: 1.73 cells) also forgives the diagonal neighbours
    d, _ = slope_deficit_batch(m[None], reach_cells(30.0))
    assert d[0] == 9 * (441 - 49)


def _tee_mesh(angle=0.0):
    from slicerplug.parts.cutting import to_manifold, to_trimesh

    bar = trimesh.creation.box((40, 10, 6))
    bar.apply_translation((0, 0, 23))
    stem = trimesh.creation.box((8, 10, 20))
    stem.apply_translation((0, 0, 10))
    m = to_trimesh(to_manifold(bar) + to_manifold(stem))
    if angle:
        m.apply_transform(trimesh.transformations.rotation_matrix(angle, [0, 0, 1]))
    return m


def _dumbbell_mesh():
    """Two discs (r 12, 5 high) joined by a rod (r 3, 10 long) along z: needs support in every axis
    orientation; a cut through the rod leaves two halves that stand on their discs."""
    from slicerplug.parts.cutting import to_manifold, to_trimesh

    lo = trimesh.creation.cylinder(radius=12, height=5, sections=48)
    lo.apply_translation((0, 0, 2.5))
    hi = lo.copy()
    hi.apply_translation((0, 0, 15))
    rod = trimesh.creation.cylinder(radius=3, height=12, sections=24)
    rod.apply_translation((0, 0, 10))
    return to_trimesh(to_manifold(lo) + to_manifold(hi) + to_manifold(rod))


def test_slope_pyramidality_is_at_least_strict():
    mesh = _tee_mesh()
    occ, origin = voxelize_mesh(mesh.vertices, mesh.faces, 1.0)
    g = base_grid(occ, origin, 1.0)
    mask = np.ones(g.n, dtype=bool)
    rng = np.random.default_rng(3)
    for u in rng.normal(size=(6, 3)):
        u /= np.linalg.norm(u)
        strict = mask_deficit(g, mask, u)
        slope = slope_measures(direction_grid(g, u), mask, 1.0)
        assert slope[0] >= strict[0] - 1e-12
        assert slope[2] == strict[2]  # same projected region (eq. 4)


def test_best_planar_cut_of_a_tee_needs_no_support():
    """A T: cutting under the bar (bar upside down, stem upright) or through the stem's middle (both
    halves on their cut face) leaves nothing to support; the best cut must find one of them."""
    mesh = _tee_mesh()
    occ, origin = voxelize_mesh(mesh.vertices, mesh.faces, 1.0)
    g = base_grid(occ, origin, 1.0)
    cuts = best_planar_cuts(g, reach=1.0, top=3)
    assert len(cuts) == 3
    assert cuts[0].deficit == 0
    assert [c.deficit for c in cuts] == sorted(c.deficit for c in cuts)
    for c in cuts:  # distinct planes, each half a real share of the samples
        assert 0.02 <= c.above.mean() <= 0.98
    with pytest.raises(ValueError):
        best_planar_cuts(g, reach=0.0)


def test_pipeline_adds_cuts_and_whole_and_pareto_keeps_the_front():
    shape = shape_from_mesh(_dumbbell_mesh(), name="dumbbell")
    d = decompose(shape, Params(samples=3000, slope_deg=45.0, planar_cuts=3, time_limit_s=5.0))
    sources = [s.source for s in d.alternatives]
    # 2 by the paper's deficit over the base directions, 3 by the slope over the axes, minus repeats
    assert 3 <= sources.count("planar_cut") <= 5
    assert sum(1 for s in d.alternatives if s.part_count == 1) == 1  # the whole, always there
    for s in d.alternatives:
        assert s.labels.shape == (d.grid.n,)
        assert set(np.unique(s.labels)) == set(range(s.part_count))
    kept = pareto_alternatives(d)
    assert any(s.part_count == 1 for s in kept)
    sup = {id(s): support_cells(d, s) for s in d.alternatives}
    kept_ids = {id(s) for s in kept}
    cuts = sorted((s for s in d.alternatives if s.source == "planar_cut"), key=lambda s: sup[id(s)])
    assert sum(1 for s in kept if s.source == "planar_cut") == 3
    # three cuts: first the best of each plane direction that needs less support than the whole, then the
    # cuts with the least support
    whole_sup = sup[id(next(s for s in d.alternatives if s.part_count == 1))]

    def direction(s):
        n = np.asarray(s.planes[0].normal, dtype=float)
        return tuple(np.round(n * np.sign(n[np.argmax(np.abs(n))]), 3))

    firsts = {}
    for s in cuts:
        if sup[id(s)] < whole_sup:
            firsts.setdefault(direction(s), s)
    heads = sorted(firsts.values(), key=lambda s: sup[id(s)])[:3]
    assert {id(s) for s in heads} <= kept_ids
    rest = [s for s in cuts if id(s) not in {id(h) for h in heads}][:3 - len(heads)]
    assert {id(s) for s in rest} <= kept_ids
    for s in kept:  # no kept cover has more parts and at least the support of another of its kind
        if s.source in ("cover", "slope_cover"):
            assert not any(o.part_count < s.part_count and sup[id(o)] <= sup[id(s)]
                           for o in kept if o.source == s.source or o.part_count == 1)
    # the whole is never worse than a cover it keeps: every kept cover supports less than the whole
    whole = next(s for s in kept if s.part_count == 1)
    assert sup[id(whole)] > 0
    assert all(sup[id(s)] < sup[id(whole)] for s in kept if s.part_count > 1 and s.source != "planar_cut")
    best_cut = next(s for s in d.alternatives if s.source == "planar_cut")
    assert support_cells(d, best_cut) <= 0.02 * sup[id(whole)]  # the cut through the rod


def test_strict_cut_finds_an_exact_2pd_plane_of_a_rotated_house():
    """§5 2PD shape (hip roof on a box, random rigid motion). It has two exact 2-part pyramidal
    decompositions: the eave plane (roof up, body upside down) and a vertical plane through the
    ridge (each half lying on its cut face narrows upward). The best strict cut must be one of them,
    with both halves pyramidal along their +-normal."""
    from slicerplug.testing import synthetic
    from slicerplug.decompose.pipeline import shape_grid, shape_ups

    for seed in (7, 9):
        geom, truth = synthetic.generate("house", np.random.default_rng(seed), dimension=3)
        shape = shape_from_mesh(geom, name="house")
        grid = shape_grid(shape, 6000)
        cut = best_planar_cuts(grid, criterion="strict", top=1, normals=shape_ups(shape, 32)[0::2])[0]
        c = abs(float(cut.normal @ truth.cut_normal))
        assert c > np.cos(np.radians(3.0)) or c < np.sin(np.radians(6.0))
        for i in (0, 1):
            part = cut.above if i else ~cut.above
            assert mask_deficit(grid, part, cut.ups[i])[0] >= 0.95


def test_ties_in_real_cost_go_to_fewer_parts_or_to_the_papers_order():
    from slicerplug.result.ranking import RankedAlternative, sort_ranked

    def alt(i, n, saving=0.0, support=0.0):
        return RankedAlternative(index=i, part_count=n, saving=saving, saving_per_part=saving / n, filament_mm=1.0,
                                 support_filament_mm=0.0, support_volume_mm3=support, mass_g=1.0, cost=1.0,
                                 time_s=1.0, pd_score=None, comparison=None)

    # the whole needs no support: every saving is 0 and every support 0.
    tied = [alt(0, 2), alt(1, 3), alt(2, 1)]
    per_part = "saving_per_part"
    assert [r.index for r in sort_ranked(tied, per_part)] == [2, 0, 1]
    assert [r.index for r in sort_ranked(tied, per_part, fewer_parts_first=False)] == [0, 1, 2]
    # a real difference always wins over the tie-break
    real = [alt(0, 2, 0.5), alt(1, 2, 0.9), alt(2, 1)]
    assert [r.index for r in sort_ranked(real, per_part, fewer_parts_first=False)] == [1, 0, 2]
    assert [r.index for r in sort_ranked([alt(0, 2, 0.0, 30.0), alt(1, 2, 0.0, 10.0)], per_part)] == [1, 0]
    # the default, fewest_parts: when nothing saves anything, the whole (fewest parts) whatever the order
    assert [r.index for r in sort_ranked(tied, fewer_parts_first=False)] == [2, 0, 1]


def test_the_default_answer_is_the_fewest_parts_within_five_points_of_the_best():
    from slicerplug.result.ranking import RankedAlternative, pareto_front, sort_ranked

    def alt(i, n, saving, support=0.0):
        return RankedAlternative(index=i, part_count=n, saving=saving, saving_per_part=saving / n, filament_mm=1.0,
                                 support_filament_mm=0.0, support_volume_mm3=support, mass_g=1.0, cost=1.0,
                                 time_s=1.0, pd_score=None, comparison=None)

    # coat_hook / spice_bracket: saving per part prefers 2 parts at 68 %, a user wants 3 parts at 100 %
    alts = [alt(0, 1, 0.0), alt(1, 2, 0.68), alt(2, 3, 1.0), alt(3, 5, 1.0)]
    assert sort_ranked(alts, "saving_per_part")[0].index == 1
    assert [r.index for r in sort_ranked(alts)] == [2, 3, 1, 0]
    # within 5 points the fewer parts win; just outside, the better saving
    assert sort_ranked([alt(0, 3, 1.0), alt(1, 2, 0.96)])[0].index == 1
    assert sort_ranked([alt(0, 3, 1.0), alt(1, 2, 0.94)])[0].index == 0
    assert [r.index for r in pareto_front(alts)] == [0, 1, 2]


def test_a_one_part_answer_is_written_in_the_whole_models_best_orientation(tmp_path):
    """When the ranking keeps the model whole it was costed in its best orientation; the part file
    must be placed that way too (not along the engine's up-vector)."""
    import costmodel
    from slicerplug.app import Options, decompose_model

    mesh = _tee_mesh(angle=0.4)
    mesh.apply_transform(trimesh.transformations.rotation_matrix(0.7, [1, 0, 0]))
    src = tmp_path / "tee.stl"
    mesh.export(src)
    doc = decompose_model(src, tmp_path / "out", Options(params=Params(samples=3000, time_limit_s=5.0),
                                                         rank="saving_per_part", picture=False, connectors="none")).to_summary()
    assert doc["part_count"] == 1  # an extruded T prints without support lying on its side
    # the export may snap the up-vector onto the exact normal of the face it rests on (within 10 deg)
    assert float(np.dot(doc["parts"][0]["up"], doc["ranking"]["whole"]["up"])) > np.cos(np.radians(1.0))
    part = trimesh.load(tmp_path / "out" / doc["parts"][0]["file"], force="mesh")
    placed = costmodel.estimate(part, None, up=(0.0, 0.0, 1.0)).support_volume_mm3
    assert placed == pytest.approx(doc["ranking"]["whole"]["support_volume_mm3"], abs=2.0)


def test_a_flat_sliver_is_no_part_to_cost():
    """A cut along a flat face can leave a zero-height sliver; ranking drops such an alternative
    instead of letting the cost model fail the whole run (idler_riser.STL did)."""
    from slicerplug.result.ranking import _solid

    whole = trimesh.creation.box((10, 10, 10))
    flat = trimesh.Trimesh(vertices=[[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], faces=[[0, 1, 2], [1, 3, 2]])
    assert not _solid(flat, whole)
    assert not _solid(trimesh.Trimesh(), whole)
    assert _solid(trimesh.creation.box((2, 3, 0.5)), whole)


def test_both_support_sweeps_count_the_same_cells():
    """The slope deficit's two evaluations (all rows at once for small batches, row by row for large ones)
    count the same support cells on random parts of every size, reach and fill."""
    from slicerplug.decompose import slope as sl

    rng = np.random.default_rng(4)
    counted = 0
    for shape in [(1, 12, 9, 7), (3, 20, 30, 30), (2, 25, 40), (6, 2, 5, 5)]:
        for fill in (0.1, 0.4, 0.8):
            for reach in (0.6, 1.0, 1.8):
                a = rng.random(shape) < fill
                cut = sl.SWEEP_MIN_CELLS
                try:
                    sl.SWEEP_MIN_CELLS = 10**9  # everything all at once
                    whole = sl.slope_deficit_batch(a, reach)
                    sl.SWEEP_MIN_CELLS = 0  # everything row by row
                    rows = sl.slope_deficit_batch(a, reach)
                finally:
                    sl.SWEEP_MIN_CELLS = cut
                assert np.array_equal(whole[0], rows[0]) and np.array_equal(whole[1], rows[1])
                counted += int(whole[0].sum())
    assert counted > 0  # random parts overhang: the comparison is not between two zeros


def test_support_only_is_the_same_deficit():
    """``projected=False`` (part costs, cut scans) skips the projected region, not any support cell."""
    from slicerplug.decompose import slope as sl

    rng = np.random.default_rng(9)
    for shape in [(4, 15, 12, 10), (3, 30, 20)]:
        a = rng.random(shape) < 0.4
        full, proj = sl.slope_deficit_batch(a, 1.0)
        only, none = sl.slope_deficit_batch(a, 1.0, projected=False)
        assert none is None and proj is not None
        assert np.array_equal(full, only) and full.sum() > 0
