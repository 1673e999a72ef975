"""BSP candidates and the support-proxy cover (issue 14 items 1-2): slicerplug.decompose.bsp / partcost."""
from __future__ import annotations

import functools

import numpy as np
import pytest

from slicerplug.decompose.bsp import bsp_covers, bsp_search, bsp_solutions, plane_atoms
from slicerplug.decompose.partcost import part_costs, support_cells
from slicerplug.decompose.pipeline import shape_grid, shape_ups
from slicerplug.decompose.slope import reach_cells, slope_measures
from slicerplug.geometry.grid import DirectionGrids
from slicerplug.input.shape import shape_from_mesh
from slicerplug.testing.paperlike import h_extruded, lamp, table_with_legs

REACH = reach_cells(45.0)
SAMPLES = 3000
DIRECTIONS = 16


@functools.lru_cache(maxsize=None)
def _setup(name: str):
    mesh = {"table": table_with_legs, "h": h_extruded}[name]()
    shape = shape_from_mesh(mesh, name=name)
    grid = shape_grid(shape, SAMPLES)
    ups = shape_ups(shape, DIRECTIONS)
    return grid, ups, DirectionGrids(grid)


@functools.lru_cache(maxsize=None)
def _solutions(name: str):
    grid, ups, grids = _setup(name)
    return bsp_solutions(grid, ups, reach=REACH, grids=grids, part_cost_mm3=20.0, max_parts=6, time_limit_s=5.0,
                         seed=0)


def _whole_support(grid, ups, grids) -> int:
    allm = np.ones(grid.n, dtype=bool)
    return min(slope_measures(grids(u), allm, REACH)[1] for u in ups)


def _check_partition(grid, s):
    """The parts partition the samples: every sample in exactly one part, labels 0..l-1 all used."""
    assert s.source == "bsp_cover"
    assert s.labels.shape == (grid.n,) and s.labels.min() == 0
    assert s.labels.max() + 1 == s.part_count == len(s.parts)
    masks = np.array([p.mask for p in s.parts])
    assert (masks.sum(axis=0) == 1).all()
    assert all(np.array_equal(p.mask, s.labels == i) for i, p in enumerate(s.parts))


def _free_answers(name):
    """(solutions, the support-free ones): every part >= 1 % of the samples and nearly support-free along
    its own up by the independent single-mask measure of slope.py (<= 1 % of its cells)."""
    grid, ups, grids = _setup(name)
    whole = _whole_support(grid, ups, grids)
    assert whole > 0.01 * grid.n  # the model needs support printed whole (else the test proves nothing)
    sols = _solutions(name)
    assert sols
    free = []
    for s in sols:
        _check_partition(grid, s)
        sup = [slope_measures(grids(p.up), p.mask, REACH)[1] for p in s.parts]
        assert sum(sup) < whole  # never worse than printing whole
        if all(d <= 0.01 * p.mask.sum() and p.mask.sum() >= 0.01 * grid.n for d, p in zip(sup, s.parts)):
            free.append(s)
    return sols, free


def test_bsp_table_three_or_more_support_free_parts():
    """The table needs >= 5 connected parts to print without support (top, four legs): BSP finds one."""
    sols, free = _free_answers("table")
    assert any(s.part_count >= 3 for s in free), [(s.part_count, [int(p.mask.sum()) for p in s.parts]) for s in sols]


def test_bsp_h_support_free():
    """The H with its thin crossbar: one post off prints both parts support-free (lying / standing)."""
    sols, free = _free_answers("h")
    assert free and min(s.part_count for s in free) <= 3


def test_bsp_search_is_not_inert_on_the_lamp():
    """The lamp (a dome shade open downward on a stem on a disc) needs several planes: the best state uses
    at least two distinct planes, partitions the samples and leaves < 5 % of the whole's support."""
    shape = shape_from_mesh(lamp(), name="lamp")
    grid = shape_grid(shape, SAMPLES)
    ups = shape_ups(shape, DIRECTIONS)
    grids = DirectionGrids(grid)
    search = bsp_search(grid, ups, reach=REACH, grids=grids, part_cost_mm3=20.0, depth=3, beam=2, branch=2)
    best = list(search.states[0])
    used = sorted({j for i in best for j in search.piece_planes[i]})
    assert len(used) >= 2
    pl = [search.planes_all[j] for j in used]
    assert any(abs(float(a.normal @ b.normal)) < 0.999 or abs(a.offset - b.offset) > 2 * grid.pitch
               for a in pl for b in pl)
    assert (search.pieces[best].sum(axis=0) == 1).all()
    whole = _whole_support(grid, ups, grids)
    assert search.support[best].sum() <= 0.05 * whole
    atom_of = plane_atoms(grid, search.planes)
    assert atom_of.max() + 1 >= len(best)  # the leaves are unions of atoms


