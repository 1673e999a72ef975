"""Layer slicer: a mesh in print orientation (z up, resting on z = 0) -> layers.

Three views of the same layers, all vectorised over triangles:

- :func:`layer_heights` -- PrusaSlicer's layer stack (first layer, then constant layers; slices taken
  at each layer's middle).
- :func:`rasterize_layers` -- occupancy of every layer on a pixel grid (nonzero winding rule, so
  overlapping bodies and inverted shells are handled) plus, for every pixel, the down-facing surfaces
  that need support. Built by casting one vertical ray per pixel centre: each triangle is scan-converted
  once (exact, watertight edge rule), its crossings accumulated per layer and integrated up each column.
- :func:`contour_stats` -- exact contour length and area of every layer from the triangle/plane
  segments (no loop assembly needed).
- :func:`slice_polygons` -- shapely (Multi)Polygons per layer (segments assembled with ``polygonize``,
  filled even-odd), for callers that want geometry rather than numbers.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from costmodel.errors import MeshError

_JITTER = np.array([0.1234567 * 2 ** -0.5, 0.0765432 * 3 ** -0.5])  # pixel fractions: keeps centres off CAD grids
_MAX_PAIRS = 3_000_000  # (triangle, pixel) candidates per chunk


def layer_heights(height_mm: float, *, layer_height_mm: float, first_layer_height_mm: float):
    """PrusaSlicer-style layer stack for an object ``height_mm`` tall.

    Returns ``(top_z, mid_z, thickness)``, each ``(n,)`` float: the print height of each layer, the height
    it is sliced at (its middle) and its thickness. The last layer ends at or above ``height_mm``.
    """
    if not np.isfinite(height_mm) or height_mm <= 0:
        raise MeshError(f"object height must be positive, got {height_mm!r}")
    first = min(first_layer_height_mm, height_mm)
    rest = max(height_mm - first, 0.0)
    n_rest = int(np.ceil(rest / layer_height_mm - 1e-6)) if rest > 1e-9 else 0
    thickness = np.concatenate([[first], np.full(n_rest, layer_height_mm)])
    top = np.cumsum(thickness)
    return top, top - 0.5 * thickness, thickness


@dataclass(frozen=True)
class LayerRaster:
    """Occupancy of the layers on a pixel grid.

    ``occupied`` : (n_layers, ny, nx) bool -- pixel centre inside the solid at the layer's mid height.
    ``overhang`` : (n_layers, ny, nx) bool -- a down-facing surface flatter than the threshold lies between
    the previous layer's middle and this one's (the first layer above an unsupported surface).
    ``origin`` : (2,) float -- x, y of pixel (0, 0)'s centre; pixel (j, i) is at ``origin + pixel_mm * (i, j)``.
    """

    occupied: np.ndarray
    overhang: np.ndarray
    origin: np.ndarray
    pixel_mm: float
    mid_z: np.ndarray
    thickness: np.ndarray

    @property
    def pixel_area_mm2(self) -> float:
        return self.pixel_mm ** 2


def rasterize_layers(vertices: np.ndarray, faces: np.ndarray, mid_z: np.ndarray, *, pixel_mm: float,
                     threshold_deg: float, thickness: np.ndarray | None = None, pad_px: int = 4) -> LayerRaster:
    """Occupancy and overhang rasters of a mesh.

    vertices : (n, 3) float, in print orientation (z up). faces : (m, 3) int.
    mid_z : (L,) increasing slice heights. threshold_deg : surfaces whose angle to the horizontal is below
    this (and that face down) are marked in ``overhang``.
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    mid_z = np.asarray(mid_z, dtype=np.float64)
    if vertices.ndim != 2 or vertices.shape[1] != 3 or faces.ndim != 2 or faces.shape[1] != 3 or len(faces) == 0:
        raise MeshError("mesh needs (n, 3) vertices and a non-empty (m, 3) face array")
    if not np.isfinite(vertices).all():
        raise MeshError("mesh has non-finite vertex coordinates")
    if pixel_mm <= 0 or mid_z.ndim != 1 or len(mid_z) == 0:
        raise MeshError("pixel size must be positive and mid_z non-empty")
    return _rasterize_impl(vertices, faces, mid_z, pixel_mm, threshold_deg,
                           np.diff(mid_z, prepend=0.0) if thickness is None else thickness, pad_px)


