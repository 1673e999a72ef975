"""Independent fine-grid evaluator of pyramidality, eq. (3)-(4) of the paper (§4.3).

For a part P and an up-vector u: the base is the plane (line in 2D) through P's lowest point along
u; in every column parallel to u the *projected region* runs from the base up to P's highest point
in that column; the *pyramidal deficit* is the projected region outside P, and

    pym(P, u) = 1 - deficit / projected = size / projected.

Columns are sampled on a uniform grid of spacing ``pitch`` across u (a line of columns in 2D, a
square grid of rays in 3D); along each column the boundary crossings are computed exactly from the
polygon edges / mesh triangles, so heights carry no grid error. The length of P inside a column is
``sum(exit heights) - sum(entry heights)`` (entries are crossings of boundary pieces facing down,
exits of pieces facing up), which needs no sorting. Columns whose entries and exits do not
balance (a ray grazing an edge in 3D) are skipped.

This module does not share code with the decomposition engine; tests and benchmarks use it to
check parts on their own.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely
import trimesh

__all__ = ["PyramidalMeasures", "pyramidal_measures", "pyramidality", "best_pyramidality", "candidate_ups",
           "coverage_and_overlap"]

_RAY_OFFSET = (0.3183098861837907, 0.6180339887498949)  # irrational fractions: rays avoid mesh edges
_MAX_CANDIDATES = 4_000_000                            # grid-point / triangle tests per chunk


@dataclass(frozen=True)
class PyramidalMeasures:
    """pym (dimensionless), and the sampled size, projected and deficit area (2D) / volume (3D)."""

    pym: float
    size: float
    projected: float
    deficit: float


def _as_geometry(geometry):
    mesh = getattr(geometry, "mesh", None)
    polygon = getattr(geometry, "polygon", None)
    if mesh is not None:
        return mesh
    if polygon is not None:
        return polygon
    return geometry


def _default_pitch(extent, dim):
    return float(np.max(extent)) / (400.0 if dim == 2 else 120.0)


def pyramidal_measures(geometry, up, *, pitch: float | None = None) -> PyramidalMeasures:
    """Pyramidality of a shapely (Multi)Polygon or a watertight trimesh along ``up``.

    Parameters
    ----------
    geometry : shapely.Polygon | shapely.MultiPolygon | trimesh.Trimesh | slicerplug.input.shape.Shape
    up : (d,) float
        Up-vector (normalised here).
    pitch : float, optional
        Column spacing in input units; default: the largest extent / 400 (2D) or / 120 (3D).
    """
    geometry = _as_geometry(geometry)
    if isinstance(geometry, trimesh.Trimesh):
        dim, extent = 3, geometry.extents
    elif isinstance(geometry, shapely.Polygon | shapely.MultiPolygon):
        dim = 2
        b = geometry.bounds
        extent = np.array([b[2] - b[0], b[3] - b[1]])
    else:
        raise TypeError(f"expected a shapely polygon or a trimesh.Trimesh, got {type(geometry).__name__}")
    up = np.asarray(up, dtype=np.float64).ravel()
    if up.shape != (dim,) or not np.isfinite(up).all() or np.linalg.norm(up) == 0:
        raise ValueError(f"up must be a non-zero vector of length {dim}, got {up}")
    up = up / np.linalg.norm(up)
    if pitch is None:
        pitch = _default_pitch(extent, dim)
    if not pitch > 0:
        raise ValueError(f"pitch must be positive, got {pitch}")
    if dim == 2:
        return _measures_2d(geometry, up, float(pitch))
    return _measures_3d(geometry, up, float(pitch))


def pyramidality(geometry, up, *, pitch: float | None = None) -> float:
    """pym(P, u) = 1 - deficit / projected (eq. 4); see :func:`pyramidal_measures`."""
    return pyramidal_measures(geometry, up, pitch=pitch).pym


def _result(length, count, top, h0, pitch_area):
    valid = (count == 0) & np.isfinite(top)
    size = float(length[valid].sum()) * pitch_area
    projected = float((top[valid] - h0).sum()) * pitch_area
    if projected <= 0:
        return PyramidalMeasures(0.0, 0.0, 0.0, 0.0)
    pym = min(1.0, size / projected)
    return PyramidalMeasures(pym, size, projected, max(projected - size, 0.0))


def _segments_2d(geometry):
    """(a, b) : (s, 2) float, boundary segments with the solid on their left."""
    a, b = [], []
    for poly in shapely.get_parts(geometry):
        poly = shapely.geometry.polygon.orient(poly, 1.0)
        for ring in (poly.exterior, *poly.interiors):
            xy = np.asarray(ring.coords)[:, :2]
            a.append(xy[:-1])
            b.append(xy[1:])
    if not a:
        return np.zeros((0, 2)), np.zeros((0, 2))
    return np.vstack(a), np.vstack(b)


def _measures_2d(geometry, up, pitch):
    a, b = _segments_2d(geometry)
    if len(a) == 0:
        return PyramidalMeasures(0.0, 0.0, 0.0, 0.0)
    across = np.array([-up[1], up[0]])
    ta, tb = a @ across, b @ across
    ha, hb = a @ up, b @ up
    h0 = min(ha.min(), hb.min())
    origin = min(ta.min(), tb.min()) - 0.5 * pitch
    lo, hi = np.minimum(ta, tb), np.maximum(ta, tb)
    k0 = np.ceil((lo - origin) / pitch).astype(np.int64)       # columns t_k in [lo, hi)
    k1 = np.ceil((hi - origin) / pitch).astype(np.int64)
    n = np.maximum(k1 - k0, 0)
    seg = np.repeat(np.arange(len(a)), n)
    k = k0[seg] + (np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n))
    t = origin + k * pitch
    s = (t - ta[seg]) / (tb[seg] - ta[seg])
    h = ha[seg] + s * (hb[seg] - ha[seg])
    d = b - a
    facing_up = (d[:, 1] * up[0] - d[:, 0] * up[1]) > 0      # outward normal (dy, -dx) . up
    sign = np.where(facing_up, 1.0, -1.0)[seg]
    cols = int(k.max()) + 1 if len(k) else 0
    length = np.bincount(k, weights=sign * h, minlength=cols)
    count = np.bincount(k, weights=sign, minlength=cols).round()
    top = np.full(cols, -np.inf)
    np.maximum.at(top, k, h)
    return _result(length, count, top, h0, pitch)


def _frame(up):
    """(e1, e2): an orthonormal pair with (e1, e2, up) right-handed."""
    helper = np.array([1.0, 0.0, 0.0]) if abs(up[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(helper, up)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(up, e1)


def _ray_grid(meshes, up, pitch):
    """(e1, e2, ox, oy, nx, ny): a square grid of rays along ``up`` covering all ``meshes``."""
    e1, e2 = _frame(up)
    pts = np.vstack([np.asarray(m.vertices, dtype=np.float64) for m in meshes])
    x, y = pts @ e1, pts @ e2
    ox = x.min() - pitch * _RAY_OFFSET[0]
    oy = y.min() - pitch * _RAY_OFFSET[1]
    nx = int(np.floor((x.max() - ox) / pitch)) + 2
    ny = int(np.floor((y.max() - oy) / pitch)) + 2
    return e1, e2, ox, oy, nx, ny


def _ray_hits(mesh, up, pitch, grid):
    """Crossings of the grid rays with the mesh surface.

    Returns ray (k,) int (index ``i * ny + j``), z (k,) float height along ``up`` and sign (k,)
    float: +1 where the surface faces up (the ray leaves the solid), -1 where it enters.
    """
    e1, e2, ox, oy, _, ny = grid
    tri = np.asarray(mesh.triangles, dtype=np.float64)        # (F, 3, 3)
    x, y, h = tri @ e1, tri @ e2, tri @ up                    # (F, 3) each
    area2 = (x[:, 1] - x[:, 0]) * (y[:, 2] - y[:, 0]) - (x[:, 2] - x[:, 0]) * (y[:, 1] - y[:, 0])
    keep = np.abs(area2) > 1e-14 * pitch * pitch
    x, y, h, area2 = x[keep], y[keep], h[keep], area2[keep]
    i0 = np.ceil((x.min(1) - ox) / pitch).astype(np.int64)
    i1 = np.floor((x.max(1) - ox) / pitch).astype(np.int64)
    j0 = np.ceil((y.min(1) - oy) / pitch).astype(np.int64)
    j1 = np.floor((y.max(1) - oy) / pitch).astype(np.int64)
    ni, nj = np.maximum(i1 - i0 + 1, 0), np.maximum(j1 - j0 + 1, 0)
    cost = ni * nj
    csum = np.cumsum(cost)
    out = []
    start = 0
    while start < len(cost):
        done = csum[start - 1] if start else 0
        stop = max(int(np.searchsorted(csum, done + _MAX_CANDIDATES, side="right")), start + 1)
        sl = slice(start, stop)
        out.append(_scan_chunk(x[sl], y[sl], h[sl], area2[sl], i0[sl], j0[sl], ni[sl], nj[sl], ox, oy, pitch, ny))
        start = stop
    if not out:
        return np.zeros(0, np.int64), np.zeros(0), np.zeros(0)
    return tuple(np.concatenate(a) for a in zip(*out))


def _measures_3d(mesh, up, pitch):
    if len(mesh.faces) == 0:
        return PyramidalMeasures(0.0, 0.0, 0.0, 0.0)
    grid = _ray_grid([mesh], up, pitch)
    ray, z, sign = _ray_hits(mesh, up, pitch, grid)
    rays = grid[4] * grid[5]
    length = np.bincount(ray, weights=sign * z, minlength=rays)
    count = np.bincount(ray, weights=sign, minlength=rays).round()
    top = np.full(rays, -np.inf)
    np.maximum.at(top, ray, z)
    h0 = float((np.asarray(mesh.vertices) @ up).min())
    return _result(length, count, top, h0, pitch * pitch)


def _scan_chunk(x, y, h, area2, i0, j0, ni, nj, ox, oy, pitch, ny):
    """(ray, z, sign) crossings of the grid rays with a chunk of (projected) triangles."""
    cost = ni * nj
    total = int(cost.sum())
    if total == 0:
        return np.zeros(0, np.int64), np.zeros(0), np.zeros(0)
    t = np.repeat(np.arange(len(cost)), cost)
    local = np.arange(total) - np.repeat(np.cumsum(cost) - cost, cost)
    i = i0[t] + local // nj[t]
    j = j0[t] + local % nj[t]
    px, py = ox + i * pitch, oy + j * pitch
    xt, yt = x[t], y[t]
    # barycentric weights from edge functions, normalised by the signed doubled area
    w0 = ((xt[:, 1] - px) * (yt[:, 2] - py) - (xt[:, 2] - px) * (yt[:, 1] - py)) / area2[t]
    w1 = ((xt[:, 2] - px) * (yt[:, 0] - py) - (xt[:, 0] - px) * (yt[:, 2] - py)) / area2[t]
    w2 = 1.0 - w0 - w1
    inside = (w0 >= 0) & (w1 >= 0) & (w2 >= 0)
    t, i, j = t[inside], i[inside], j[inside]
    ht = h[t]
    z = w0[inside] * ht[:, 0] + w1[inside] * ht[:, 1] + w2[inside] * ht[:, 2]
    return i * ny + j, z, np.sign(area2[t])                  # sign > 0: faces up (an exit)


def coverage_and_overlap(geometry, parts, *, pitch: float | None = None, up=None) -> tuple[float, float]:
    """How well ``parts`` tile ``geometry``: (coverage_error, overlap), both / the shape's size.

    coverage_error = size of (union of parts) XOR geometry; overlap = size covered by two or more
    parts. 2D: exact, with shapely. 3D: along a grid of rays (spacing ``pitch``, default the
    largest extent / 150, direction ``up``, default z) with exact crossings per ray, so parts
    sharing a cut face are handled without mesh booleans.
    """
    geometry = _as_geometry(geometry)
    parts = [_as_geometry(p) for p in parts]
    if isinstance(geometry, shapely.Geometry):
        union = shapely.union_all(parts) if parts else shapely.MultiPolygon()
        size = geometry.area
        pair = [parts[i].intersection(parts[j]) for i in range(len(parts)) for j in range(i)]
        multi = shapely.union_all(pair).area if pair else 0.0
        return float(union.symmetric_difference(geometry).area / size), float(multi / size)
    up = np.array([0.0, 0.0, 1.0]) if up is None else np.asarray(up, dtype=np.float64) / np.linalg.norm(up)
    if pitch is None:
        pitch = float(np.max(geometry.extents)) / 150.0
    grid = _ray_grid([geometry, *parts], up, pitch)
    rays, zs, dw, dp = [], [], [], []
    for k, mesh in enumerate([geometry, *parts]):
        ray, z, sign = _ray_hits(mesh, up, pitch, grid)
        rays.append(ray)
        zs.append(z)
        dw.append(-sign if k == 0 else np.zeros_like(sign))  # entering (sign -1) adds one
        dp.append(np.zeros_like(sign) if k == 0 else -sign)
    ray, z, dw, dp = (np.concatenate(a) for a in (rays, zs, dw, dp))
    order = np.lexsort((z, ray))
    ray, z, dw, dp = ray[order], z[order], dw[order], dp[order]
    inside_w, inside_p = np.cumsum(dw), np.cumsum(dp)       # state after each event
    span = np.where(ray[1:] == ray[:-1], z[1:] - z[:-1], 0.0)
    w, p = inside_w[:-1] > 0.5, inside_p[:-1]
    area = pitch * pitch
    size = float(np.sum(span[w])) * area
    xor = float(np.sum(span[w != (p > 0.5)])) * area
    multi = float(np.sum(span[p > 1.5])) * area
    return xor / size, multi / size


def candidate_ups(geometry, *, n: int = 256, boundary: int = 64) -> np.ndarray:
    """(k, d) unit up-vectors to search: ``n`` uniform ones plus, both ways, the normals of the
    ``boundary`` longest edges (2D) / largest face groups (3D), where flat bases live."""
    geometry = _as_geometry(geometry)
    if isinstance(geometry, trimesh.Trimesh):
        k = np.arange(n) + 0.5
        phi = np.arccos(1 - 2 * k / n)
        theta = np.pi * (1 + 5**0.5) * k
        uniform = np.column_stack([np.cos(theta) * np.sin(phi), np.sin(theta) * np.sin(phi), np.cos(phi)])
        normals = np.asarray(geometry.face_normals)
        weights = np.asarray(geometry.area_faces)
        keys = np.round(normals, 3)
        uniq, inv = np.unique(keys, axis=0, return_inverse=True)
        w = np.bincount(inv.ravel(), weights=weights)
        picked = uniq[np.argsort(-w)[:boundary]]
    else:
        ang = np.linspace(0, 2 * np.pi, n, endpoint=False)
        uniform = np.column_stack([np.cos(ang), np.sin(ang)])
        a, b = _segments_2d(geometry)
        d = b - a
        lengths = np.linalg.norm(d, axis=1)
        order = np.argsort(-lengths)[:boundary]
        picked = np.column_stack([d[order, 1], -d[order, 0]])
    picked = picked[np.linalg.norm(picked, axis=1) > 0]
    picked = picked / np.linalg.norm(picked, axis=1, keepdims=True)
    return np.vstack([uniform, picked, -picked])


def best_pyramidality(geometry, *, ups=None, pitch: float | None = None, refine: bool = True):
    """(pym, up): the best single-direction pyramidality over ``ups`` (default
    :func:`candidate_ups`), optionally refined by a small local search around the best."""
    geometry = _as_geometry(geometry)
    if ups is None:
        ups = candidate_ups(geometry)
    ups = np.asarray(ups, dtype=np.float64)
    scores = np.array([pyramidality(geometry, u, pitch=pitch) for u in ups])
    best = int(np.argmax(scores))
    pym, up = float(scores[best]), ups[best] / np.linalg.norm(ups[best])
    if refine:
        step = 0.05
        for _ in range(12):
            trial = up + step * _perturbations(up)
            trial /= np.linalg.norm(trial, axis=1, keepdims=True)
            s = np.array([pyramidality(geometry, u, pitch=pitch) for u in trial])
            if s.max() > pym:
                pym, up = float(s.max()), trial[int(np.argmax(s))]
            else:
                step /= 2
    return pym, up


def _perturbations(up):
    if len(up) == 2:
        return np.array([[-up[1], up[0]], [up[1], -up[0]]])
    e1, e2 = _frame(up)
    return np.array([e1, -e1, e2, -e2, (e1 + e2) / 2**0.5, -(e1 + e2) / 2**0.5])