def test_support_cells_matches_the_single_mask_measure():
    """Batched, cropped per group of parts: the same numbers as slope.slope_measures one mask at a time."""
    grid, ups, grids = _setup("h")
    rng = np.random.default_rng(3)
    x = grid.samples
    masks = []
    for _ in range(10):  # random half-spaces and slabs of the H
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        h = x @ n
        lo, hi = np.quantile(h, sorted(rng.uniform(0.0, 1.0, 2)))
        masks.append((h >= lo) & (h <= hi + grid.pitch))
    masks = np.array(masks)
    test_ups = ups[:6]
    got = support_cells(grid, masks, test_ups, reach=REACH, grids=grids, group=3)
    want = np.array([[slope_measures(grids(u), m, REACH)[1] for u in test_ups] for m in masks])
    np.testing.assert_array_equal(got, want)
    use = rng.uniform(size=got.shape) < 0.5
    part = support_cells(grid, masks, test_ups, reach=REACH, grids=grids, use=use)
    np.testing.assert_array_equal(np.where(use, want, -1), part)


def test_part_costs_add_the_part_cost_and_pick_the_least_support():
    grid, ups, grids = _setup("h")
    allm = np.ones((1, grid.n), dtype=bool)
    cell = grid.pitch ** 3
    pc0 = part_costs(grid, allm, ups, reach=REACH, grids=grids, part_cost_mm3=0.0)
    pc1 = part_costs(grid, allm, ups, reach=REACH, grids=grids, part_cost_mm3=100 * cell)
    assert pc1.waste[0] - pc0.waste[0] == 100
    assert pc0.best_mm3[0] == np.nanmin(pc0.support_mm3[0])
    assert pc0.best_mm3[0] == _whole_support(grid, ups, grids) * cell
    with pytest.raises(ValueError):
        part_costs(grid, allm, ups, reach=REACH, grids=grids, part_cost_mm3=-1.0)


def test_cover_waste_is_support_plus_part_cost():
    """The cover minimises the support proxy plus the per-part cost: its waste is exactly that sum."""
    grid, ups, grids = _setup("h")
    cell = grid.pitch ** 3
    pc = 50 * cell
    covers, counts = bsp_covers(grid, ups, reach=REACH, grids=grids, part_cost_mm3=pc, max_parts=4, time_limit_s=5.0)
    assert counts["planes"] >= 1 and counts["candidates"] > counts["atoms"]
    by = {c.part_count: c for c in covers}
    for c in covers:
        assert c.waste == int(np.rint((c.support_mm3 + pc) / cell).sum())
        assert c.labels.max() + 1 == c.part_count == len(c.ups)
    assert by[1].support_mm3[0] == _whole_support(grid, ups, grids) * cell  # the whole is the 1-part cover
    assert min(c.support_mm3.sum() for c in covers) < 0.1 * by[1].support_mm3[0]


def test_extra_planes_join_the_arrangement():
    """Planes given as input (e.g. block boundaries) cut the atoms too: a plane through the H's crossbar
    adds atoms, and the covers still partition the samples."""
    from slicerplug.decompose.bsp import Plane

    grid, ups, grids = _setup("h")
    base, c0 = bsp_covers(grid, ups, reach=REACH, grids=grids, part_cost_mm3=20.0, max_parts=3, time_limit_s=5.0)
    mid = float(np.median(grid.samples[:, 0]))
    covers, c1 = bsp_covers(grid, ups, reach=REACH, grids=grids, part_cost_mm3=20.0, max_parts=3, time_limit_s=5.0,
                            extra_planes=[Plane(normal=np.array([2.0, 0.0, 0.0]), offset=2.0 * mid)])
    assert c1["atoms"] > c0["atoms"] and c1["planes"] == c0["planes"] + 1
    for c in covers:
        assert c.labels.min() == 0 and c.labels.max() + 1 == c.part_count


def test_the_bsp_covers_reach_the_ranking():
    """``--bsp``: the BSP covers are among the alternatives worth costing (a front of their own), so the
    cost model sees them; before, only the paper's and the slope-aware covers were kept and ``--bsp``
    changed nothing a user got."""
    from types import SimpleNamespace

    from slicerplug.decompose.alternatives import pareto_alternatives

    grid, ups, grids = _setup("table")
    sols = list(_solutions("table"))
    assert sols
    kept = pareto_alternatives(SimpleNamespace(alternatives=sols, grid=grid, grids=grids, slope_deg=45.0))
    assert any(s.source == "bsp_cover" for s in kept)


def test_islands_of_the_voxel_grid_join_the_nearest_atom():
    """A voxel that shares no face with any other (a hoof thinner than a voxel) is no atom of its own:
    else every cover must take it as one more part, which the exact cut then drops."""
    from slicerplug.geometry.grid import base_grid

    occ = np.zeros((12, 12, 12), dtype=bool)
    occ[1:9, 1:9, 1:9] = True
    occ[10, 10, 10] = True  # diagonal neighbour of nothing: an island
    occ[10, 1, 1] = True  # two voxels away from the block along x
    grid = base_grid(occ, np.zeros(3), 1.0)
    atoms = plane_atoms(grid, [])
    assert atoms.max() == 0  # one atom: the block with both islands
