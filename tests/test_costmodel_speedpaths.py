"""The cost model's fast raster paths against straightforward reference implementations (bitwise equal):
dilation (shifted ORs vs scipy running maxima), in-plane components (row runs vs ``ndimage.label``), the
solid-layer mask (slab ANDs vs column run lengths), grid snapping."""
from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage

from costmodel.mesh import layerops, material, support


def _reference_dilate(mask: np.ndarray, radius_px: float) -> np.ndarray:
    """The original ``dilate_layers``: three rectangles, each a pair of scipy running maxima on uint8."""
    if radius_px < 0.5:
        return mask.copy()
    r = int(np.floor(radius_px))
    if r <= 1:
        out = mask.copy()
        out[:, 1:, :] |= mask[:, :-1, :]
        out[:, :-1, :] |= mask[:, 1:, :]
        out[:, :, 1:] |= mask[:, :, :-1]
        out[:, :, :-1] |= mask[:, :, 1:]
        return out
    m = mask.view(np.uint8)
    out = np.zeros_like(mask)
    s = int(np.floor(radius_px / np.sqrt(2.0)))
    w = int(np.floor(np.sqrt(max(radius_px * radius_px - r * r, 0.0))))
    for ry, rx in ((w, r), (r, w), (s, s)):
        t = ndimage.maximum_filter1d(m, size=2 * rx + 1, axis=2) if rx else m
        t = ndimage.maximum_filter1d(t, size=2 * ry + 1, axis=1) if ry else t
        out |= t.view(bool)
    return out


def _reference_islands(mask: np.ndarray, diagonal: bool) -> np.ndarray:
    structure = np.zeros((3, 3, 3), dtype=bool)
    structure[1] = ndimage.generate_binary_structure(2, 2 if diagonal else 1)
    labels, n = ndimage.label(mask, structure=structure)
    if not n:
        return np.zeros(mask.shape[0])
    top = np.maximum.accumulate(labels.reshape(mask.shape[0], -1).max(axis=1))
    return np.diff(top, prepend=0).astype(np.float64)


def _reference_solid(occ, n_top, n_bottom, small_area_px, band_px):
    """The original ``_solid_mask`` (int16 column run lengths, ``ndimage.label`` regions)."""
    n_layers = occ.shape[0]
    up = np.zeros(occ.shape, dtype=np.int16)
    down = np.zeros(occ.shape, dtype=np.int16)
    run = np.zeros(occ.shape[1:], dtype=np.int16)
    for k in range(n_layers - 1, -1, -1):
        run = np.where(occ[k], run + 1, 0).astype(np.int16)
        up[k] = run
    run = np.zeros(occ.shape[1:], dtype=np.int16)
    for k in range(n_layers):
        run = np.where(occ[k], run + 1, 0).astype(np.int16)
        down[k] = run
    interior = occ & ~_reference_dilate(~occ, band_px) if band_px >= 0.5 else occ
    solid = occ & ((up <= n_top) | (down <= n_bottom))
    top = occ & (up == 1)
    structure = np.zeros((3, 3, 3), dtype=bool)
    structure[1] = ndimage.generate_binary_structure(2, 1)
    if small_area_px > 0 and interior.any():
        ilabels, n_in = ndimage.label(interior, structure=structure)
        small = np.bincount(ilabels.ravel(), minlength=n_in + 1) < small_area_px
        small[0] = False
        solid |= small[ilabels]
    return solid, top, _reference_islands(occ, False)


def _random_masks(seed: int, count: int):
    rng = np.random.default_rng(seed)
    for _ in range(count):
        shape = (int(rng.integers(1, 6)), int(rng.integers(1, 40)), int(rng.integers(1, 40)))
        density = rng.choice([0.0, 0.003, 0.03, 0.2, 0.5, 0.8, 0.97])
        mask = rng.random(shape) < density
        if rng.random() < 0.3:  # blobs, not just noise
            mask = ndimage.binary_dilation(mask, iterations=int(rng.integers(1, 4)))
        yield rng, mask


