"""Decomposition engine: stage unit tests with known answers and end-to-end ground truth."""
from __future__ import annotations

import json

import numpy as np
import pytest
import shapely
import shapely.affinity as aff

from slicerplug.testing import synthetic
from slicerplug.cli import main
from slicerplug.decompose.capacity import column_runs, direction_bases
from slicerplug.decompose.cover import solve_covers
from slicerplug.decompose.pipeline import Params, decompose
from slicerplug.decompose.voting import _segmented_vote, form_cells, sharpen
from slicerplug.geometry.grid import base_grid, direction_grid, rasterize_polygon, voxelize_mesh
from slicerplug.input.shape import shape_from_mesh, shape_from_polygon
from slicerplug.result.summary import part_polygons


def i_beam(angle_deg: float = 0.0, shift=(0.0, 0.0)):
    p = shapely.union_all([shapely.box(-1, 0, 1, 8), shapely.box(-4, 8, 4, 10), shapely.box(-4, -2, 4, 0)])
    return aff.translate(aff.rotate(p, angle_deg, origin=(0, 0)), *shift)


# ---------------------------------------------------------------- grids


def test_voxelize_box_volume_and_rotation():
    import trimesh

    m = trimesh.creation.box((10, 20, 5))
    m.apply_transform(trimesh.transformations.rotation_matrix(0.4, [1, 2, 3]))
    occ, _ = voxelize_mesh(m.vertices, m.faces, 0.25)
    assert occ.sum() * 0.25**3 == pytest.approx(1000.0, rel=0.01)


def test_voxelize_agrees_with_an_independent_point_in_mesh_test():
    """Every voxel centre of a non-convex mesh (a torus with a box through it, randomly turned and moved)
    is inside exactly when the test oracle's own ray parity says so."""
    import trimesh

    from slicerplug.testing.containment import points_inside

    m = trimesh.boolean.union([trimesh.creation.torus(12.0, 4.0), trimesh.creation.box((6.0, 30.0, 6.0))],
                              engine="manifold")
    rng = np.random.default_rng(11)
    for _ in range(3):
        t = trimesh.transformations.random_rotation_matrix(rng.random(3))
        t[:3, 3] = rng.uniform(-50.0, 50.0, 3)
        mm = m.copy()
        mm.apply_transform(t)
        occ, origin = voxelize_mesh(mm.vertices, mm.faces, 0.7)
        idx = np.indices(occ.shape).reshape(3, -1).T
        inside = points_inside(mm.vertices, mm.faces, origin + 0.7 * idx)
        assert occ.sum() > 1000
        assert np.array_equal(occ.ravel(), inside)


def test_rasterize_polygon_with_hole_area():
    p = shapely.Point(0, 0).buffer(10, 64).difference(shapely.Point(3, 0).buffer(3, 64))
    occ, _ = rasterize_polygon(p, 0.1)
    assert occ.sum() * 0.01 == pytest.approx(p.area, rel=0.005)


def test_direction_grid_keeps_every_sample():
    occ, origin = rasterize_polygon(i_beam(17), 0.1)
    g = base_grid(occ, origin, 0.1)
    dg = direction_grid(g, np.array([0.3, 0.954]))
    assert (dg.cell_sample.ravel()[dg.sample_cell] >= 0).all()
    # the rotated raster has about as many cells as samples (no holes, no doubling)
    assert dg.occ.sum() == pytest.approx(g.n, rel=0.03)


# ---------------------------------------------------------------- §4.1


