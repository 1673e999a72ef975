"""The paper's stages each do what §4.1-§4.4 use them for (issue 13).

Every test here fails when a stage goes inert: cells that are nearly the samples, blocks that carry
every up-vector, an overlapping cover that never overlaps (or is worse than the exact one), covers
that only succeed because of the planar-cut or BSP alternatives (all end-to-end runs use planar_cuts=0,
bsp=False).
"""
from __future__ import annotations

import numpy as np
import pytest
import shapely
import shapely.affinity as aff

from slicerplug.testing import synthetic
from slicerplug.decompose import pipeline as pl
from slicerplug.decompose.candidates import block_profiles, block_up_vectors, part_pyramidality
from slicerplug.decompose.pipeline import Params, decompose
from slicerplug.decompose.voting import effective_bases, form_cells, sharpen
from slicerplug.progress import Silent
from slicerplug.input.shape import shape_from_mesh, shape_from_polygon
from slicerplug.result.summary import part_polygons


def _votes(shape, n):
    grid = pl.shape_grid(shape, n)
    ups = pl.shape_ups(shape, 36 if shape.dimension == 2 else 64)
    votes, dgrids, bases = pl._vote_stage(grid, ups, Silent())
    return grid, ups, votes, dgrids, bases


def _cells(shape, n):
    grid, ups, votes, _, bases = _votes(shape, n)
    p = Params()
    sharp = sharpen(votes, np.array([b.n_bases for b in bases]), n_samples=grid.n,
                    directions=p.sharpen_directions, min_share=p.base_share, axes=ups[0::2])
    return grid.n, len(form_cells(sharp)[1])


def star():
    """4-pointed star: 8 vertices at radii 10 and 2.5, alternating."""
    return shapely.Polygon([(r * np.cos(a), r * np.sin(a)) for a, r in zip(np.arange(8) * np.pi / 4, [10, 2.5] * 4)])


def plus():
    return aff.rotate(shapely.union(shapely.box(-1, -5, 1, 5), shapely.box(-5, -1, 5, 1)), 20, origin=(0, 0))


def letter_h():
    return aff.rotate(shapely.union_all([shapely.box(-4, -5, -2, 5), shapely.box(2, -5, 4, 5), shapely.box(-2, -1, 2, 1)]),
                      13, origin=(0, 0))


# ---------------------------------------------------------------- §4.1 cells


def test_cells_aggregate_and_do_not_grow_with_n():
    """The first eight 2PD benchmark shapes (seeds 1000+i, whatever they are): cells are far fewer
    than samples, and their number does not grow with n (§4.1). Cells that were nearly the samples
    would double from n to 2n. Per shape the count can move by more than 30 % when a kept direction
    trades places with another of nearly the same vote concentration (31 of the 40 benchmark shapes
    stay within 30 %: benchmarks/RESULTS.md), so the growth is judged on the median of the eight."""
    ratios = []
    for case in range(8):
        geom, _ = synthetic.random_2pd(np.random.default_rng(1000 + case), dimension=2)
        n1, c1 = _cells(shape_from_polygon(geom), 5000)
        n2, c2 = _cells(shape_from_polygon(geom), 10000)
        assert c1 < 0.2 * n1 and c2 < 0.2 * n2
        ratios.append(c2 / c1)
    assert abs(np.median(ratios) - 1.0) < 0.3, ratios


def test_cells_3d_mushroom_aggregate():
    mesh = synthetic.mushroom_mesh()
    n1, c1 = _cells(shape_from_mesh(mesh), 6000)
    n2, c2 = _cells(shape_from_mesh(mesh), 12000)
    assert c1 < 0.2 * n1 and c2 < 0.2 * n2
    assert abs(c2 - c1) < 0.3 * c1


def test_paper_variance_test_zeroes_nothing_on_raster_votes():
    """The module docstring's claim: the literal §5 test (n_eff > n/100) keeps every direction."""
    grid, ups, votes, _, bases = _votes(shape_from_polygon(letter_h()), 5000)
    nbs = np.array([b.n_bases for b in bases])
    assert effective_bases(votes, nbs).max() < grid.n // 100
    literal = sharpen(votes, nbs, n_samples=grid.n, directions=None)
    assert all((literal[:, 2 * j:2 * j + 2] >= 0).any() for j in range(len(nbs)))
    kept = sharpen(votes, nbs, n_samples=grid.n, axes=ups[0::2])
    assert sum((kept[:, 2 * j:2 * j + 2] >= 0).any() for j in range(len(nbs))) == Params().sharpen_directions


# ---------------------------------------------------------------- §4.3 up-vectors per block