def _rasterize_impl(v, f, mid_z, p, threshold_deg, thickness, pad_px):
    lo = v[:, :2].min(axis=0)
    hi = v[:, :2].max(axis=0)
    origin = lo - (pad_px - 0.5 - _JITTER) * p
    nx, ny = (np.ceil((hi - origin) / p).astype(int) + pad_px)
    n_pix = int(nx * ny)
    n_layers = len(mid_z)
    tri = v[f]  # (m, 3, 3)
    # 2x signed xy area; vertical triangles do not cross vertical rays
    e1 = tri[:, 1, :2] - tri[:, 0, :2]
    e2 = tri[:, 2, :2] - tri[:, 0, :2]
    area2 = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    norm = np.linalg.norm(normal, axis=1)
    keep = (np.abs(area2) > 1e-12 * max(p * p, 1e-12)) & (norm > 0)
    f, tri, area2, normal, norm = f[keep], tri[keep], area2[keep], normal[keep], norm[keep]
    cos_slope = np.abs(normal[:, 2]) / norm  # cos of the angle to the horizontal plane
    steep_enough = cos_slope < np.cos(np.radians(threshold_deg))  # slope from horizontal >= threshold
    sign = np.where(normal[:, 2] < 0, 1, -1).astype(np.int8)  # down-facing: entering the solid going up
    # pixel-index bounding boxes, then per (triangle, pixel row) the columns that can be inside
    tmin = (tri[:, :, :2].min(axis=1) - origin) / p
    tmax = (tri[:, :, :2].max(axis=1) - origin) / p
    i0 = np.ceil(tmin).astype(np.int64)
    i1 = np.floor(tmax).astype(np.int64)
    row_tri, row_iy, row_ix, row_n = _row_spans(tri, i0, i1, origin, p)
    terms = _edge_terms(v, f, tri)
    over = np.zeros((n_layers + 1) * n_pix, dtype=bool)
    cum = np.cumsum(row_n)
    start = 0
    crossings = []  # (flat (layer, pixel) index, +-1) of every ray/triangle crossing
    while start < len(row_n):
        base = cum[start - 1] if start else 0
        stop = int(np.searchsorted(cum, base + _MAX_PAIRS, side="right"))
        stop = max(stop, start + 1)
        sl = slice(start, stop)
        crossings.append(_scan_chunk(row_tri[sl], row_iy[sl], row_ix[sl], row_n[sl], terms, tri, sign,
                                     steep_enough, origin, p, nx, n_pix, mid_z, over))
        start = stop
    occ = _winding_occupancy(crossings, n_layers, n_pix).reshape(n_layers, ny, nx)
    over = over.reshape(n_layers + 1, n_pix)[:n_layers].reshape(n_layers, ny, nx)
    over[0] = False  # a surface under the first layer's middle rests on the bed
    over &= occ
    over[1:] &= ~occ[:-1]
    return LayerRaster(occ, over, origin, float(p), mid_z, np.asarray(thickness, dtype=np.float64))


def _row_spans(tri: np.ndarray, i0: np.ndarray, i1: np.ndarray, origin: np.ndarray, p: float):
    """Candidate pixels of each triangle, row by row: for every pixel row ``iy`` of a triangle's bounding box
    (``i0`` .. ``i1`` : (m, 2) int pixel indices), the columns between where the row's centre line meets the
    triangle's edges, one pixel wider each side (a superset of the centres inside; the exact test is in
    :func:`_scan_chunk`), within the box; the whole box row when the line misses every edge.

    tri : (m, 3, 3) float. Returns ``(tri_index, iy, ix_first, n_columns)``, each (R,) int64.
    """
    wy = np.maximum(i1[:, 1] - i0[:, 1] + 1, 0)
    wx = np.maximum(i1[:, 0] - i0[:, 0] + 1, 0)
    rows = np.flatnonzero(wy * wx)
    wy = wy[rows]
    row_tri = np.repeat(rows, wy)
    row_iy = np.repeat(i0[rows, 1], wy) + (np.arange(int(wy.sum())) - np.repeat(np.cumsum(wy) - wy, wy))
    y = origin[1] + row_iy * p
    x_lo = np.full(len(y), np.inf)
    x_hi = np.full(len(y), -np.inf)
    for k in range(3):
        xa, ya = tri[row_tri, k, 0], tri[row_tri, k, 1]
        xb, yb = tri[row_tri, (k + 1) % 3, 0], tri[row_tri, (k + 1) % 3, 1]
        meets = (y >= np.minimum(ya, yb)) & (y <= np.maximum(ya, yb))
        flat = ya == yb
        with np.errstate(divide="ignore", invalid="ignore"):
            x = np.where(flat, xa, xa + (y - ya) / (yb - ya) * (xb - xa))
        x_lo = np.where(meets, np.minimum(x_lo, np.where(flat, np.minimum(xa, xb), x)), x_lo)
        x_hi = np.where(meets, np.maximum(x_hi, np.where(flat, np.maximum(xa, xb), x)), x_hi)
    box0, box1 = i0[row_tri, 0], i1[row_tri, 0]
    missed = ~(x_lo <= x_hi)
    with np.errstate(invalid="ignore"):
        first = np.where(missed, box0, np.maximum(np.ceil((x_lo - origin[0]) / p) - 1, box0)).astype(np.int64)
        last = np.where(missed, box1, np.minimum(np.floor((x_hi - origin[0]) / p) + 1, box1)).astype(np.int64)
    n = np.maximum(last - first + 1, 0)
    return row_tri, row_iy, first, n


