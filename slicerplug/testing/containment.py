"""Point-in-mesh by vertical ray parity, vectorised (no embree needed): a test oracle.

The package itself tests only lattice points (voxel centres) and does so with
:func:`slicerplug.geometry.grid.voxelize_mesh`; this module answers for arbitrary points, with its own
crossing code and tie-break, so the tests can check the exported parts against it independently.

A point is inside a closed mesh when a ray from it crosses the surface an odd number of times. We
shoot every ray straight up (+z), so all query points that share an (x, y) share one *column* of
crossings: lattice points (voxel centres) cost almost nothing beyond the crossing computation.
Triangles are matched to columns through a uniform 2D bucket grid.
"""
from __future__ import annotations

import numpy as np

# Fraction of the xy span by which query columns are nudged, so that a ray never runs exactly
# through a mesh edge or vertex of a grid-aligned model (a double count would flip the parity).
_NUDGE = np.array([3.1415926e-7, 1.4142136e-7])
_MAX_PAIRS = 4_000_000


def points_inside(vertices: np.ndarray, faces: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Which points lie inside a closed triangle mesh.

    vertices : (nv, 3) float
    faces : (nf, 3) int, consistently wound closed surface (winding does not matter)
    points : (n, 3) float
    returns : (n,) bool
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3:
        raise ValueError(f"points must be (n, 3), got {points.shape}")
    if vertices.ndim != 2 or vertices.shape[1] != 3 or faces.ndim != 2 or faces.shape[1] != 3:
        raise ValueError("vertices must be (nv, 3) and faces (nf, 3)")
    if len(points) == 0 or len(faces) == 0:
        return np.zeros(len(points), dtype=bool)
    return _points_inside_impl(vertices, faces, points)


def _points_inside_impl(vertices, faces, points):
    lo = vertices.min(axis=0)
    hi = vertices.max(axis=0)
    inside = np.zeros(len(points), dtype=bool)
    # Points outside the mesh's bounding box are outside.
    keep = np.all((points >= lo) & (points <= hi), axis=1)
    if not keep.any():
        return inside
    idx = np.flatnonzero(keep)
    pts = points[idx]
    span = float(np.max(hi - lo)) or 1.0
    cols_xy, col_of_point = np.unique(pts[:, :2], axis=0, return_inverse=True)
    col_of_point = col_of_point.reshape(-1)
    cols_xy = cols_xy + _NUDGE * span
    crossings_col, crossings_z = _column_crossings(vertices[faces], cols_xy, lo[:2], hi[:2])
    # Count, for each point, the crossings above it in its own column (composite sort key).
    zlo, zspan = lo[2], float(hi[2] - lo[2]) or 1.0
    scale = 0.5 / zspan
    key = crossings_col + 0.25 + (crossings_z - zlo) * scale
    key.sort()
    qkey = col_of_point + 0.25 + (pts[:, 2] - zlo) * scale
    above = np.searchsorted(key, col_of_point + 1.0, side="left") - np.searchsorted(key, qkey, side="right")
    inside[idx] = (above % 2) == 1
    return inside


def _column_crossings(tri: np.ndarray, cols_xy: np.ndarray, lo_xy: np.ndarray, hi_xy: np.ndarray):
    """Crossings of vertical lines with triangles.

    tri : (m, 3, 3); cols_xy : (c, 2)
    returns : col (p,) int, z (p,) float, one entry per (column, triangle) crossing
    """
    ncol = len(cols_xy)
    area = float(np.prod(np.maximum(hi_xy - lo_xy, 1e-12)))
    cell = max(np.sqrt(area / ncol), 1e-9 * float(np.max(hi_xy - lo_xy)) + 1e-12)
    # Lattice columns: use the lattice step as cell so a cell holds about one column.
    gx = np.unique(cols_xy[:, 0])
    if len(gx) > 1:
        step = float(np.min(np.diff(gx)))
        if step > 0 and step < cell:
            cell = max(step, cell / 4)
    nx = int(np.floor((hi_xy[0] - lo_xy[0]) / cell)) + 1
    ny = int(np.floor((hi_xy[1] - lo_xy[1]) / cell)) + 1
    cxy = np.floor((cols_xy - lo_xy) / cell).astype(np.int64)
    cxy[:, 0] = np.clip(cxy[:, 0], 0, nx - 1)
    cxy[:, 1] = np.clip(cxy[:, 1], 0, ny - 1)
    cell_of_col = cxy[:, 0] * ny + cxy[:, 1]
    order = np.argsort(cell_of_col, kind="stable")
    cell_counts = np.bincount(cell_of_col, minlength=nx * ny)
    cell_start = np.concatenate([[0], np.cumsum(cell_counts)[:-1]])

    tlo = np.floor((tri[:, :, :2].min(axis=1) - lo_xy) / cell).astype(np.int64)
    thi = np.floor((tri[:, :, :2].max(axis=1) - lo_xy) / cell).astype(np.int64)
    tlo = np.maximum(tlo, 0)
    thi[:, 0] = np.minimum(thi[:, 0], nx - 1)
    thi[:, 1] = np.minimum(thi[:, 1], ny - 1)
    w = np.maximum(thi[:, 0] - tlo[:, 0] + 1, 0)
    h = np.maximum(thi[:, 1] - tlo[:, 1] + 1, 0)
    ncells = w * h
    out_col, out_z = [], []
    # Chunk triangles so the (triangle, column) pair arrays stay bounded in memory.
    csum = np.cumsum(ncells)
    start = 0
    m = len(tri)
    while start < m:
        base = csum[start - 1] if start else 0
        stop = int(np.searchsorted(csum, base + _MAX_PAIRS // 4, side="right"))
        stop = max(stop, start + 1)
        sl = slice(start, min(stop, m))
        _chunk(tri[sl], tlo[sl], w[sl], ncells[sl], ny, cell_counts, cell_start, order, cols_xy, out_col, out_z)
        start = stop
    if not out_col:
        return np.zeros(0, dtype=np.float64), np.zeros(0)
    return np.concatenate(out_col).astype(np.float64), np.concatenate(out_z)


def _chunk(tri, tlo, w, ncells, ny, cell_counts, cell_start, order, cols_xy, out_col, out_z):
    total = int(ncells.sum())
    if total == 0:
        return
    t_of = np.repeat(np.arange(len(tri)), ncells)
    first = np.concatenate([[0], np.cumsum(ncells)[:-1]])
    off = np.arange(total) - np.repeat(first, ncells)
    wt = w[t_of]
    cx = tlo[t_of, 0] + off % wt
    cy = tlo[t_of, 1] + off // wt
    cells = cx * ny + cy
    cnt = cell_counts[cells]
    keep = cnt > 0
    t_of, cells, cnt = t_of[keep], cells[keep], cnt[keep]
    if len(t_of) == 0:
        return
    t2 = np.repeat(t_of, cnt)
    first2 = np.concatenate([[0], np.cumsum(cnt)[:-1]])
    off2 = np.arange(len(t2)) - np.repeat(first2, cnt)
    col = order[np.repeat(cell_start[cells], cnt) + off2]
    p = cols_xy[col]
    a, b, c = tri[t2, 0], tri[t2, 1], tri[t2, 2]
    w0 = (b[:, 0] - a[:, 0]) * (p[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (p[:, 0] - a[:, 0])
    w1 = (c[:, 0] - b[:, 0]) * (p[:, 1] - b[:, 1]) - (c[:, 1] - b[:, 1]) * (p[:, 0] - b[:, 0])
    w2 = (a[:, 0] - c[:, 0]) * (p[:, 1] - c[:, 1]) - (a[:, 1] - c[:, 1]) * (p[:, 0] - c[:, 0])
    s = w0 + w1 + w2
    hit = (s != 0) & (((w0 >= 0) & (w1 >= 0) & (w2 >= 0)) | ((w0 <= 0) & (w1 <= 0) & (w2 <= 0)))
    if not hit.any():
        return
    z = (w1[hit] * a[hit, 2] + w2[hit] * b[hit, 2] + w0[hit] * c[hit, 2]) / s[hit]
    out_col.append(col[hit])
    out_z.append(z)
