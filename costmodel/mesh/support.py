"""Support per layer from the slope profile, on the layer raster of :mod:`costmodel.mesh.slicer`.

Model (PrusaSlicer 2.5 semantics, "grid" style by default):

1. **Contact**: the first layer above a down-facing surface flatter than the threshold
   (``overhang`` of :class:`~costmodel.mesh.slicer.LayerRaster`), optionally grown by ``CONTACT_MARGIN_MM``
   into free space.
1b. **Unsupported**: also every pixel with nothing of the layer below within the slope's step per layer
   (rounded up to whole pixels, on either axis), as PrusaSlicer's layer difference finds it: islands
   starting in the air and convex edges shallower than the threshold between steep faces
   (:func:`unsupported`).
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
6. **Loops**: without a sheath, an island narrower than one grid cell (on average) is printed as its outline
   loop instead of the pattern's lines (:func:`_loop_excess_mm`; the strips beside grooves and engraved
   letters, which PrusaSlicer prints 5x denser than the pattern).

Volumes are plastic volumes (mm^3): extruded line volume = length x layer height x line spacing
(PrusaSlicer's ``Flow``), so a region of area A at density d costs ``A * h * d``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from costmodel.mesh.layerops import (boundary_length_mm, dilate_layers, islands_per_layer, layer_counts,
                                     plane_components, run_components, run_of, run_outlines)
from costmodel.mesh.slicer import LayerRaster

CONTACT_MARGIN_MM = 1.5  # PrusaSlicer SUPPORT_MATERIAL_MARGIN: contacts grow this far into free space
FIRST_LAYER_DENSITY = 0.9  # PrusaSlicer raft_first_layer_density, used for the first support layer too
FIRST_LAYER_EXPANSION_MM = 3.0  # PrusaSlicer raft_first_layer_expansion, applied to the first support layer
GRID_SNAP = True  # grid style: snap base support to the line grid
LOOP_WIDTH_CELLS = 1.0  # islands narrower than this many grid cells (mean width) print as their loop
GRID_MIN_COVERAGE = 0.0  # share of a grid cell that must be covered (0: any pixel, as PrusaSlicer grows to the grid)


@dataclass(frozen=True)
class SupportResult:
    """Support per layer.

    ``base_area_mm2``, ``interface_area_mm2``, ``volume_mm3``, ``sheath_mm`` : (n_layers,) float
    (``sheath_mm``: line length around base islands, the sheath's or the narrow islands' loops).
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


def _support_box(contact: np.ndarray, n_top_gap: int, r: LayerRaster, prof, grid: bool):
    """Where support can be: layers ``0 .. n_box - 1`` under the highest projecting contact (contacts at
    layer ``k`` project from layer ``k - 1 - n_top_gap`` down) and the rows / columns of their footprint,
    widened to whole grid cells (``grid``) and by a margin for the first-layer flange, the outline and
    8-neighbour islands. Returns ``(n_box, (y0, y1), (x0, x1))``; n_box = 0 when nothing projects."""
    n_layers, ny, nx = contact.shape
    proj = contact[1 + n_top_gap:]
    layers = np.flatnonzero(layer_counts(proj))
    if len(layers) == 0:
        return 0, (0, 0), (0, 0)
    foot = proj[layers[0]:layers[-1] + 1].any(axis=0)
    ys = np.flatnonzero(foot.any(axis=1))
    xs = np.flatnonzero(foot.any(axis=0))
    (y0, y1), (x0, x1) = (ys[0], ys[-1] + 1), (xs[0], xs[-1] + 1)
    if grid:
        cy, cx = _grid_cells(ny, r.pixel_mm, prof), _grid_cells(nx, r.pixel_mm, prof)
        y0, y1 = np.searchsorted(cy, cy[y0]), np.searchsorted(cy, cy[y1 - 1], side="right")
        x0, x1 = np.searchsorted(cx, cx[x0]), np.searchsorted(cx, cx[x1 - 1], side="right")
    margin = 2 + (int(np.floor(FIRST_LAYER_EXPANSION_MM / r.pixel_mm)) if FIRST_LAYER_EXPANSION_MM > 0 else 0)
    return (int(layers[-1]) + 1, (max(int(y0) - margin, 0), min(int(y1) + margin, ny)),
            (max(int(x0) - margin, 0), min(int(x1) + margin, nx)))