def _edge_terms(v: np.ndarray, f: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """Per triangle, for the edge opposite each vertex k taken in the canonical direction (lower vertex
    index first, so both triangles sharing an edge test it identically): its first point's x, y, its
    vector's x, y and the side of vertex k (the sign of the edge function there). Returns (3, 5, m) float."""
    out = np.empty((3, 5, len(f)))
    for k in range(3):  # edge opposite vertex k: (k+1, k+2)
        a_idx = f[:, (k + 1) % 3]
        b_idx = f[:, (k + 2) % 3]
        swap = a_idx > b_idx
        lo_idx = np.where(swap, b_idx, a_idx)
        hi_idx = np.where(swap, a_idx, b_idx)
        lo_x, lo_y = v[lo_idx, 0], v[lo_idx, 1]
        dx, dy = v[hi_idx, 0] - lo_x, v[hi_idx, 1] - lo_y
        out[k] = lo_x, lo_y, dx, dy, np.sign(dx * (tri[:, k, 1] - lo_y) - dy * (tri[:, k, 0] - lo_x))
    return out


def _scan_chunk(row_tri, row_iy, row_ix, row_n, terms, tri, sign, steep_enough, origin, p, nx, n_pix, mid_z,
                over):
    """Crossings of the pixel-centre rays with the triangles, over the candidate pixel rows of
    :func:`_row_spans` (exact edge test, ties to the edge whose opposite vertex is on its positive side):
    ``(flat, sign)``, the (layer, pixel) cell of each (layer = first middle above the crossing) and its
    winding step (k,) int8; marks the crossings of flat down-facing triangles in ``over`` ((L + 1) * n_pix,)."""
    total = int(row_n.sum())
    if total == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int8)
    t = np.repeat(row_tri, row_n)
    iy = np.repeat(row_iy, row_n)
    ix = np.repeat(row_ix, row_n) + (np.arange(total) - np.repeat(np.cumsum(row_n) - row_n, row_n))
    px = origin[0] + ix * p
    py = origin[1] + iy * p
    inside = np.ones(total, dtype=bool)
    lam = np.empty((3, total))
    for k in range(3):
        lo_x, lo_y, dx, dy, sigma = terms[k]
        e = dx[t] * (py - lo_y[t]) - dy[t] * (px - lo_x[t])
        sigma = sigma[t]
        se = sigma * e
        inside &= (se > 0) | ((se == 0) & (sigma > 0))
        lam[k] = se
    if not inside.any():
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int8)
    t = t[inside]
    lam = np.abs(lam[:, inside])
    lam /= lam.sum(axis=0)
    z = (lam * tri[:, :, 2][t].T).sum(axis=0)
    pix = iy[inside] * nx + ix[inside]
    k0 = np.searchsorted(mid_z, z, side="right")
    flat = k0 * n_pix + pix
    s = sign[t]
    m = (s > 0) & ~steep_enough[t]
    over[flat[m]] = True
    return flat, s