def test_block_up_vectors_of_a_t():
    """Upright T, blocks = stem and bar (both rectangles: pyramidal along +-x and +-y, and along no
    direction far from those). Each block carries up-vectors near its four pyramidal axes — it lies
    in the maximal pyramidal part of a strong base along them — and nothing else: no diagonal, far
    fewer than all up-vectors."""
    T = shapely.union(shapely.box(-1, 0, 1, 6), shapely.box(-4, 6, 4, 8))
    grid, ups, votes, dgrids, bases = _votes(shape_from_polygon(T), 3000)
    strong = sharpen(votes, np.array([b.n_bases for b in bases]), n_samples=grid.n, directions=len(bases),
                     min_share=Params().base_share)
    parts, column = pl._base_parts(strong, dgrids, bases)
    labels = (grid.samples[:, 1] > 6.0).astype(int)  # 0: stem, 1: bar
    carried = block_up_vectors(labels, parts, column, 2, len(ups), min_share=Params().block_up_share)
    pym, _ = part_pyramidality(block_profiles(dgrids, labels, 2), np.array([[0], [1]]))
    for b in (0, 1):
        pyramidal = ups[pym[b] >= 0.95]
        for v in ([0, 1], [0, -1], [1, 0], [-1, 0]):  # an up-vector within 5 degrees of each axis
            assert (ups[carried[b]] @ np.asarray(v, float) >= np.cos(np.radians(5.0))).any(), (b, v)
        for u in ups[carried[b]]:  # within 12 degrees of a direction the block is pyramidal along
            assert (pyramidal @ u).max() >= np.cos(np.radians(12.0)), (b, u)
        assert carried[b].sum() < 0.4 * len(ups)
    diag = np.array([[1, 1], [1, -1], [-1, 1], [-1, -1]]) / np.sqrt(2)
    assert not carried[:, (ups @ diag.T >= np.cos(np.radians(20.0))).any(axis=1)].any()


def test_candidate_enumeration_is_pruned_by_up_vectors():
    d = decompose(shape_from_polygon(plus()), Params(samples=3000, planar_cuts=0, bsp=False))
    c = d.counts
    assert c["subsets_pruned_by_ups"] > 0
    _stages_alive(d)


# ---------------------------------------------------------------- §4.4 overlapping cover


@pytest.fixture(scope="module")
def exact_and_overlap():
    out = {}
    for name, geom in (("star", star()), ("plus", plus()), ("H", letter_h())):
        shape = shape_from_polygon(geom)
        out[name] = (geom, decompose(shape, Params(samples=3000, planar_cuts=0, bsp=False)),
                     decompose(shape, Params(samples=3000, planar_cuts=0, bsp=False, overlap=True)))
    return out


@pytest.mark.parametrize("name", ["star", "plus", "H"])
def test_overlap_never_worse_than_exact(exact_and_overlap, name):
    geom, exact, over = exact_and_overlap[name]
    ex = {s.part_count: s.saving for s in exact.alternatives if s.part_count > 1}
    ov = {s.part_count: s.saving for s in over.alternatives if s.part_count > 1}
    for l, s in ex.items():
        assert ov.get(l, -1.0) >= s - 1e-3, (l, ov.get(l), s)
    assert over.best.pd_score >= exact.best.pd_score - 1e-3
    assert over.best.saving >= exact.best.saving - 1e-3 or over.best.part_count < exact.best.part_count
    # the answer is a partition: parts export as polygons that tile the shape
    for sol in over.alternatives:
        if sol.source != "overlap_cover":
            continue
        polys = part_polygons(over, sol)
        assert shapely.union_all(polys).area == pytest.approx(geom.area, rel=0.01)
        assert sum(p.area for p in polys) == pytest.approx(geom.area, rel=0.01)


def test_overlap_cover_chooses_overlapping_candidates(exact_and_overlap):
    chosen = [s for _, _, over in exact_and_overlap.values() for s in over.alternatives if s.source == "overlap_cover"]
    assert chosen and all(s.overlap > 0 for s in chosen)
    # where it overlapped, it is at least as good as the exact cover of the same part count, and on
    # some shape strictly better
    gains = []
    for _, exact, over in exact_and_overlap.values():
        ex = {s.part_count: s.saving for s in exact.alternatives}
        gains += [s.saving - ex[s.part_count] for s in over.alternatives
                  if s.source == "overlap_cover" and s.part_count in ex]
    assert gains and min(gains) >= -1e-3 and max(gains) > 1e-3


# ---------------------------------------------------------------- covers alone, end to end


def _judge_2d(geom, d, sol, *, min_pym=0.9):
    polys = part_polygons(d, sol)
    assert shapely.union_all(polys).area == pytest.approx(geom.area, rel=0.01)
    for pg, part in zip(polys, sol.parts):
        assert synthetic.pyramidality(pg, part.up) >= min_pym


def _stages_alive(d):
    """Cells far fewer than samples; blocks carry a fraction of the up-vectors (inert: 98-100 %)."""
    c = d.counts
    assert c["cells"] < 0.2 * c["samples"]
    assert np.mean(c["ups_per_block"]) < 2 / 3 * c["up_vectors"]