def test_remainder_components_count_the_big_regions_left_by_each_run_set():
    """capacity._remainder_components against a direct count (the run graph minus each set's runs, one
    connected_components each), in one chunk and in chunks of a few copies."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    from slicerplug.decompose import capacity as cap

    rng = np.random.default_rng(2)
    for _ in range(12):
        nr = int(rng.integers(8, 60))
        edges = np.unique(np.sort(rng.integers(0, nr, size=(int(rng.integers(nr, 3 * nr)), 2)), axis=1), axis=0)
        edges = edges[edges[:, 0] != edges[:, 1]]
        run_len = rng.integers(1, 6, nr).astype(float)
        sets = [np.unique(rng.integers(0, nr, int(rng.integers(1, 6)))) for _ in range(int(rng.integers(1, 9)))]
        p_run = np.concatenate(sets)
        n_runs_in = np.array([len(x) for x in sets])
        starts = np.concatenate([[0], np.cumsum(n_runs_in)[:-1]])
        first = np.arange(len(sets))
        min_cells = float(rng.integers(2, 12))
        want = []
        for x in sets:
            alive = np.ones(nr, dtype=bool)
            alive[x] = False
            e = edges[alive[edges[:, 0]] & alive[edges[:, 1]]]
            g = coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(nr, nr))
            _, comp = connected_components(g, directed=False)
            size = np.bincount(comp[alive], weights=run_len[alive], minlength=comp.max() + 1)
            want.append(int((size >= min_cells).sum()))
        for chunk in (10**6, 2 * nr):  # one chunk; two copies per chunk
            got = cap._remainder_components(first, starts, n_runs_in, p_run, edges, run_len, nr, min_cells,
                                            chunk_nodes=chunk)
            assert got.tolist() == want


def test_capacity_of_t_shape_bases():
    """Upright T (stem 2x6 under a 8x2 bar) along +y: stem bases cut off the two wings (part# = 4)."""
    occ, origin = rasterize_polygon(shapely.union(shapely.box(-1, 0, 1, 6), shapely.box(-4, 6, 4, 8)), 0.25)
    g = base_grid(occ, origin, 0.25)
    dg = direction_grid(g, np.array([0.0, 1.0]))
    b = direction_bases(dg)
    stem = (b.base_row > b.base_row.min() + 2) & (b.pam < 0.7 * b.pam.max())
    bar = b.pam >= 0.99 * b.pam.max()
    assert stem.any() and bar.any()
    assert set(b.part_count[stem]) == {4}  # up part + down part + two wings
    assert set(b.part_count[bar]) <= {1, 2}
    # pam of a stem base = the stem columns' full runs (stem + the bar above it) = 2 x 8 area
    assert b.pam[stem].max() * 0.25**2 == pytest.approx(16.0, rel=0.05)


def test_column_runs():
    occ = np.array([[1, 0], [1, 1], [0, 1], [1, 1]], dtype=bool)
    runs, bottom, top = column_runs(occ)
    assert len(bottom) == 3
    assert sorted(zip(bottom.tolist(), top.tolist())) == [(0, 1), (1, 3), (3, 3)]


def test_median_rule_for_tied_bases():
    """A run with a slab of 5 equal top-capacity bases at rows 0..4, then lower ones above."""
    rank = np.array([5, 5, 5, 5, 5, 1, 1, 1])
    run = np.zeros(8, dtype=int)
    height = np.arange(8)
    votes = _segmented_vote(run, rank, height, 10)
    # rows 0..2 are not above the slab median (row 2): they vote the lowest base (row 0);
    # rows 3..4 lie above it and vote the median; points above the slab vote the median as well
    assert votes.tolist() == [0, 0, 0, 2, 2, 2, 2, 2]


def test_sharpen_drops_even_directions_and_weak_bases():
    n = 1000
    rng = np.random.default_rng(0)
    concentrated = np.where(rng.random(n) < 0.6, 0, 1)  # direction 0: two strong bases...
    concentrated[:5] = 7  # ...and a weak one
    even = rng.integers(0, 400, size=n)  # direction 1: spread evenly over 400 bases
    votes = np.stack([concentrated, concentrated, even, even], axis=1)
    for directions in (1, None):  # the kept-direction budget and the paper's literal variance test
        out = sharpen(votes, np.array([8, 400]), n_samples=n, directions=directions)
        assert (out[:, 2:] == -1).all()
        assert (out[:5, :2] == -1).all() and (out[5:, :2] >= 0).all()
        cell, cells = form_cells(out)
        assert len(cells) == 3 and len(cell) == n  # base 0, base 1, and the dropped (all -1) samples


def test_cells_are_the_distinct_vote_rows_in_lexicographic_order(monkeypatch):
    """form_cells equals np.unique(votes, axis=0, return_inverse=True), by hash or, where rows collide on
    their hash, by the fallback; a non-integer or 1-D matrix is refused."""
    from slicerplug.decompose import voting

    rng = np.random.default_rng(3)
    for n, w, k in [(1, 1, 1), (50, 4, 3), (2000, 36, 200), (3000, 72, 900)]:
        votes = rng.integers(-1, 30, size=(k, w))[rng.integers(0, k, n)]
        want_votes, want_cell = np.unique(votes, axis=0, return_inverse=True)
        for hashed in (True, False):
            if not hashed:  # every row on one hash: the collision path
                monkeypatch.setattr(voting, "_row_hash", lambda v: np.zeros(len(v), dtype=np.int64))
            cell, cells = form_cells(votes)
            assert np.array_equal(cells, want_votes) and np.array_equal(cell, want_cell.ravel())
            assert np.array_equal(cells[cell], votes)
        monkeypatch.undo()
    with pytest.raises(ValueError, match="integer"):
        form_cells(np.zeros((3, 2)))
    with pytest.raises(ValueError, match="shape"):
        form_cells(np.zeros(3, dtype=int))


# ---------------------------------------------------------------- §4.4


def test_cp_sat_exact_cover_picks_least_waste():
    # blocks 0..3; candidates: singles (waste 5 each), {0,1} waste 1, {2,3} waste 1, {1,2} waste 0
    members = np.array([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1],
                        [1, 1, 0, 0], [0, 0, 1, 1], [0, 1, 1, 0]], dtype=bool)
    waste = np.array([5, 5, 5, 5, 1, 1, 0])
    covers = {c.part_count: c for c in solve_covers(members, waste, max_parts=4)}
    assert set(covers) == {2, 3, 4}
    assert sorted(covers[2].chosen.tolist()) == [4, 5] and covers[2].waste == 2
    assert covers[3].waste == 10  # {1,2} + two singles
    overlap = {c.part_count: c for c in solve_covers(members, waste, max_parts=4, mode="overlap")}
    assert overlap[2].waste == 2


