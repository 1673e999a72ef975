"""Support per layer from the slope profile, on the layer raster of :mod:`costmodel.mesh.slicer`.

Model (PrusaSlicer 2.5 semantics, "grid" style by default):

1. **Contact**: the first layer above a down-facing surface flatter than the threshold
   (``overhang`` of :class:`~costmodel.mesh.slicer.LayerRaster`), optionally grown by ``CONTACT_MARGIN_MM``
   into free space.
2. **Columns**: contacts are projected down layer by layer, leaving ``support_top_contact_mm`` of air
   under the model; a column ends where it meets the model (it is removed from the projection there)
   or on the bed; ``support_on_build_plate_only`` drops columns that end on the model.
3. **Clearances**: each support layer avoids the model grown by ``support_xy_gap_mm`` and, over model
   tops, ``support_bottom_contact_mm`` of air.
4. **Interfaces**: the ``support_interface_layers`` under each contact and the bottom interface layers
   over a landing are dense (``fs / (interface_spacing + fs)``); the rest is base support.
5. **Grid**: base support is snapped to the support line grid (cell = support spacing + line spacing),
   the way PrusaSlicer's grid style rasterises support islands, then trimmed again by the clearance;
   the first support layer is printed at ``FIRST_LAYER_DENSITY``; a sheath adds one line around base islands.

Volumes are plastic volumes (mm^3): extruded line volume = length x layer height x line spacing
(PrusaSlicer's ``Flow``), so a region of area A at density d costs ``A * h * d``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from costmodel.mesh.slicer import LayerRaster

CONTACT_MARGIN_MM = 1.5  # PrusaSlicer SUPPORT_MATERIAL_MARGIN: contacts grow this far into free space
FIRST_LAYER_DENSITY = 0.9  # PrusaSlicer raft_first_layer_density, used for the first support layer too
FIRST_LAYER_EXPANSION_MM = 3.0  # PrusaSlicer raft_first_layer_expansion, applied to the first support layer
GRID_SNAP = True  # grid style: snap base support to the line grid
GRID_MIN_COVERAGE = 0.0  # share of a grid cell that must be covered (0: any pixel, as PrusaSlicer grows to the grid)


@dataclass(frozen=True)
class SupportResult:
    """Support per layer.

    ``base_area_mm2``, ``interface_area_mm2``, ``volume_mm3``, ``sheath_mm`` : (n_layers,) float.
    ``footprint_mm2`` : support area on the bed (first layer). ``contact_area_mm2`` : model surface area
    resting on support (sum of contact regions).
    """

    base_area_mm2: np.ndarray
    interface_area_mm2: np.ndarray
    sheath_mm: np.ndarray
    volume_mm3: np.ndarray
    footprint_mm2: float
    contact_area_mm2: float
    path_mm: np.ndarray  # extruded line length per layer
    interface_path_mm: np.ndarray  # the part of path_mm in interface layers
    interface_volume_mm3: np.ndarray  # the part of volume_mm3 in interface layers
    islands: np.ndarray  # separate support regions per layer

    @property
    def total_volume_mm3(self) -> float:
        return float(self.volume_mm3.sum())

    @property
    def area_mm2(self) -> np.ndarray:
        return self.base_area_mm2 + self.interface_area_mm2


def flow_spacing_mm(width_mm: float, height_mm) -> np.ndarray:
    """PrusaSlicer ``Flow::spacing``: centre distance of touching lines, ``w - h (1 - pi/4)``."""
    return width_mm - np.asarray(height_mm) * (1.0 - np.pi / 4.0)


def estimate_support(raster: LayerRaster, profile) -> SupportResult:
    """Support of one placed object. raster : :class:`LayerRaster`; profile : PrinterProfile."""
    n_layers = raster.occupied.shape[0]
    if not profile.support_enabled or n_layers == 0:
        z = np.zeros(n_layers)
        return SupportResult(z, z.copy(), z.copy(), z.copy(), 0.0, 0.0, z.copy(), z.copy(), z.copy(), z.copy())
    return _support_impl(raster, profile)


def _disk(radius_px: float) -> np.ndarray:
    r = int(np.floor(radius_px))
    y, x = np.mgrid[-r:r + 1, -r:r + 1]
    return (x * x + y * y) <= radius_px * radius_px + 1e-9


def _dilate_layers(mask: np.ndarray, radius_px: float) -> np.ndarray:
    """Grow every layer of ``mask`` (L, ny, nx) by ~a disk of ``radius_px`` (in-plane only).

    The disk is approximated by the union of three rectangles (a wide, a tall and a square one
    inscribed in it), each a separable pair of running maxima -- O(voxels), whatever the radius.
    """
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


def _dilate_some(mask: np.ndarray, layers: np.ndarray, radius_px: float) -> np.ndarray:
    """Like :func:`_dilate_layers` but only on ``layers`` (indices); other layers stay empty."""
    out = np.zeros_like(mask)
    if len(layers):
        out[layers] = _dilate_layers(mask[layers], radius_px)
    return out


def _support_impl(r: LayerRaster, prof) -> SupportResult:
    occ, over = r.occupied, r.overhang
    p = r.pixel_mm
    n_layers, ny, nx = occ.shape
    h_nom = prof.layer_height_mm
    top_gap_mm = prof.support_top_contact_mm
    bot_gap_mm = prof.support_bottom_contact_mm or prof.support_top_contact_mm
    n_top_gap = int(np.ceil(top_gap_mm / h_nom - 1e-6))
    n_bot_gap = int(np.ceil(bot_gap_mm / h_nom - 1e-6))
    extra_top_mm = n_top_gap * h_nom - top_gap_mm  # the slicer fills this with a thinner contact layer
    extra_bot_mm = n_bot_gap * h_nom - bot_gap_mm
    n_int_top = max(int(prof.support_interface_layers), 0)
    n_int_bot = max(int(prof.support_bottom_interface_layers_effective), 0)
    clear = _dilate_layers(occ, prof.support_xy_gap_mm / p)
    # air over model tops
    for i in range(1, min(n_bot_gap, n_layers - 1) + 1):
        clear[i:] |= occ[:-i]
    if not prof.support_bridges and over.any():
        over = over & ~bridged(over, occ)
    contact = over
    if CONTACT_MARGIN_MM > 0 and over.any():
        step_mm = h_nom / np.tan(np.radians(max(prof.effective_threshold_deg, 1e-3)))
        ks = np.nonzero(over.any(axis=(1, 2)))[0]
        ks = ks[ks >= 1]
        below = np.zeros_like(occ)
        below[ks] = _dilate_layers(occ[ks - 1], min(step_mm, prof.support_xy_gap_mm) / p)
        grown = _dilate_some(over, ks, CONTACT_MARGIN_MM / p)
        contact = over | (grown & ~below)
    # top-down projection of contacts
    support = np.zeros_like(occ)
    top_iface = np.zeros_like(occ)
    first_contact = np.zeros_like(occ)
    carry = np.zeros((ny, nx), dtype=bool)
    age = np.full((ny, nx), 1 << 20, dtype=np.int64)
    for j in range(n_layers - 1, -1, -1):
        k = j + 1 + n_top_gap
        if k < n_layers:
            carry = carry | contact[k]
            age = np.where(contact[k], 0, age + 1)  # any contact above renews the interface
        else:
            age = age + 1
        carry &= ~occ[j]
        support[j] = carry & ~clear[j]
        top_iface[j] = support[j] & (age < n_int_top)
        first_contact[j] = support[j] & (age == 0)
    # bottom: distance (layers) down to the model; inf over the bed
    land = np.full((ny, nx), 1 << 20, dtype=np.int64)
    bot_iface = np.zeros_like(occ)
    on_model = np.zeros_like(occ)
    landing = np.zeros_like(occ)
    for j in range(n_layers):
        land = np.where(occ[j], 0, land + 1)
        on_model[j] = land < (1 << 19)
        bot_iface[j] = support[j] & (land <= n_bot_gap + n_int_bot)
        landing[j] = support[j] & (land == n_bot_gap + 1)
    if prof.support_on_build_plate_only:
        # keep only columns that reach down to the bed without meeting the model
        ok = support[0].copy()
        for j in range(1, n_layers):
            prev_support = support[j - 1] | ok
            ok = support[j] & (ok | (~prev_support & ~on_model[j]))
            support[j] = ok
        top_iface &= support
        bot_iface &= support
    iface = (top_iface | bot_iface) & support
    base = support & ~iface
    if GRID_SNAP and prof.support_style == "grid" and base.any():
        base = _snap_to_grid(base, clear | iface | occ, r, prof)
    if FIRST_LAYER_EXPANSION_MM > 0 and support[0].any():
        grown0 = _dilate_layers((base[0] | iface[0])[None], FIRST_LAYER_EXPANSION_MM / p)[0] & ~clear[0]
        base[0] = grown0 & ~iface[0]
    px_area = p * p
    base_area = base.sum(axis=(1, 2)) * px_area
    iface_area = iface.sum(axis=(1, 2)) * px_area
    sheath = np.zeros(n_layers)
    if prof.support_with_sheath:
        sheath = boundary_length_mm(base, p)
        sheath[0] = 0.0
    h = r.thickness
    width = np.full(n_layers, prof.support_extrusion_width_mm)
    width[0] = prof.first_layer_extrusion_width_mm
    fs = flow_spacing_mm(width, h)
    base_density = fs / (prof.support_spacing_mm + fs)
    if FIRST_LAYER_DENSITY:
        base_density[0] = FIRST_LAYER_DENSITY
    iface_density = fs / (prof.support_interface_spacing_mm + fs)
    line_area = base_area * base_density + iface_area * iface_density  # area covered by lines
    volume = h * (line_area + sheath * fs)
    # the thin contact layers that take up what the whole-layer gaps leave over
    volume += (extra_top_mm * first_contact.sum(axis=(1, 2)) + extra_bot_mm * landing.sum(axis=(1, 2))) \
        * px_area * iface_density
    path = line_area / fs + sheath
    iface_path = iface_area * iface_density / fs
    islands = np.zeros(n_layers)
    any_support = base | iface
    if any_support.any():
        structure = np.zeros((3, 3, 3), dtype=bool)
        structure[1] = ndimage.generate_binary_structure(2, 2)
        labels, _ = ndimage.label(any_support, structure=structure)
        top = np.maximum.accumulate(labels.reshape(n_layers, -1).max(axis=1))
        islands = np.diff(top, prepend=0).astype(np.float64)
    return SupportResult(base_area, iface_area, sheath, volume, float(base_area[0] + iface_area[0]),
                         float(contact.sum() * px_area), path, iface_path, iface_path * fs * h, islands)


def _anchored_runs(o: np.ndarray, anchor: np.ndarray) -> np.ndarray:
    """Pixels of ``o`` (ny, nx) on row runs whose both ends touch ``anchor`` (the straight bridge test)."""
    ny, nx = o.shape
    pad = np.zeros((ny, nx + 2), dtype=bool)
    pad[:, 1:-1] = o
    apad = np.zeros((ny, nx + 2), dtype=bool)
    apad[:, 1:-1] = anchor
    d = np.diff(pad.astype(np.int8), axis=1)  # +1 at run start (index s), -1 after run end (index e)
    rs, cs = np.nonzero(d == 1)
    re_, ce = np.nonzero(d == -1)  # same order: row-major, runs alternate start/end
    ok = apad[rs, cs] & apad[re_, ce + 1]  # pixel before the start and after the end
    out = np.zeros(ny * (nx + 2) + 1, dtype=np.int32)
    np.add.at(out, rs[ok] * (nx + 2) + cs[ok] + 1, 1)
    np.add.at(out, re_[ok] * (nx + 2) + ce[ok] + 1, -1)
    return (np.cumsum(out[:-1]).reshape(ny, nx + 2)[:, 1:-1] > 0) & o


def bridged(over: np.ndarray, occ: np.ndarray) -> np.ndarray:
    """Overhang pixels a bridge carries (PrusaSlicer ``dont_support_bridges``): per connected overhang
    region, the straight x or y runs anchored at both ends on the layer below, in the better direction.

    over, occ : (L, ny, nx) bool. Returns (L, ny, nx) bool.
    """
    out = np.zeros_like(over)
    for k in np.nonzero(over.any(axis=(1, 2)))[0]:
        if k == 0:
            continue
        o = over[k]
        anchor = occ[k - 1] & occ[k]
        bx = _anchored_runs(o, anchor)
        by = _anchored_runs(o.T, anchor.T).T
        labels, n = ndimage.label(o, structure=ndimage.generate_binary_structure(2, 2))
        if n == 0:
            continue
        cx = np.bincount(labels[bx], minlength=n + 1)
        cy = np.bincount(labels[by], minlength=n + 1)
        use_x = cx >= cy
        out[k] = np.where(use_x[labels], bx, by) & (labels > 0)
    return out


def boundary_length_mm(mask: np.ndarray, pixel_mm: float) -> np.ndarray:
    """Outline length of each layer of ``mask`` (L, ny, nx): the mean of the pixel-edge count (exact on
    axis-parallel outlines, +41% on diagonals) and the boundary-pixel count (-29% on diagonals)."""
    edges = (np.count_nonzero(mask[:, 1:, :] != mask[:, :-1, :], axis=(1, 2))
             + np.count_nonzero(mask[:, :, 1:] != mask[:, :, :-1], axis=(1, 2)))
    inner = mask.copy()
    inner[:, 1:, :] &= mask[:, :-1, :]
    inner[:, :-1, :] &= mask[:, 1:, :]
    inner[:, :, 1:] &= mask[:, :, :-1]
    inner[:, :, :-1] &= mask[:, :, 1:]
    rim = np.count_nonzero(mask & ~inner, axis=(1, 2))
    return 0.5 * (edges + rim) * pixel_mm


def _snap_to_grid(base: np.ndarray, blocked: np.ndarray, r: LayerRaster, prof) -> np.ndarray:
    """Grow each layer's base support to whole grid cells (PrusaSlicer's grid style), minus ``blocked``."""
    p = r.pixel_mm
    n_layers, ny, nx = base.shape
    cell_mm = prof.support_spacing_mm + float(flow_spacing_mm(prof.support_extrusion_width_mm, prof.layer_height_mm))
    cx = np.floor(np.arange(nx) * p / cell_mm).astype(np.int64)
    cy = np.floor(np.arange(ny) * p / cell_mm).astype(np.int64)
    x_starts = np.flatnonzero(np.diff(cx, prepend=-1))
    y_starts = np.flatnonzero(np.diff(cy, prepend=-1))
    counts = np.add.reduceat(base.view(np.uint8), x_starts, axis=2, dtype=np.int32)
    counts = np.add.reduceat(counts, y_starts, axis=1)
    size = np.outer(np.diff(np.append(y_starts, ny)), np.diff(np.append(x_starts, nx)))
    hit = counts >= np.maximum(GRID_MIN_COVERAGE * size[None], 1)
    snapped = hit[:, cy][:, :, cx]  # (L, ny, nx)
    return snapped & ~blocked
