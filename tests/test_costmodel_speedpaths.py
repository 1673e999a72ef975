"""The cost model's fast raster paths against straightforward reference implementations (bitwise equal):
dilation (shifted ORs vs scipy running maxima), in-plane components (row runs vs ``ndimage.label``), the
solid-layer mask (slab ANDs vs column run lengths), grid snapping."""
from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage

from costmodel.mesh import material, support


def _reference_dilate(mask: np.ndarray, radius_px: float) -> np.ndarray:
    """The original ``_dilate_layers``: three rectangles, each a pair of scipy running maxima on uint8."""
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
        got = support._dilate_layers(mask, radius_px)
        ref = _reference_dilate(mask, radius_px)
        assert got.dtype == ref.dtype and got.shape == ref.shape
        assert np.array_equal(got, ref)
        assert np.array_equal(support._dilate_layers(~mask, radius_px), _reference_dilate(~mask, radius_px))


def test_fast_dilation_many_layer_groups(monkeypatch):
    """Layers are processed in groups sized by _BLOCK_VOXELS: group edges must not leak."""
    monkeypatch.setattr(support, "_BLOCK_VOXELS", 700)
    for _rng, mask in _random_masks(7, 30):
        for radius_px in (1.2, 2.4, 6.1):
            assert np.array_equal(support._dilate_layers(mask, radius_px), _reference_dilate(mask, radius_px))


def test_components_equal_ndimage_label():
    for rng, mask in _random_masks(11, 120):
        for diagonal in (False, True):
            assert np.array_equal(support.islands_per_layer(mask, diagonal=diagonal),
                                  _reference_islands(mask, diagonal))
            structure = np.zeros((3, 3, 3), dtype=bool)
            structure[1] = ndimage.generate_binary_structure(2, 2 if diagonal else 1)
            labels, n = ndimage.label(mask, structure=structure)
            start, length, layer, label, n_runs = support.plane_components(mask, diagonal=diagonal)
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