def test_fewest_parts_by_bitmasks_agrees_with_cp_sat():
    """The one-or-two-part shortcut of the fewest-parts solve gives CP-SAT's answer on random instances
    (connected-looking unions of 6-14 blocks), exact and overlapping."""
    from slicerplug.decompose import cover as cv

    rng = np.random.default_rng(11)
    hits = 0
    for trial in range(60):
        B = int(rng.integers(6, 15))
        members = rng.random((int(rng.integers(5, 80)), B)) < rng.uniform(0.2, 0.7)
        members = np.concatenate([members, np.eye(B, dtype=bool)])  # singles: a cover always exists
        if trial % 3 == 0:  # plant a complementary pair
            a = rng.random(B) < 0.5
            members = np.concatenate([members, a[None], ~a[None]])
        by_block = [np.flatnonzero(members[:, b]) for b in range(B)]
        for mode in (cv.CoverMode.EXACT, cv.CoverMode.OVERLAP):
            small = cv._one_or_two(by_block, len(members), mode)
            model, x = cv._cover_model(by_block, len(members), mode)
            model.Minimize(sum(x))
            solver, status = cv._solve(model, time_limit_s=10.0, seed=0)
            best = round(solver.ObjectiveValue())
            if best <= 2:
                hits += 1
                assert small is not None and small[0] == best
                chosen = members[small[1].astype(bool)]
                cover = chosen.sum(axis=0)
                assert (cover == 1).all() if mode is cv.CoverMode.EXACT else (cover >= 1).all()
            else:
                assert small is None
    assert hits >= 20


