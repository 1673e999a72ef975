"""The greedy tree of cuts scored by the cost model (slicerplug.result.costcuts): its growth rule on stub
leaves, and a known answer on a box whose grooves need one plane each."""
import numpy as np
import pytest

from slicerplug.result import costcuts
from slicerplug.result.costcuts import _Leaf, _Split, _Tree
from slicerplug.testing.synthetic import grooved_box


class _StubTree(_Tree):
    """_Tree.grow over leaves whose best splits are given: ``splits[name]`` -> (support of each side)."""

    def __init__(self, splits):
        self.splits, self.searched, self.planes, self.prof = splits, [], [], None

    def best_split(self, leaf, normals, *, max_bodies=64):
        self.searched.append(leaf.mask)
        sides = self.splits.get(leaf.mask)
        if sides is None:
            return None
        sides = [s if isinstance(s, tuple) else (s, 1) for s in sides]  # (support, bodies)
        if sum(b for _, b in sides) > max_bodies:
            return None
        return _Split(plane=0, sides=tuple(_leaf(f"{leaf.mask}{k}", s, b) for k, (s, b) in enumerate(sides)))


def _leaf(name, support, bodies=1):
    return _Leaf(solid=None, mask=name, support_mm3=float(support), ups=[np.array([0.0, 0.0, 1.0])], bodies=bodies)


def test_growth_takes_the_largest_gain_and_searches_only_leaves_that_could_beat_it():
    tree = _StubTree({"r": (60.0, 40.0), "r0": (5.0, 1.0), "r1": (39.5, 0.0), "r00": (2.5, 2.0)})
    states = tree.grow([_leaf("r", np.inf)], [], max_parts=6)
    names = [[leaf.mask for leaf in s] for s in states]
    # the root is split whatever it gains; then r0 (60 -> 6 mm³, gain 54) is split
    assert names == [["r0", "r1"], ["r00", "r01", "r1"]]
    # step 2 searched r0 (most support first) and not r1: a split gains at most its leaf's 40 mm³ < 54;
    # step 3 searched r1 and r00, each gaining 0.5 mm³, under the floor (1 % of the first cut's 100 mm³):
    # growth stopped; r01 (1 mm³) could not gain the floor and was never searched
    assert tree.searched == ["r", "r0", "r1", "r00"]


def test_growth_stops_at_max_parts():
    splits = {"r": (50.0, 50.0), "r0": (0.0, 10.0), "r1": (0.0, 10.0), "r01": (0.0, 1.0), "r11": (0.0, 1.0)}
    tree = _StubTree(splits)
    states = tree.grow([_leaf("r", np.inf)], [], max_parts=3)
    assert [len(s) for s in states] == [2, 3]


def test_growth_keeps_the_solid_bodies_within_twice_the_leaves():
    # a plane through a knot: r0's best split leaves 9 bodies; with 3 leaves at most 6 bodies may be printed
    tree = _StubTree({"r": (60.0, 40.0), "r0": ((0.0, 5), (0.0, 4)), "r1": (0.0, 0.0)})
    states = tree.grow([_leaf("r", np.inf)], [], max_parts=3)
    assert [[leaf.mask for leaf in s] for s in states] == [["r0", "r1"], ["r0", "r10", "r11"]]


def test_the_search_raster_coarsens_only_above_its_budget():
    from costmodel.mesh.cost import PIXEL_MM

    assert costcuts._search_pixel_mm(costcuts.SEARCH_VOXELS) is None
    assert costcuts._search_pixel_mm(4 * costcuts.SEARCH_VOXELS) == pytest.approx(2 * PIXEL_MM)


def _grooved_cube(at=(7.3, 15.1, 22.7)):
    """A 30 mm cube with three grooves around each axis: in any axis orientation each of the three grooves
    around the vertical axis has a ceiling that needs support, and one plane through a groove frees it
    (its halves stand on the cut face)."""
    return grooved_box(30.0, [(axis, c - (15.0 if axis < 2 else 0.0)) for axis in range(3) for c in at])


def test_one_plane_per_groove_the_tree_finds_all_three(ranked_costed_cuts):
    found, result = ranked_costed_cuts(_grooved_cube(), max_parts=6)
    assert [s.source for s in found] == ["planar_cut", "cut_pair", "cut_tree"]
    by = {a.source: a for a in result.alternatives}
    w = by["cut_tree"].cost["whole"]["support_volume_mm3"]
    assert w > 1000.0  # nine groove ceilings, three of them in any orientation
    # each plane frees one groove: about 1/3, 2/3 and all of the support saved, in the exported parts
    assert by["planar_cut"].estimated_saving == pytest.approx(1 / 3, abs=0.1)
    assert by["cut_pair"].estimated_saving == pytest.approx(2 / 3, abs=0.1)
    assert by["cut_tree"].estimated_saving > 0.97
    assert by["cut_tree"].part_count == 4
    assert result.best is by["cut_tree"]


def test_a_part_count_limit_under_two_is_refused():
    with pytest.raises(ValueError, match="max_parts"):
        costcuts.costed_cuts(None, None, max_parts=1)