def _winding_occupancy(crossings, n_layers: int, n_pix: int) -> np.ndarray:
    """Occupancy (n_layers * n_pix,) bool from the crossings ``[(flat (k), sign (k) int8), ...]``: the
    winding number of each pixel's ray below each layer middle (crossings summed per layer cell, then
    up each column) is positive -- or negative for all of them when the winding volume is (open or
    inverted meshes). Integers are exact: the accumulator is the narrowest type that holds the most
    crossings of any column (so every partial sum fits); the volume sign is summed from the crossings."""
    flat = np.concatenate([c[0] for c in crossings]) if crossings else np.zeros(0, dtype=np.int64)
    sign = np.concatenate([c[1] for c in crossings]) if crossings else np.zeros(0, dtype=np.int8)
    below = flat < n_layers * n_pix  # crossings above the top layer's middle change nothing
    flat, sign = flat[below], sign[below]
    layer = flat // n_pix
    most = int(np.bincount(flat - layer * n_pix, minlength=1).max()) if len(flat) else 0
    dtype = np.int8 if most <= 127 else np.int16 if most <= 32767 else np.int32
    winding = np.zeros((n_layers, n_pix), dtype=dtype)
    np.add.at(winding.reshape(-1), flat, sign.astype(dtype))
    for k in range(1, n_layers):  # cumulative sum up the columns, layer by layer
        winding[k] += winding[k - 1]
    # sum of all winding numbers: crossing at layer j counts in layers j .. n_layers - 1
    volume = int(np.dot(sign.astype(np.int64), n_layers - layer))
    return (winding < 0 if volume < 0 else winding > 0).reshape(-1)


def contour_stats(vertices: np.ndarray, faces: np.ndarray, mid_z: np.ndarray):
    """Exact contour length and enclosed area of each layer's cross-section.

    Returns ``(length_mm (L,), area_mm2 (L,))``. The area is the shoelace sum of the oriented
    triangle/plane segments, exact for closed outward-oriented meshes.
    """
    v = np.asarray(vertices, dtype=np.float64)
    tri = v[np.asarray(faces, dtype=np.int64)]
    zs = tri[:, :, 2]
    order = np.argsort(zs, axis=1, kind="stable")
    st = np.take_along_axis(tri, order[:, :, None], axis=1)  # sorted by z
    z0, z2 = st[:, 0, 2], st[:, 2, 2]
    k_lo = np.searchsorted(mid_z, z0, side="right")
    k_hi = np.searchsorted(mid_z, z2, side="left")  # layers with z0 < mid < z2
    counts = np.maximum(k_hi - k_lo, 0)
    total = int(counts.sum())
    n_layers = len(mid_z)
    if total == 0:
        return np.zeros(n_layers), np.zeros(n_layers)
    # per crossing triangle (corners a, b, c sorted by z): x, y, z of each corner as (m,) arrays
    cut = np.flatnonzero(counts)
    counts, k_lo, st, tri = counts[cut], k_lo[cut], st[cut], tri[cut]
    (ax, ay, za_t), (bx, by, zb_t), (cx, cy, zc_t) = (np.ascontiguousarray(st[:, i].T) for i in range(3))
    span_ac = np.maximum(zc_t - za_t, 1e-300)
    span_ab = np.where(zb_t - za_t > 0, zb_t - za_t, 1.0)
    span_bc = np.where(zc_t - zb_t > 0, zc_t - zb_t, 1.0)
    # orientation: the segment direction follows n x z, n the triangle normal (the terms of np.cross)
    e1, e2 = (np.ascontiguousarray((tri[:, i] - tri[:, 0]).T) for i in (1, 2))
    dir_x = e1[2] * e2[0] - e1[0] * e2[2]  # (n x z) projected: (ny, -nx)
    dir_y = -(e1[1] * e2[2] - e1[2] * e2[1])
    # per segment (triangle t, layer k)
    t = np.repeat(np.arange(len(cut)), counts)
    k = np.repeat(k_lo, counts) + (np.arange(total) - np.repeat(np.cumsum(counts) - counts, counts))
    z = mid_z[k]
    za, zb = za_t[t], zb_t[t]
    # point on the long edge a-c
    u = (z - za) / span_ac[t]
    ax_t, ay_t = ax[t], ay[t]
    long_x = ax_t + u * (cx - ax)[t]
    long_y = ay_t + u * (cy - ay)[t]
    lower = z < zb
    w_lo = (z - za) / span_ab[t]
    w_hi = (z - zb) / span_bc[t]
    bx_t, by_t = bx[t], by[t]
    short_x = np.where(lower, ax_t + w_lo * (bx - ax)[t], bx_t + w_hi * (cx - bx)[t])
    short_y = np.where(lower, ay_t + w_lo * (by - ay)[t], by_t + w_hi * (cy - by)[t])
    seg_x, seg_y = short_x - long_x, short_y - long_y
    length = np.hypot(seg_x, seg_y)
    flip = (seg_x * dir_x[t] + seg_y * dir_y[t]) < 0
    x0, y0 = np.where(flip, short_x, long_x), np.where(flip, short_y, long_y)
    x1, y1 = np.where(flip, long_x, short_x), np.where(flip, long_y, short_y)
    cross = x0 * y1 - y0 * x1
    length_mm = np.bincount(k, weights=length, minlength=n_layers)
    area_mm2 = 0.5 * np.bincount(k, weights=cross, minlength=n_layers)
    return length_mm, np.abs(area_mm2)