def _first_2pd_case(family):
    """The first case of ``family`` among the 2D 2PD benchmark shapes (seeds 1000+i)."""
    for i in range(40):
        geom, truth = synthetic.random_2pd(np.random.default_rng(1000 + i), dimension=2)
        if truth.family == family:
            return geom
    raise LookupError(family)


@pytest.mark.parametrize("family", ["mushroom", "house", "letter_h", "hourglass"])
def test_covers_alone_find_the_2pd(family):
    geom = _first_2pd_case(family)
    d = decompose(shape_from_polygon(geom), Params(planar_cuts=0, bsp=False))
    assert d.best.part_count == 2 and d.best.source == "cover"
    assert d.best.saving > 0.9
    _judge_2d(geom, d, d.best)
    _stages_alive(d)


def test_covers_alone_double_i_beam_three_parts():
    """Three flanges joined by two webs: no 2 pyramidal parts, 3 exist (two inverted Ts and a flange)."""
    geom = aff.rotate(shapely.union_all([shapely.box(-4, 0, 4, 2), shapely.box(-1, 2, 1, 7), shapely.box(-4, 7, 4, 9),
                                         shapely.box(-1, 9, 1, 14), shapely.box(-4, 14, 4, 16)]), 27, origin=(0, 0))
    d = decompose(shape_from_polygon(geom), Params(planar_cuts=0, bsp=False))
    three = [s for s in d.alternatives if s.part_count == 3]
    assert three and three[0].saving > 0.9
    _judge_2d(geom, d, three[0])
    _stages_alive(d)


def test_covers_alone_3d_mushroom():
    mesh = synthetic.mushroom_mesh()
    rng = np.random.default_rng(5)
    mesh.apply_transform(np.block([[synthetic.random_rotation(rng, 3), np.array([[3.0], [-7.0], [11.0]])],
                                   [np.zeros((1, 3)), np.ones((1, 1))]]))
    d = decompose(shape_from_mesh(mesh), Params(samples=8000, planar_cuts=0, bsp=False))
    assert d.best.part_count == 2 and d.best.source == "cover"
    assert min(p.pyramidality for p in d.best.parts) >= 0.9
    _stages_alive(d)


def test_batched_deficit_is_the_single_mask_deficit():
    """``masks_deficit`` (one pass over a batch, as interface tuning uses it) gives each mask's
    eq.-4 deficit exactly as ``raster_measures`` does one at a time, in 2D and 3D."""
    from slicerplug.decompose.pyramidality import masks_deficit, raster_measures
    from slicerplug.geometry.grid import direction_grid

    rng = np.random.default_rng(3)
    for shape in (shape_from_polygon(shapely.box(0, 0, 20, 9).union(shapely.box(6, 9, 11, 25))),
                  shape_from_mesh(synthetic.mushroom_mesh())):
        grid = pl.shape_grid(shape, 3000)
        for up in rng.normal(size=(3, grid.dim)):
            dg = direction_grid(grid, up / np.linalg.norm(up))
            h = grid.samples @ rng.normal(size=grid.dim)
            masks = np.stack([h < q for q in np.quantile(h, [0.0, 0.2, 0.5, 0.9])] + [rng.random(grid.n) < 0.5])
            want = [raster_measures(dg, m)[1] for m in masks]
            assert masks_deficit(dg, masks).tolist() == want
            assert sum(want) > 0


def test_covers_alone_3d_cross_exports_pyramidal_parts(tmp_path):
    """The 3D 2PD cross of the benchmark (case 19: a post through a bar, randomly placed): its 2-part
    cover must hold as exported parts, each of exact pyramidality >= 0.9 along its print +z (the 2PD
    criterion). The cut snapped onto the bar's slanted top face kept its own normal, 1e-7 rad off the
    face's (a base direction merged from face normals), so it shaved a 2 µm wedge of the bar off onto
    the post, which then stood on it 13 mm above its bed (exact pyramidality 0.50); a normal that differs
    from the face's by rounding now takes the face's (snapping.FaceSnapper.plane)."""
    import trimesh

    from slicerplug.app import write_result

    geom, truth = synthetic.random_2pd(np.random.default_rng(1019), dimension=3)
    assert truth.family == "cross"
    d = decompose(shape_from_mesh(geom), Params(seed=0, planar_cuts=0, bsp=False))
    assert d.best.part_count == 2 and d.best.source == "cover"
    doc = write_result(d, tmp_path, params=Params(), connectors="none", picture=False, rank=None).to_summary()
    vols = []
    for p in doc["parts"]:
        m = trimesh.load(tmp_path / p["file"], force="mesh")
        assert synthetic.pyramidality(m, [0, 0, 1]) >= 0.9, p["file"]
        vols.append(m.volume)
    assert sum(vols) == pytest.approx(geom.volume, rel=5e-3)