@pytest.mark.parametrize("radius_px", [0.2, 0.5, 0.99, 1.0, 1.5, 1.99, 2.0, 2.4, 2.77, 3.0, 3.5, 4.6, 5.0, 7.3,
                                       9.2, 12.5, 20.0, 45.0])
def test_fast_dilation_equals_scipy_reference(radius_px):
    for _rng, mask in _random_masks(int(radius_px * 100), 25):
        got = layerops.dilate_layers(mask, radius_px)
        ref = _reference_dilate(mask, radius_px)
        assert got.dtype == ref.dtype and got.shape == ref.shape
        assert np.array_equal(got, ref)
        assert np.array_equal(layerops.dilate_layers(~mask, radius_px), _reference_dilate(~mask, radius_px))


@pytest.mark.parametrize("half", [1, 2, 3, 6])
def test_square_dilation_equals_scipy_reference(half):
    """``square=True`` (the support model's layer difference): a (2 half + 1)^2 square, no disk."""
    for _rng, mask in _random_masks(half, 12):
        ref = ndimage.maximum_filter(mask.view(np.uint8), size=(1, 2 * half + 1, 2 * half + 1),
                                     mode="constant").view(bool)
        assert np.array_equal(layerops.dilate_layers(mask, half + 0.7, square=True), ref)


def test_fast_dilation_many_layer_groups(monkeypatch):
    """Layers are processed in groups sized by _BLOCK_VOXELS: group edges must not leak."""
    monkeypatch.setattr(layerops, "_BLOCK_VOXELS", 700)
    for _rng, mask in _random_masks(7, 30):
        for radius_px in (1.2, 2.4, 6.1):
            assert np.array_equal(layerops.dilate_layers(mask, radius_px), _reference_dilate(mask, radius_px))