def slice_polygons(vertices: np.ndarray, faces: np.ndarray, heights_z: np.ndarray, *, decimals: int = 6):
    """Shapely geometry of each cross-section at ``heights_z`` (list of (Multi)Polygon, empty when none).

    Segments are computed for all triangles at once; each layer's segments are assembled with
    ``shapely.polygonize`` and filled even-odd (a face is solid when an odd number of loops encloses it).
    """
    import shapely

    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    heights_z = np.asarray(heights_z, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] != 3 or f.ndim != 2 or f.shape[1] != 3:
        raise MeshError("mesh needs (n, 3) vertices and (m, 3) faces")
    seg_p0, seg_p1, layer = _segments(v, f, heights_z)
    out = []
    order = np.argsort(layer, kind="stable")
    bounds = np.searchsorted(layer[order], np.arange(len(heights_z) + 1))
    coords = np.round(np.stack([seg_p0, seg_p1], axis=1), decimals)
    for k in range(len(heights_z)):
        idx = order[bounds[k]:bounds[k + 1]]
        if len(idx) == 0:
            out.append(shapely.MultiPolygon())
            continue
        lines = shapely.linestrings(coords[idx])
        faces_k = shapely.get_parts(shapely.polygonize(lines))
        if len(faces_k) == 0:
            out.append(shapely.MultiPolygon())
            continue
        shells = shapely.polygons(shapely.get_exterior_ring(faces_k))
        probe = shapely.point_on_surface(faces_k)
        tree = shapely.STRtree(shells)
        hit_probe, _ = tree.query(probe, predicate="within")
        depth = np.bincount(hit_probe, minlength=len(faces_k))
        filled = faces_k[depth % 2 == 1]
        out.append(shapely.union_all(filled) if len(filled) else shapely.MultiPolygon())
    return out


def _segments(v, f, heights_z):
    tri = v[f]
    zs = tri[:, :, 2]
    order = np.argsort(zs, axis=1, kind="stable")
    st = np.take_along_axis(tri, order[:, :, None], axis=1)
    k_lo = np.searchsorted(heights_z, st[:, 0, 2], side="right")
    k_hi = np.searchsorted(heights_z, st[:, 2, 2], side="left")
    counts = np.maximum(k_hi - k_lo, 0)
    total = int(counts.sum())
    if total == 0:
        return np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0, dtype=np.int64)
    t = np.repeat(np.arange(len(tri)), counts)
    k = np.repeat(k_lo, counts) + (np.arange(total) - np.repeat(np.cumsum(counts) - counts, counts))
    z = heights_z[k]
    a, b, c = st[t, 0], st[t, 1], st[t, 2]
    u = ((z - a[:, 2]) / np.maximum(c[:, 2] - a[:, 2], 1e-300))[:, None]
    p_long = a[:, :2] + u * (c[:, :2] - a[:, :2])
    lower = z < b[:, 2]
    w_lo = ((z - a[:, 2]) / np.where(b[:, 2] - a[:, 2] > 0, b[:, 2] - a[:, 2], 1.0))[:, None]
    w_hi = ((z - b[:, 2]) / np.where(c[:, 2] - b[:, 2] > 0, c[:, 2] - b[:, 2], 1.0))[:, None]
    p_short = np.where(lower[:, None], a[:, :2] + w_lo * (b[:, :2] - a[:, :2]), b[:, :2] + w_hi * (c[:, :2] - b[:, :2]))
    return p_long, p_short, k