def _layer_window_any(mask: np.ndarray, lo: int, hi: int, n_out: int) -> np.ndarray:
    """``out[j] = mask[j + lo : j + hi + 1].any()`` per pixel over the layers that exist (lo <= hi),
    for ``j < n_out``. mask : (L, ny, nx) bool. Returns (n_out, ny, nx) bool."""
    n_layers = mask.shape[0]
    out = np.zeros((n_out,) + mask.shape[1:], dtype=bool)
    for t in range(lo, hi + 1):
        j0, j1 = max(0, -t), min(n_out, n_layers - t)  # out[j] |= mask[j + t]
        if j0 < j1:
            out[j0:j1] |= mask[j0 + t:j1 + t]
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
    step_mm = h_nom / np.tan(np.radians(max(prof.effective_threshold_deg, 1e-3)))
    over = over | unsupported(occ, step_mm / p)
    if not prof.support_bridges and over.any():
        over = over & ~bridged(over, occ)
    contact = over
    if CONTACT_MARGIN_MM > 0 and over.any():
        ks = np.flatnonzero(layer_counts(over))
        ks = ks[ks >= 1]
        below = dilate_layers(occ[ks - 1], min(step_mm, prof.support_xy_gap_mm) / p)
        contact = over.copy()
        contact[ks] |= dilate_layers(over[ks], CONTACT_MARGIN_MM / p) & ~below
    # everything below happens inside the box that can hold support (nothing outside it)
    grid = GRID_SNAP and prof.support_style == "grid"
    n_box, (y0, y1), (x0, x1) = _support_box(contact, n_top_gap, r, prof, grid)
    box = (slice(0, n_box), slice(y0, y1), slice(x0, x1))
    occ_b = np.ascontiguousarray(occ[box])
    # clearance: the model grown by the xy gap (cropped with the dilation's reach), air over model tops
    reach = max(int(np.floor(prof.support_xy_gap_mm / p)), 1)
    ya, xa = max(y0 - reach, 0), max(x0 - reach, 0)
    clear = dilate_layers(occ[:n_box, ya:min(y1 + reach, ny), xa:min(x1 + reach, nx)],
                           prof.support_xy_gap_mm / p)[:, y0 - ya:y1 - ya, x0 - xa:x1 - xa]
    for i in range(1, min(n_bot_gap, n_box - 1) + 1):
        clear[i:] |= occ_b[:n_box - i]
    # top-down projection of contacts: contact at layer k carries down from layer k - 1 - n_top_gap
    shape_b = (n_box, y1 - y0, x1 - x0)
    contact_b = contact[:, y0:y1, x0:x1]
    carry = np.zeros(shape_b, dtype=bool)
    free = ~occ_b
    column = np.zeros(shape_b[1:], dtype=bool)
    for j in range(n_box - 1, -1, -1):
        k = j + 1 + n_top_gap
        if k < n_layers:
            column |= contact_b[k]
        column &= free[j]
        carry[j] = column
    support = carry & ~clear
    # interfaces: a contact within n_int_top layers above; the model within the bottom gap + interface
    top_iface = support & _layer_window_any(contact_b, 1 + n_top_gap, n_top_gap + n_int_top, n_box)
    bot_iface = support & _layer_window_any(occ_b, -(n_bot_gap + n_int_bot), 0, n_box)
    # first support layer under a contact / over a landing: only counted for the thin gap remainders
    # (a zero remainder times any count is the same signed zero, so the count is not needed then)
    first_contact = landing = np.zeros(shape_b, dtype=bool)
    if extra_top_mm != 0:
        first_contact = support & _layer_window_any(contact_b, 1 + n_top_gap, 1 + n_top_gap, n_box)
    if extra_bot_mm != 0:
        landing = support & _layer_window_any(occ_b, -(n_bot_gap + 1), -(n_bot_gap + 1), n_box) \
            & ~_layer_window_any(occ_b, -n_bot_gap, 0, n_box)
    if prof.support_on_build_plate_only:
        # keep only columns that reach down to the bed without meeting the model
        on_model = np.logical_or.accumulate(occ_b, axis=0) if n_box else occ_b
        ok = support[0].copy() if n_box else None
        for j in range(1, n_box):
            prev_support = support[j - 1] | ok
            ok = support[j] & (ok | (~prev_support & ~on_model[j]))
            support[j] = ok
        top_iface &= support
        bot_iface &= support
    iface = (top_iface | bot_iface) & support
    base = support & ~iface
    unsnapped = None
    if grid and base.any():
        allowed = clear | iface
        allowed |= occ_b
        np.invert(allowed, out=allowed)  # not in the clearance, an interface or the model
        unsnapped = base
        base = _snap_to_grid(base, allowed, r, prof, y0, x0)
    if FIRST_LAYER_EXPANSION_MM > 0 and n_box and support[0].any():
        grown0 = dilate_layers((base[0] | iface[0])[None], FIRST_LAYER_EXPANSION_MM / p)[0] & ~clear[0]
        base[0] = grown0 & ~iface[0]
    px_area = p * p

    def per_layer(values, dtype=np.int64):  # (n_box,) -> (n_layers,), zero above the box
        out = np.zeros(n_layers, dtype=dtype)
        out[:n_box] = values
        return out

    base_area = per_layer(layer_counts(base)) * px_area
    iface_area = per_layer(layer_counts(iface)) * px_area
    sheath = np.zeros(n_layers)
    if prof.support_with_sheath:
        sheath = per_layer(boundary_length_mm(base, p), np.float64)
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
    if not prof.support_with_sheath and n_box > 1:
        # an island too narrow for the fill's lines is printed as its outline loop (below)
        loop = np.zeros(n_layers)
        loop[1:n_box] = _loop_excess_mm(base[1:], p, base_density[1:n_box] / fs[1:n_box], float(fs[1]) / 2.0 / p,
                                        None if unsnapped is None else unsnapped[1:])
        sheath = sheath + loop
    volume = h * (line_area + sheath * fs)
    # the thin contact layers that take up what the whole-layer gaps leave over
    volume += (extra_top_mm * per_layer(layer_counts(first_contact))
               + extra_bot_mm * per_layer(layer_counts(landing))) * px_area * iface_density
    path = line_area / fs + sheath
    iface_path = iface_area * iface_density / fs
    islands = per_layer(islands_per_layer(base | iface, diagonal=True), np.float64)
    return SupportResult(base_area, iface_area, sheath, volume, float(base_area[0] + iface_area[0]),
                         float(contact.sum() * px_area), path, iface_path, iface_path * fs * h, islands)