def test_components_equal_ndimage_label():
    for rng, mask in _random_masks(11, 120):
        for diagonal in (False, True):
            assert np.array_equal(layerops.islands_per_layer(mask, diagonal=diagonal),
                                  _reference_islands(mask, diagonal))
            structure = np.zeros((3, 3, 3), dtype=bool)
            structure[1] = ndimage.generate_binary_structure(2, 2 if diagonal else 1)
            labels, n = ndimage.label(mask, structure=structure)
            start, length, layer, label, n_runs = layerops.plane_components(mask, diagonal=diagonal)
            assert n_runs == n
            assert np.array_equal(np.sort(np.bincount(labels.ravel())[1:]),
                                  np.sort(np.bincount(label, weights=length, minlength=n).astype(np.int64)))
            # every run lies in one ndimage component, and runs of one component share it
            flat = labels.reshape(-1)
            assert np.array_equal(layer, start // (mask.shape[1] * mask.shape[2]))
            assert len(np.unique(np.c_[label, flat[start]], axis=0)) == n


def test_solid_mask_equals_column_run_reference():
    for rng, occ in _random_masks(13, 120):
        args = (int(rng.integers(0, 7)), int(rng.integers(0, 7)), float(rng.choice([0.0, 2.0, 5.0, 40.0])),
                float(rng.choice([0.0, 0.6, 1.4, 2.3])))
        got = material._solid_mask(occ, *args)
        ref = _reference_solid(occ, *args)
        for g, r in zip(got, ref):
            assert g.dtype == r.dtype and np.array_equal(g, r), args


def _reference_bridged(over: np.ndarray, occ: np.ndarray) -> np.ndarray:
    """The original per-layer ``bridged`` (padded row runs, ``ndimage.label`` per layer)."""
    def anchored_runs(o, anchor):
        ny, nx = o.shape
        pad = np.zeros((ny, nx + 2), dtype=bool)
        pad[:, 1:-1] = o
        apad = np.zeros((ny, nx + 2), dtype=bool)
        apad[:, 1:-1] = anchor
        d = np.diff(pad.astype(np.int8), axis=1)
        rs, cs = np.nonzero(d == 1)
        re_, ce = np.nonzero(d == -1)
        ok = apad[rs, cs] & apad[re_, ce + 1]
        out = np.zeros(ny * (nx + 2) + 1, dtype=np.int32)
        np.add.at(out, rs[ok] * (nx + 2) + cs[ok] + 1, 1)
        np.add.at(out, re_[ok] * (nx + 2) + ce[ok] + 1, -1)
        return (np.cumsum(out[:-1]).reshape(ny, nx + 2)[:, 1:-1] > 0) & o

    out = np.zeros_like(over)
    for k in np.nonzero(over.any(axis=(1, 2)))[0]:
        if k == 0:
            continue
        o = over[k]
        anchor = occ[k - 1] & occ[k]
        bx = anchored_runs(o, anchor)
        by = anchored_runs(o.T, anchor.T).T
        labels, n = ndimage.label(o, structure=ndimage.generate_binary_structure(2, 2))
        cx = np.bincount(labels[bx], minlength=n + 1)
        cy = np.bincount(labels[by], minlength=n + 1)
        out[k] = np.where((cx >= cy)[labels], bx, by) & (labels > 0)
    return out


def test_bridged_equals_per_layer_reference():
    for rng, over in _random_masks(17, 150):
        occ = rng.random(over.shape) < rng.choice([0.2, 0.5, 0.8, 1.0])
        assert np.array_equal(support.bridged(over, occ), _reference_bridged(over, occ))


def test_segments_any_equals_reduceat():
    for rng, mask in _random_masks(19, 60):
        for axis in (1, 2):
            n = mask.shape[axis]
            starts = np.flatnonzero(np.r_[True, rng.random(n - 1) < rng.choice([0.1, 0.4, 1.0])])
            assert np.array_equal(support._segments_any(mask, starts, n, axis),
                                  np.logical_or.reduceat(mask, starts, axis=axis))


def test_layer_counts_and_windows():
    for rng, mask in _random_masks(23, 60):
        assert np.array_equal(layerops.layer_counts(mask), mask.sum(axis=(1, 2)))
        lo = int(rng.integers(-4, 4))
        hi = lo + int(rng.integers(-1, 4))
        n_out = int(rng.integers(0, mask.shape[0] + 1))
        ref = np.zeros((n_out,) + mask.shape[1:], dtype=bool)
        for j in range(n_out):
            for t in range(lo, hi + 1):
                if 0 <= j + t < mask.shape[0]:
                    ref[j] |= mask[j + t]
        assert np.array_equal(support._layer_window_any(mask, lo, hi, n_out), ref)


@pytest.mark.parametrize("most", [3, 200, 40000])
def test_winding_occupancy_equals_dense_int32_cumsum(most):
    """Narrow accumulators (int8 / int16 / int32 by the most crossings of a column) give the int32 answer."""
    from costmodel.mesh.slicer import _winding_occupancy

    rng = np.random.default_rng(most)
    n_layers, n_pix = 7, 5
    n = most * 3
    flat = rng.integers(0, (n_layers + 1) * n_pix, n)
    flat[:most] = 2 * n_pix + 3  # one column with `most` crossings at one cell
    for bias in (0.5, 0.9, 0.1):  # mostly entering, mixed, mostly leaving (flipped volume)
        sign = np.where(rng.random(n) < bias, 1, -1).astype(np.int8)
        winding = np.zeros((n_layers + 1) * n_pix, dtype=np.int32)
        np.add.at(winding, flat, sign.astype(np.int32))
        occupied = np.cumsum(winding.reshape(n_layers + 1, n_pix)[:n_layers], axis=0, dtype=np.int32)
        if occupied.sum(dtype=np.int64) < 0:
            occupied = -occupied
        half = n // 2  # crossings arrive in chunks
        got = _winding_occupancy([(flat[:half], sign[:half]), (flat[half:], sign[half:])], n_layers, n_pix)
        assert np.array_equal(got, (occupied > 0).reshape(-1))


def test_row_spans_hold_every_inside_pixel():
    """The rasteriser scans per-row spans instead of whole bounding boxes: the crossings found must be
    the same as over the boxes (thin, flat-edged, grid-aligned and pixel-centred triangles included)."""
    from costmodel.mesh import slicer

    rng = np.random.default_rng(29)
    p = 0.25
    origin = np.array([-0.5, -0.5])
    for trial in range(40):
        n_tri = 200
        v = rng.random((3 * n_tri, 3)) * 20
        kind = trial % 4
        if kind == 1:  # slivers
            v[1::3, :2] = v[0::3, :2] + rng.normal(0, 1e-3, (n_tri, 2))
        elif kind == 2:  # on the pixel-centre grid: horizontal / vertical edges, vertices on centres
            v[:, :2] = origin + np.round((v[:, :2] - origin) / p) * p
        elif kind == 3:  # long and thin diagonals
            v[1::3, :2] = v[0::3, :2] + rng.normal(0, 8, (n_tri, 2))
            v[2::3, :2] = v[0::3, :2] + 0.3 * (v[1::3, :2] - v[0::3, :2]) + rng.normal(0, 0.05, (n_tri, 2))
        f = np.arange(3 * n_tri).reshape(n_tri, 3)
        tri = v[f]
        i0 = np.ceil((tri[:, :, :2].min(axis=1) - origin) / p).astype(np.int64)
        i1 = np.floor((tri[:, :, :2].max(axis=1) - origin) / p).astype(np.int64)
        nx = int(i1[:, 0].max()) + 2
        n_pix = nx * (int(i1[:, 1].max()) + 2)
        mid_z = np.linspace(0.1, 20, 60)
        sign = np.where(rng.random(n_tri) < 0.5, 1, -1).astype(np.int8)
        steep = rng.random(n_tri) < 0.5
        terms = slicer._edge_terms(v, f, tri)
        # whole bounding-box rows
        wy = np.maximum(i1[:, 1] - i0[:, 1] + 1, 0)
        wx = np.maximum(i1[:, 0] - i0[:, 0] + 1, 0)
        box_tri = np.repeat(np.arange(n_tri), wy)
        box_iy = np.repeat(i0[:, 1], wy) + (np.arange(wy.sum()) - np.repeat(np.cumsum(wy) - wy, wy))
        results = []
        for rows in ((box_tri, box_iy, i0[box_tri, 0], wx[box_tri]), slicer._row_spans(tri, i0, i1, origin, p)):
            over = np.zeros(61 * n_pix, dtype=bool)
            flat, s = slicer._scan_chunk(*rows, terms, tri, sign, steep, origin, p, nx, n_pix, mid_z, over)
            order = np.lexsort((s, flat))
            results.append((flat[order], s[order], over))
        assert len(results[0][0]) > 0
        for a, b in zip(*results):
            assert np.array_equal(a, b)


def test_support_volume_is_the_estimates_support():
    """costmodel.support_volume skips the material and the time, not a bit of the support."""
    import trimesh

    import costmodel

    cap = trimesh.creation.cylinder(radius=9.0, height=3.0)
    cap.apply_translation([0.0, 0.0, 12.0])
    stem = trimesh.creation.cylinder(radius=3.0, height=12.0)
    stem.apply_translation([0.0, 0.0, 6.0])
    mesh = trimesh.boolean.union([cap, stem], engine="manifold")  # a mushroom: its cap's underside needs support
    for up in ((0.0, 0.0, 1.0), (0.0, 0.0, -1.0), (0.6, 0.0, 0.8), (1.0, 0.0, 0.0)):
        full = costmodel.estimate(mesh, "prusa-mk4-pla", up=up).support_volume_mm3
        assert costmodel.support_volume(mesh, "prusa-mk4-pla", up=up) == full
    assert costmodel.support_volume(mesh, "prusa-mk4-pla", up=(0.0, 0.0, 1.0)) > 100.0
    coarse = costmodel.support_volume(mesh, "prusa-mk4-pla", up=(0.0, 0.0, 1.0), pixel_mm=0.5)
    assert coarse == pytest.approx(costmodel.support_volume(mesh, "prusa-mk4-pla", up=(0.0, 0.0, 1.0)), rel=0.15)
    with pytest.raises(ValueError, match="pixel_mm"):
        costmodel.support_volume(mesh, "prusa-mk4-pla", up=(0.0, 0.0, 1.0), pixel_mm=0.0)