def test_split_hint_is_a_cover_with_one_part_more_at_the_least_added_waste():
    """The hint for part count l + 1: one chosen part replaced by two disjoint candidates whose union it
    is, the pair that adds the least waste (checked against every pair); None when no chosen part splits."""
    from itertools import combinations

    from slicerplug.decompose import cover as cv

    rng = np.random.default_rng(5)
    checked = 0
    for _ in range(40):
        B = int(rng.integers(4, 10))
        members = np.concatenate([rng.random((int(rng.integers(5, 40)), B)) < 0.4, np.eye(B, dtype=bool)])
        members = members[members.any(axis=1)]
        waste = rng.integers(0, 50, len(members))
        by_block = [np.flatnonzero(members[:, b]) for b in range(B)]
        covers = cv.solve_covers(members, waste, max_parts=B)
        bits = cv._block_bits(by_block, len(members))
        for cover in covers:
            hint = cv._split_hint(cover.chosen, bits, waste)
            splits = [int(waste[a] + waste[b] - waste[c]) for c in cover.chosen
                      for a, b in combinations(range(len(members)), 2)
                      if not (members[a] & members[b]).any() and (members[a] | members[b] == members[c]).all()]
            if not splits:
                assert hint is None
                continue
            checked += 1
            assert hint.sum() == cover.part_count + 1
            assert (members[hint.astype(bool)].sum(axis=0) == 1).all()  # an exact cover
            assert int(waste[hint.astype(bool)].sum()) - cover.waste == min(splits)
    assert checked >= 30


def test_cp_sat_covers_are_optimal_per_part_count():
    """Each cover solve_covers returns is the least-waste exact cover with that many parts (every subset
    of candidates enumerated), and a part count it skips has none, whatever cover each solve started from."""
    from itertools import combinations

    rng = np.random.default_rng(8)
    for _ in range(25):
        B = int(rng.integers(3, 8))
        members = np.concatenate([rng.random((int(rng.integers(4, 16)), B)) < 0.45, np.eye(B, dtype=bool)])
        members = members[members.any(axis=1)]
        waste = rng.integers(0, 30, len(members))
        got = {c.part_count: c.waste for c in solve_covers(members, waste, max_parts=B)}
        best = {}
        for k in range(1, B + 1):
            for combo in combinations(range(len(members)), k):
                if (members[list(combo)].sum(axis=0) == 1).all():
                    best[k] = min(best.get(k, np.inf), int(waste[list(combo)].sum()))
        for k, w in got.items():
            assert best[k] == w
        stop = min((k for k, w in got.items() if w == 0), default=B)  # a waste-free cover ends the loop
        assert {k for k in best if k <= stop} == set(got)


def test_cover_mode_error_lists_choices():
    with pytest.raises(ValueError, match="exact"):
        solve_covers(np.ones((1, 1), bool), np.zeros(1), max_parts=1, mode="fuzzy")


# ---------------------------------------------------------------- end to end


def _check_parts(poly, d, sol, *, min_pym=0.9):
    polys = part_polygons(d, sol)
    union = shapely.union_all(polys)
    assert union.area == pytest.approx(poly.area, rel=0.01)
    for i in range(len(polys)):
        for j in range(i + 1, len(polys)):
            assert polys[i].intersection(polys[j]).area < 0.005 * poly.area
    for pg, part in zip(polys, sol.parts):
        assert synthetic.pyramidality(pg, part.up) >= min_pym
    return polys


@pytest.mark.parametrize("angle", [31.0, 203.0])
def test_i_beam_two_parts_at_random_angle(angle):
    poly = i_beam(angle, shift=(12.0, -5.0))
    d = decompose(shape_from_polygon(poly), Params(samples=3000))
    assert d.whole_pyramidality < 0.9
    assert d.best.part_count == 2
    _check_parts(poly, d, d.best)
    assert d.best.saving > 0.8
    assert {a.part_count for a in d.alternatives} >= {2}


def test_invariance_under_rigid_motion():
    """Same part count, saving and fine-grid pyramidality after a rigid motion.

    Mirror-symmetric shapes such as this I-beam have several exact 2-part decompositions (across the
    web, or lengthwise into two channels), and the grid of a rotated copy can tip the tie either way;
    the outcome, not the particular tie, is what must not change.
    """
    base = i_beam(0.0)
    moved = aff.translate(aff.rotate(base, 57.0, origin=(0, 0)), 100.0, 40.0)
    d0 = decompose(shape_from_polygon(base), Params(samples=3000))
    d1 = decompose(shape_from_polygon(moved), Params(samples=3000))
    assert d0.best.part_count == d1.best.part_count == 2
    assert d0.best.saving == pytest.approx(d1.best.saving, abs=0.03)
    _check_parts(moved, d1, d1.best)
    _check_parts(base, d0, d0.best)