def _loop_excess_mm(base: np.ndarray, pixel_mm: float, lines_per_mm: np.ndarray, half_width_px: float,
                    unsnapped: np.ndarray | None = None) -> np.ndarray:
    """Per layer of ``base`` (L, ny, nx) bool, the line length (mm) that islands too narrow for the base
    pattern add. PrusaSlicer (grid style, no sheath) fills an island with lines a grid cell
    (``1 / lines_per_mm``: support spacing + line spacing) apart, joined along its boundary; an island whose
    mean width (2 area / outline) is under :data:`LOOP_WIDTH_CELLS` cells holds at most one of those lines
    and comes out as one loop, its outline offset inward by half a line width; an island narrower than a
    line has none. So an island of ``base`` holding narrow islands prints ``max(area * lines_per_mm,
    their loops)``; this returns the excess over the area term. lines_per_mm : (L,) line length per mm² of
    base (density / line spacing); half_width_px : half the support line's spacing in pixels; unsnapped :
    ``base`` before it was grown to whole grid cells (:func:`_snap_to_grid`), where the loops are measured
    (default ``base``): the snap grows a small island to up to four cells, PrusaSlicer's does not, and the
    loop of the grown island would count that twice.

    Measured in PrusaSlicer 2.5: the strip beside a groove's ceiling (14 x 1.2 mm) prints a 28 mm loop per
    layer, 5x the area term; on 216 placed meshes (``costmodel_vs_prusaslicer.py``, prusa-mk4-pla) the
    median support error goes from -12.8 % to -7.8 % and the rank correlation from 0.984 to 0.987
    (RESULTS.md, cost model section).

    Islands are the 8-connected components; an island's outline is the mean of its pixel-edge and
    boundary-pixel counts (as :func:`~costmodel.mesh.layerops.boundary_length_mm` measures a layer), its
    loop that outline less ``2 pi`` half widths (an inward offset), and an island that nowhere holds a
    line's width (a square of ``ceil(2 half_width_px)`` pixels, or for wider lines a disk) has none.
    Everything is counted on the row runs (:func:`~costmodel.mesh.layerops.run_outlines`), not on the pixels. Returns (L,) float."""
    n_layers, ny, nx = base.shape
    out = np.zeros(n_layers)
    src = base if unsnapped is None else unsnapped
    if not src.any():
        return out
    start, length, layer, label, n = plane_components(src, diagonal=True)
    edges_run, rim_run, overlap_next = run_outlines(start, start + length - 1, ny, nx)
    k = int(np.ceil(2.0 * half_width_px - 1e-9))  # a line's width in pixels
    if k <= 1:
        wide = np.ones(n, dtype=bool)
    elif k == 2:  # a 2 x 2 block: a run overlapping the next row's by 2 pixels
        wide = np.bincount(label, weights=overlap_next >= 2, minlength=n) > 0
    else:  # a disk of a line's width fits: something is left after an erosion by half a line
        core = src & ~dilate_layers(~src, half_width_px)
        wide = np.zeros(n, dtype=bool)
        wide[label[run_of(start, np.flatnonzero(core))]] = True
    outline_mm = 0.5 * (np.bincount(label, weights=edges_run, minlength=n)
                        + np.bincount(label, weights=rim_run, minlength=n)) * pixel_mm
    loop_mm = np.where(wide, np.maximum(outline_mm - 2.0 * np.pi * half_width_px * pixel_mm, 0.0), 0.0)
    layer_of = np.zeros(n, dtype=np.int64)
    layer_of[label] = layer
    own_fill_mm = np.bincount(label, weights=length, minlength=n) * pixel_mm * pixel_mm * lines_per_mm[layer_of]
    # narrow: a mean width 2 area / outline under LOOP_WIDTH_CELLS grid cells (1 / lines_per_mm)
    narrow = wide & (outline_mm * LOOP_WIDTH_CELLS > 2.0 * own_fill_mm)
    if not narrow.any():
        return out
    if unsnapped is None:  # each island is its own printed island
        fill_mm, host, n_host, host_layer = own_fill_mm, np.arange(n), n, layer_of
    else:  # the snapped island that holds each unsnapped one (the snap only grows)
        b_start, b_length, b_layer, b_label, n_host = plane_components(base, diagonal=True)
        first = np.full(n, src.size, dtype=np.int64)
        np.minimum.at(first, label, start)
        host = b_label[run_of(b_start, first)]
        host_layer = np.zeros(n_host, dtype=np.int64)
        host_layer[b_label] = b_layer
        fill_mm = np.bincount(b_label, weights=b_length, minlength=n_host) * pixel_mm * pixel_mm \
            * lines_per_mm[host_layer]
    loops = np.bincount(host[narrow], weights=loop_mm[narrow], minlength=n_host)
    np.add.at(out, host_layer, np.where(loops > 0, np.maximum(loops - fill_mm, 0.0), 0.0))
    return out


