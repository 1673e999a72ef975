"""Model material and print time from the layers: shells, solid top/bottom layers, sparse infill.

Per layer ``k`` (thickness ``h``, area ``A`` from the raster, contour length ``L`` from the exact
segments):

- perimeters: ``L * (fs_ext + (n - 1) fs)`` of line (capped by the area), ``fs`` = PrusaSlicer flow spacing;
- the inside ``A_in = A - L * (fs_ext + (n - 1) fs)`` is solid where a pixel is within
  ``top_solid_layers`` of a top surface or ``bottom_solid_layers`` of a bottom surface (or in an island
  smaller than ``solid_infill_below_area_mm2``), sparse at ``infill_density`` elsewhere;
- volume = line area x h; filament length = volume / filament cross-section.

Time: every kind of line at its speed with a trapezoid accel/decel allowance per line, travel and
retraction per island, PrusaSlicer-style cooling slow-down (``slowdown_below_layer_time_s`` down to
``min_print_speed_mm_s``).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from costmodel.mesh.slicer import LayerRaster
from costmodel.mesh.layerops import dilate_layers, islands_per_layer, layer_counts, plane_components
from costmodel.mesh.support import SupportResult, flow_spacing_mm

INFILL_FACTOR = 1.0  # sparse infill plastic per (area x h x density); calibrated structure, see RESULTS.md
TRAVEL_PER_ISLAND_MM = 10.0  # mean travel to reach an island on a layer


@dataclass(frozen=True)
class ModelMaterial:
    """Per-layer model material. Arrays are (n_layers,) float."""

    perimeter_mm3: np.ndarray
    solid_mm3: np.ndarray
    sparse_mm3: np.ndarray
    skirt_mm3: float
    islands: np.ndarray
    perimeter_path_mm: np.ndarray
    solid_path_mm: np.ndarray
    top_path_mm: np.ndarray
    sparse_path_mm: np.ndarray
    skirt_path_mm: float
    line_length_mm: np.ndarray  # typical infill line length per layer
    contour_mm: np.ndarray  # outline length per layer

    @property
    def volume_mm3(self) -> np.ndarray:
        return self.perimeter_mm3 + self.solid_mm3 + self.sparse_mm3

    @property
    def total_volume_mm3(self) -> float:
        return float(self.volume_mm3.sum() + self.skirt_mm3)


def model_material(raster: LayerRaster, contour_mm: np.ndarray, profile) -> ModelMaterial:
    """Model material of one placed object. contour_mm : (n_layers,) contour length per layer."""
    occ = raster.occupied
    n_layers = occ.shape[0]
    if len(contour_mm) != n_layers:
        raise ValueError(f"contour_mm has {len(contour_mm)} layers, the raster {n_layers}")
    return _material_impl(raster, np.asarray(contour_mm, dtype=np.float64), profile)


def _layers_all(occ: np.ndarray, n: int) -> np.ndarray:
    """``out[k] = occ[k:k + n].all()`` per pixel, False where ``k + n`` passes the top (n >= 1), by
    doubling ANDs of whole layer slabs. occ : (L, ny, nx) bool. Returns (L, ny, nx) bool."""
    n_layers = occ.shape[0]
    cur = occ  # cur[k] = occ[k:k + span].all(), False past the top
    span = 1
    while 2 * span <= n:
        nxt = np.zeros_like(occ)
        if span < n_layers:
            np.logical_and(cur[:-span], cur[span:], out=nxt[:-span])
        cur = nxt
        span *= 2
    if span == n:
        return cur.copy() if cur is occ else cur
    out = np.zeros_like(occ)
    rest = n - span  # 0 < rest < span: out[k] = cur[k] & cur[k + rest]
    if rest < n_layers:
        np.logical_and(cur[:-rest], cur[rest:], out=out[:-rest])
    return out


def _solid_mask(occ: np.ndarray, n_top: int, n_bottom: int, small_area_px: float, band_px: float):
    """Solid voxels (L, ny, nx) bool: within ``n_top`` layers under a top or ``n_bottom`` over a bottom
    surface (counting the voxel's own layer; beyond the raster is empty), or in an interior region (``occ``
    shrunk by the perimeter band ``band_px``) smaller than ``small_area_px`` (PrusaSlicer
    ``solid_infill_below_area`` acts on the regions inside the perimeters); top-skin voxels (L, ny, nx)
    bool (directly under a top surface); island count per layer (L,) float."""
    n_layers = occ.shape[0]
    # a voxel is sparse when the n_top layers above it and the n_bottom below it are all occupied
    deep = np.ones_like(occ)
    if n_top > 0:
        deep[-1] = False
        deep[:-1] = _layers_all(occ, n_top)[1:]
    if n_bottom > 0:
        below = np.zeros_like(occ)
        if n_bottom < n_layers:
            below[n_bottom:] = _layers_all(occ, n_bottom)[:n_layers - n_bottom]
        deep &= below
    solid = occ & ~deep
    top = occ.copy()
    top[:-1] &= ~occ[1:]
    islands = islands_per_layer(occ, diagonal=False)
    if small_area_px > 0:
        interior = occ & ~dilate_layers(~occ, band_px) if band_px >= 0.5 else occ
        start, length, _layer, label, n = plane_components(interior, diagonal=False)
        small = (np.bincount(label, weights=length, minlength=n) < small_area_px)[label]
        start, length = start[small], length[small]  # paint the runs of the small regions
        offset = np.repeat(start - (np.cumsum(length) - length), length)
        solid.reshape(-1)[offset + np.arange(int(length.sum()))] = True
    return solid, top, islands


def _material_impl(r: LayerRaster, contour: np.ndarray, prof) -> ModelMaterial:
    occ = r.occupied
    n_layers = occ.shape[0]
    px_area = r.pixel_mm ** 2
    h = r.thickness
    fs_ext = flow_spacing_mm(prof.external_perimeter_width_mm, h)
    fs = flow_spacing_mm(prof.extrusion_width_mm, h)
    fs_in = flow_spacing_mm(prof.infill_extrusion_width_mm, h)
    if n_layers:
        fw = prof.first_layer_extrusion_width_mm
        fs_ext[0] = fs[0] = fs_in[0] = float(flow_spacing_mm(fw, h[0]))
    n_top = max(prof.top_solid_layers, int(np.ceil(prof.top_solid_min_thickness_mm / prof.layer_height_mm - 1e-9)))
    n_bot = max(prof.bottom_solid_layers,
                int(np.ceil(prof.bottom_solid_min_thickness_mm / prof.layer_height_mm - 1e-9)))
    n_per = max(int(prof.perimeters), 0)
    band_mm = (prof.external_perimeter_width_mm + max(n_per - 1, 0) * prof.extrusion_width_mm) if n_per else 0.0
    solid, top, islands = _solid_mask(occ, n_top, n_bot, prof.solid_infill_below_area_mm2 / px_area,
                                      band_mm / r.pixel_mm)
    occ_count = layer_counts(occ)
    area = occ_count * px_area
    occ_px = np.maximum(occ_count, 1)
    solid_frac = layer_counts(solid) / occ_px  # share of the layer that is solid
    top_frac = layer_counts(top) / occ_px
    band = contour * (fs_ext + max(n_per - 1, 0) * fs) if n_per else np.zeros(n_layers)
    perim_area = np.minimum(band, area)
    inner = np.maximum(area - band, 0.0)
    solid_area = inner * solid_frac
    top_area = inner * np.minimum(top_frac, solid_frac)
    sparse_area = inner - solid_area
    density = prof.infill_density * INFILL_FACTOR
    perimeter_mm3 = perim_area * h
    solid_mm3 = solid_area * h
    sparse_mm3 = sparse_area * density * h
    line_len = np.where(contour > 0, 2.0 * area / np.maximum(contour, 1e-9), 0.0)
    skirt_mm3 = 0.0
    skirt_path = 0.0
    if prof.skirt_loops > 0 and n_layers:
        ys, xs = np.nonzero(occ[0])
        if len(xs) >= 3:
            from scipy.spatial import ConvexHull

            pts = np.c_[xs, ys] * r.pixel_mm
            try:
                hull = ConvexHull(pts)
                per = hull.area  # 2D: perimeter
            except Exception:  # noqa: BLE001 - degenerate hull (collinear pixels)
                per = 2 * (np.ptp(pts[:, 0]) + np.ptp(pts[:, 1]))
            loops = prof.skirt_loops
            radii = prof.skirt_distance_mm + (np.arange(loops) + 0.5) * float(fs[0])
            skirt_path = float(np.sum(per + 2 * np.pi * radii)) * max(prof.skirt_height_layers, 1)
            skirt_mm3 = skirt_path * float(fs[0] * h[0])
    return ModelMaterial(perimeter_mm3, solid_mm3, sparse_mm3, skirt_mm3, islands,
                         perim_area / np.where(fs > 0, fs, 1), solid_area / fs_in, top_area / fs_in,
                         sparse_area * density / fs_in, skirt_path, line_len, contour)


def _line_time(length_mm, seg_mm, speed_mm_s, accel_mm_s2, junction_mm_s):
    """Time to extrude ``length_mm`` as segments of ``seg_mm`` with a trapezoid speed profile that
    starts and ends each segment at ``junction_mm_s`` (arrays broadcast)."""
    length_mm = np.asarray(length_mm, dtype=np.float64)
    seg = np.maximum(np.asarray(seg_mm, dtype=np.float64), 1e-3)
    v = np.asarray(speed_mm_s, dtype=np.float64)
    vj = np.minimum(junction_mm_s, v)
    a = accel_mm_s2
    full = seg >= (v * v - vj * vj) / a
    t_full = seg / v + (v - vj) ** 2 / (a * v)
    vp = np.sqrt(vj * vj + a * seg)
    t_tri = 2 * (vp - vj) / a
    return np.where(length_mm > 0, length_mm / seg * np.where(full, t_full, t_tri), 0.0)


CORNERS_PER_LOOP = 8  # effective full slow-downs per perimeter loop (corners, curvature)
PERIMETER_SEGMENT_MAX_MM = 4.0  # ... and at least one every this many mm (jerk-limited curves)
SOLID_SEGMENT_SHARE = 0.5  # solid-infill segments relative to sparse-infill ones
SUPPORT_SEGMENT_MM = 5.0
TRAVEL_HOPS_PER_ISLAND = 2.0  # travels (with retraction) per island per layer, besides one per perimeter
TRAVEL_HOPS_PER_SUPPORT_ISLAND = 3.0


def print_time(mat: ModelMaterial, sup: SupportResult, raster: LayerRaster, profile) -> np.ndarray:
    """Seconds per layer (n_layers,): each kind of line at its speed with trapezoid accel/decel per
    segment (junctions at the jerk speed), travel + retraction per island, cooling slow-down."""
    p = profile
    n_layers = raster.occupied.shape[0]
    a = p.max_accel_mm_s2
    vj = min(p.jerk_x_mm_s, p.jerk_y_mm_s)
    first = np.zeros(n_layers, dtype=bool)
    if n_layers:
        first[0] = True
    fl = p.first_layer_speed_mm_s
    sp = lambda v: np.where(first, np.minimum(fl, v), v)  # noqa: E731
    islands = np.maximum(mat.islands, 1)
    n_per = max(int(p.perimeters), 1)
    per_path = mat.perimeter_path_mm
    loop_len = mat.contour_mm / islands  # outer loop of an island
    n_loops = np.clip(per_path / np.maximum(mat.contour_mm, 1e-9), 1.0, n_per)  # thin walls: fewer loops
    corner_seg = np.clip(loop_len / CORNERS_PER_LOOP, 0.5, PERIMETER_SEGMENT_MAX_MM)
    ext_share = 1.0 / n_loops
    # small loops (PrusaSlicer: radius under 6.5 mm) print at small_perimeter_speed
    small = loop_len < 2 * np.pi * 6.5
    v_ext = np.where(small, min(p.small_perimeter_speed_mm_s, p.external_perimeter_speed_mm_s), p.external_perimeter_speed_mm_s)
    v_per = np.where(small, min(p.small_perimeter_speed_mm_s, p.perimeter_speed_mm_s), p.perimeter_speed_mm_s)
    t_per = (_line_time(per_path * ext_share, corner_seg, sp(v_ext), a, vj)
             + _line_time(per_path * (1 - ext_share), corner_seg, sp(v_per), a, vj))
    line = np.clip(mat.line_length_mm, 1.0, 100.0)
    solid_other = np.maximum(mat.solid_path_mm - mat.top_path_mm, 0)
    t_solid = (_line_time(solid_other, line * SOLID_SEGMENT_SHARE, sp(p.solid_infill_speed_mm_s), a, vj)
               + _line_time(mat.top_path_mm, line * SOLID_SEGMENT_SHARE, sp(p.top_solid_infill_speed_mm_s), a, vj))
    t_sparse = _line_time(mat.sparse_path_mm, line, sp(p.infill_speed_mm_s), a, vj)
    base_path = np.maximum(sup.path_mm - sup.interface_path_mm, 0)
    t_sup = (_line_time(base_path, SUPPORT_SEGMENT_MM, sp(p.support_speed_mm_s), a, vj)
             + _line_time(sup.interface_path_mm, SUPPORT_SEGMENT_MM, sp(p.support_interface_speed_mm_s), a, vj))
    hops = islands * (n_per + TRAVEL_HOPS_PER_ISLAND) + sup.islands * TRAVEL_HOPS_PER_SUPPORT_ISLAND
    t_travel = _line_time(hops * TRAVEL_PER_ISLAND_MM, TRAVEL_PER_ISLAND_MM, p.travel_speed_mm_s,
                          p.max_accel_travel_mm_s2, vj)
    t_travel = t_travel + hops * 2.0 * p.retract_length_mm / max(p.retract_speed_mm_s, 1e-3)
    extrude = t_per + t_solid + t_sparse + t_sup
    t_layer = extrude + t_travel
    if p.slowdown_below_layer_time_s > 0:
        # slow extrusion down (not below min_print_speed) to reach the minimum layer time
        total_path = per_path + mat.solid_path_mm + mat.sparse_path_mm + sup.path_mm
        slowest = total_path / max(p.min_print_speed_mm_s, 1e-3) + t_travel
        want = np.minimum(p.slowdown_below_layer_time_s, np.maximum(slowest, t_layer))
        t_layer = np.maximum(t_layer, want)
    t = t_layer
    if n_layers and mat.skirt_path_mm > 0:
        t = t.copy()
        t[0] += float(_line_time(mat.skirt_path_mm, mat.skirt_path_mm / max(p.skirt_loops, 1), fl, a, vj))
    return t