def test_pyramidal_shape_stays_whole():
    d = decompose(shape_from_polygon(shapely.Polygon([(0, 0), (10, 0), (7, 6), (2, 6)])), Params(samples=2000))
    assert d.best.part_count == 1 and d.best.saving == 0.0
    assert d.whole_pyramidality > 0.95


def test_same_seed_same_result():
    poly = i_beam(12.0)
    a = decompose(shape_from_polygon(poly), Params(samples=2000, seed=3))
    b = decompose(shape_from_polygon(poly), Params(samples=2000, seed=3))
    assert [s.part_count for s in a.alternatives] == [s.part_count for s in b.alternatives]
    assert np.array_equal(a.best.labels, b.best.labels)


def test_greedy_baseline_covers_the_shape():
    poly = i_beam(31.0)
    d = decompose(shape_from_polygon(poly), Params(samples=2000, method="greedy"))
    sol = d.best
    assert sol.part_count >= 2 and (sol.labels >= 0).all()
    polys = part_polygons(d, sol)
    assert shapely.union_all(polys).area == pytest.approx(poly.area, rel=0.01)


def test_3d_mushroom_two_parts():
    mesh = synthetic.mushroom_mesh()
    rng = np.random.default_rng(5)
    mesh.apply_transform(np.block([[synthetic.random_rotation(rng, 3), np.array([[3.0], [-7.0], [11.0]])],
                                   [np.zeros((1, 3)), np.ones((1, 1))]]))
    d = decompose(shape_from_mesh(mesh), Params(samples=8000))  # 3D needs a finer grid than 2D
    assert d.whole_pyramidality < 0.95
    assert d.best.part_count == 2
    assert min(p.pyramidality for p in d.best.parts) >= 0.9
    assert sum(p.size for p in d.best.parts) == pytest.approx(mesh.volume, rel=0.05)


# ---------------------------------------------------------------- CLI


def test_cli_decompose_2d_writes_contract(tmp_path):
    src = tmp_path / "ibeam.wkt"
    src.write_text(i_beam(31.0).wkt)
    out = tmp_path / "out"
    assert main(["decompose", str(src), "-o", str(out), "--samples", "2000", "--quiet"]) == 0
    doc = json.loads((out / "summary.json").read_text())
    assert doc["schema"] == "slicerplug.decomposition/1"
    assert doc["dimension"] == 2 and doc["part_count"] == 2
    for key in ("estimated_saving", "pd_score", "alternatives", "counts", "timing_s"):
        assert key in doc
    for p in doc["parts"]:
        assert shapely.from_wkt(p["polygon_wkt"]).area > 0
        assert abs(np.linalg.norm(p["up"]) - 1) < 1e-6
    assert (out / "decomposition.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize("content, problem", [(b"", "empty"), (b"POLYGON ((0 0, 1 0, 0 0))", "")])
def test_cli_bad_input_exit_2(tmp_path, capsys, content, problem):
    src = tmp_path / "bad.wkt"
    src.write_bytes(content)
    out = tmp_path / "out"
    assert main(["decompose", str(src), "-o", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "bad.wkt" in err[0] and problem in err[0].lower()
    assert not (out / "summary.json").exists()


def test_cli_missing_file_exit_2(tmp_path, capsys):
    assert main(["decompose", str(tmp_path / "nope.stl"), "-o", str(tmp_path / "o"), "--quiet"]) == 2
    assert "nope.stl" in capsys.readouterr().err


def test_cli_bad_option_lists_choices(tmp_path, capsys):
    src = tmp_path / "ibeam.wkt"
    src.write_text(i_beam().wkt)
    assert main(["decompose", str(src), "-o", str(tmp_path / "o"), "--method", "magic", "--quiet"]) == 2
    assert "greedy" in capsys.readouterr().err