def _index_runs(idx: np.ndarray, line: int):
    """Runs of consecutive flat indices in ``idx`` (R,) int64 (increasing) that stay on one line of
    ``line`` voxels. Returns ``(run, first, last)``: the run of each entry (R,), and per run the
    positions in ``idx`` of its first and last entry."""
    brk = np.ones(len(idx), dtype=bool)
    brk[1:] = (np.diff(idx) != 1) | (idx[1:] % line == 0)
    first = np.flatnonzero(brk)
    last = np.append(first[1:] - 1, len(idx) - 1)
    return np.cumsum(brk) - 1, first, last


def unsupported(occ: np.ndarray, step_px: float) -> np.ndarray:
    """Pixels of each layer with no pixel of the layer below within ``ceil(step_px)`` pixels on either axis
    (step 1b of the module docstring). step_px : the slope's step per layer at the threshold, in pixels.

    PrusaSlicer's auto threshold asks for support where a layer sticks out more than half an external
    perimeter beyond the one below, whatever made it stick out. The slope test on the triangles sees only
    faces flatter than the threshold; this layer difference also catches what sticks out although every
    face is steep enough: an island that starts in the air (a tip pointing down), and a convex edge
    shallower than the threshold between two steep faces (the rim of a disc tilted 44 deg, a box turned
    on an edge).

    Why a square of half-width ``k = ceil(step_px)``: where a face within the threshold meets the layer
    below, the layer below fills a half-plane ``n . x <= b`` (n a unit normal) and a new pixel centre c has
    ``n . c <= b + step_px``; the square reaches ``k (|n_x| + |n_y|) >= k >= step_px`` along -n, so one of
    its pixels lies in the half-plane and c is never flagged. (The 4-neighbour cross that
    :func:`~costmodel.mesh.layerops.dilate_layers` uses at this reach misses the diagonals: turned 15-75 deg
    on the raster, a block leaning 3 deg steeper than the threshold came out supported.) What sticks out
    more than one to 1.4 pixels (0.25-0.35 mm at the estimate's pitch) is flagged; PrusaSlicer's own step
    is 0.225 mm.

    Measured against PrusaSlicer 2.5 (prusa-mk4-pla, support mm^3, before -> with this step, PrusaSlicer):
    a 24 x 4 mm disc tilted 44 deg 0 -> 64 (125); a 30 x 30 x 4 mm slab turned 30 deg and tilted 44 deg
    0 -> 215 (570), turned 45 deg and tilted 48 deg 0 -> 515 (646); the slab tilted 44 deg about its own
    edge 0 -> 0 (0); the cycloidal drive of the shared meshes (50 mm) resting on a hull face 663 -> 2423
    (2585).

    occ : (L, ny, nx) bool. Returns (L, ny, nx) bool, empty on layer 0 (it rests on the bed)."""
    out = np.zeros_like(occ)
    if occ.shape[0] < 2:
        return out
    k = max(int(np.ceil(step_px - 1e-9)), 1)
    out[1:] = occ[1:] & ~dilate_layers(occ[:-1], k, square=True)
    return out


def bridged(over: np.ndarray, occ: np.ndarray) -> np.ndarray:
    """Overhang pixels a bridge carries (PrusaSlicer ``dont_support_bridges``): per connected overhang
    region (8-neighbour, in its layer; none on layer 0), the straight x or y runs whose both end
    neighbours are anchored (model on this layer and the one below), in the direction carrying more
    pixels (x on ties). Works on the overhang pixels only (sparse).

    over, occ : (L, ny, nx) bool. Returns (L, ny, nx) bool.
    """
    n_layers, ny, nx = over.shape
    plane = ny * nx
    out = np.zeros_like(over)
    idx = np.flatnonzero(over)
    idx = idx[idx >= plane]
    if len(idx) == 0:
        return out
    occ_flat = occ.reshape(-1)

    def anchored(at, inside):  # model here and on the layer below, at flat indices ``at`` where ``inside``
        at = np.where(inside, at, plane)
        return inside & occ_flat[at] & occ_flat[at - plane]

    # x runs
    run_x, fx, lx = _index_runs(idx, nx)
    ok_x = anchored(idx[fx] - 1, idx[fx] % nx > 0) & anchored(idx[lx] + 1, idx[lx] % nx < nx - 1)
    bx = ok_x[run_x]
    # y runs: the same pixels ordered by (layer, x, y)
    layer = idx // plane
    y, x = np.divmod(idx - layer * plane, nx)
    order = np.argsort(layer * plane + x * ny + y)
    run_y, fy, ly = _index_runs((layer * plane + x * ny + y)[order], ny)
    fy, ly = order[fy], order[ly]  # positions in idx
    ok_y = anchored(idx[fy] - nx, y[fy] > 0) & anchored(idx[ly] + nx, y[ly] < ny - 1)
    by = np.empty(len(idx), dtype=bool)
    by[order] = ok_y[run_y]
    # per region, the better direction
    label, n = run_components(idx[fx], idx[lx], ny, nx, diagonal=True)
    region = label[run_x]
    use_x = np.bincount(region[bx], minlength=n) >= np.bincount(region[by], minlength=n)
    out.reshape(-1)[idx[np.where(use_x[region], bx, by)]] = True
    return out


def _grid_cells(n_px: int, pixel_mm: float, prof) -> np.ndarray:
    """Support grid cell (cell = support spacing + line spacing) of each of ``n_px`` pixels along an axis
    of the raster: (n_px,) int64, non-decreasing."""
    cell_mm = prof.support_spacing_mm + float(flow_spacing_mm(prof.support_extrusion_width_mm, prof.layer_height_mm))
    return np.floor(np.arange(n_px) * pixel_mm / cell_mm).astype(np.int64)


def _segments_any(a: np.ndarray, starts: np.ndarray, n: int, axis: int) -> np.ndarray:
    """``np.logical_or.reduceat(a, starts, axis)`` for increasing ``starts`` (from 0) over an axis of length
    ``n``: one gather of whole slices per offset within the segments (segments are a few pixels long).
    a : (L, ny, nx) bool. Returns bool, ``len(starts)`` long along ``axis``."""
    sizes = np.diff(np.append(starts, n))
    take = [slice(None)] * a.ndim
    take[axis] = starts
    out = a[tuple(take)]
    for d in range(1, int(sizes.max()) if len(sizes) else 0):
        rows = np.flatnonzero(sizes > d)
        take[axis] = starts[rows] + d
        if len(rows) == len(starts):
            out |= a[tuple(take)]
        else:
            put = [slice(None)] * a.ndim
            put[axis] = rows
            out[tuple(put)] |= a[tuple(take)]
    return out


def _snap_to_grid(base: np.ndarray, allowed: np.ndarray, r: LayerRaster, prof, y0: int = 0, x0: int = 0):
    """Grow each layer of ``base`` (L, ny, nx) bool to whole grid cells of the raster (PrusaSlicer's grid
    style), within ``allowed`` (L, ny, nx) bool. The arrays are the raster's rows from ``y0`` and columns
    from ``x0``; cells they cut hold no base. Returns (L, ny, nx) bool."""
    n_layers, ny, nx = base.shape
    full_y, full_x = r.occupied.shape[1:]
    cy = _grid_cells(full_y, r.pixel_mm, prof)
    cx = _grid_cells(full_x, r.pixel_mm, prof)
    size_y = np.bincount(cy)[cy[y0:y0 + ny]]  # pixels of each row's / column's whole cell
    size_x = np.bincount(cx)[cx[x0:x0 + nx]]
    cy, cx = cy[y0:y0 + ny], cx[x0:x0 + nx]
    y_starts = np.flatnonzero(np.diff(cy, prepend=-1))
    x_starts = np.flatnonzero(np.diff(cx, prepend=-1))
    if GRID_MIN_COVERAGE > 0:
        counts = np.add.reduceat(base.view(np.uint8), y_starts, axis=1, dtype=np.int32)
        counts = np.add.reduceat(counts, x_starts, axis=2)
        size = np.outer(size_y[y_starts], size_x[x_starts])
        hit = counts >= np.maximum(GRID_MIN_COVERAGE * size[None], 1)
    else:  # any pixel
        hit = _segments_any(base, y_starts, ny, axis=1)
        hit = _segments_any(hit, x_starts, nx, axis=2)
    hit = np.take(hit, np.cumsum(np.diff(cx, prepend=cx[0])), axis=2)  # (L, n_cells_y, nx)
    snapped = np.repeat(hit, np.diff(np.append(y_starts, ny)), axis=1)  # (L, ny, nx): whole rows copied
    snapped &= allowed
    return snapped
