"""Occupancy grids, in the input frame and in a frame whose axis 0 is an up-vector.

One code path for 2D and 3D: a 2D shape is a raster (nx, ny), a 3D shape a voxel grid (nx, ny, nz),
and an up-vector is a unit vector in R^d. The *samples* of the paper (§4, uniform interior point
samples) are the centres of the occupied cells of the base grid.

A :class:`DirectionGrid` re-rasterises the same shape in a rotated frame ``R`` (rows orthonormal,
``R[0] = up``) at the same pitch: cell centres are mapped back to the input frame and looked up in
the base grid, so every rotated cell knows which sample it stands for (hole-free, unlike binning
rotated samples). Every sample is guaranteed to own at least the rotated cell it falls in.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class BaseGrid:
    """Occupancy of a shape on a regular grid in the input frame.

    occ : (nx, ny[, nz]) bool
    origin : (d,) float — centre of cell (0, 0[, 0]) in input coordinates
    pitch : float — cell edge length
    sample_id : (nx, ny[, nz]) int32 — index into ``samples`` or -1 outside
    samples : (n, d) float — centres of the occupied cells
    sample_index : (n, d) int — grid index of each sample
    inside : optional ``inside(R, axes, dims) -> (c,) bool`` — exact occupancy of the centres of a rotated
        raster (``axes[a]`` : (dims[a],) centre coordinates along rotated axis a; cells in C order)
        given in the frame of rotation ``R``; rotated rasters then follow the true boundary instead
        of the staircase of the axis-aligned grid
    """

    occ: np.ndarray
    origin: np.ndarray
    pitch: float
    sample_id: np.ndarray
    samples: np.ndarray
    sample_index: np.ndarray
    inside: object = None
    tree: object = None  # scipy cKDTree of the samples (nearest-sample look-ups)

    @property
    def dim(self) -> int:
        return self.occ.ndim

    @property
    def n(self) -> int:
        return len(self.samples)


def pitch_for(size: float, dim: int, n_samples: int) -> float:
    """Grid pitch giving about ``n_samples`` occupied cells for a shape of area/volume ``size``."""
    return float((size / max(n_samples, 1)) ** (1.0 / dim))


def rasterize_polygon(polygon, pitch: float) -> tuple[np.ndarray, np.ndarray]:
    """Cells of a shapely (Multi)Polygon whose centre lies inside it.

    Returns occ : (nx, ny) bool and origin : (2,) the centre of cell (0, 0).
    """
    import shapely

    x0, y0, x1, y1 = polygon.bounds
    origin = np.array([x0 + pitch / 2, y0 + pitch / 2])
    nx = max(int(np.ceil((x1 - x0) / pitch)), 1)
    ny = max(int(np.ceil((y1 - y0) / pitch)), 1)
    xs = origin[0] + pitch * np.arange(nx)
    ys = origin[1] + pitch * np.arange(ny)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    shapely.prepare(polygon)
    occ = shapely.contains_xy(polygon, gx.ravel(), gy.ravel()).reshape(nx, ny)
    return occ, origin


def voxelize_mesh(vertices: np.ndarray, faces: np.ndarray, pitch: float, *, origin: np.ndarray | None = None,
                  dims=None) -> tuple[np.ndarray, np.ndarray]:
    """Voxels of a closed triangle mesh whose centre lies inside it, by column parity along z.

    Every triangle is rasterised onto the (x, y) column centres it covers (vectorised over
    triangles); a voxel centre is inside when an odd number of its column's crossings lies below it
    (a running count of crossings along each column, no sort).

    vertices : (v, 3) float, faces : (f, 3) int; origin (centre of voxel 0) and dims default to the
    mesh's bounding box. Returns occ : (nx, ny, nz) bool, origin : (3,).
    """
    if origin is None:
        lo = vertices.min(axis=0)
        hi = vertices.max(axis=0)
        origin = lo + pitch / 2
        dims = np.maximum(np.ceil((hi - lo) / pitch).astype(int), 1)
    origin = np.asarray(origin, dtype=float)
    nx, ny, nz = (int(d) for d in dims)
    # column index range covered by each triangle's xy bounding box (column centres at origin + i*pitch):
    # the vertices scaled once, the three corners compared pairwise (a min over a (f, 3) axis is strided)
    vxy = (vertices[:, :2] - origin[:2]) / pitch
    c0, c1, c2 = vxy[faces[:, 0]], vxy[faces[:, 1]], vxy[faces[:, 2]]
    tmin = np.maximum(np.ceil(np.minimum(np.minimum(c0, c1), c2) - 1e-9).astype(np.int64), 0)
    tmax = np.minimum(np.floor(np.maximum(np.maximum(c0, c1), c2) + 1e-9).astype(np.int64), [nx - 1, ny - 1])
    spans = np.maximum(tmax - tmin + 1, 0)
    counts = spans[:, 0] * spans[:, 1]
    keep = counts > 0
    tri, tmin, spans, counts = vertices[faces[keep]], tmin[keep], spans[keep], counts[keep]
    a = tri[:, 0]
    v0 = tri[:, 1, :2] - a[:, :2]
    v1 = tri[:, 2, :2] - a[:, :2]
    det = v0[:, 0] * v1[:, 1] - v0[:, 1] * v1[:, 0]
    keep = np.abs(det) > 1e-18  # triangles seen edge-on cross no column
    # what every (triangle, column) pair needs, per triangle once, gathered in one take per pair:
    # corner a (x, y), edges v0, v1 (x, y), det, a's z and the edges' z rises, column range start, span
    per_tri = np.stack([a[:, 0], a[:, 1], v0[:, 0], v0[:, 1], v1[:, 0], v1[:, 1], det, a[:, 2],
                        tri[:, 1, 2] - a[:, 2], tri[:, 2, 2] - a[:, 2], tmin[:, 0], tmin[:, 1], spans[:, 1]],
                       axis=1)[keep]
    counts = counts[keep]
    owner = np.repeat(np.arange(len(per_tri)), counts)
    local = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
    g = per_tri[owner]  # (pairs, 13)
    span1 = g[:, 12].astype(np.int64)
    ci = g[:, 10].astype(np.int64) + local // span1
    cj = g[:, 11].astype(np.int64) + local % span1
    # barycentric coordinates in xy; a tiny consistent tie-break avoids double counting shared edges
    wx = origin[0] + ci * pitch - g[:, 0] + 1e-9 * pitch
    wy = origin[1] + cj * pitch - g[:, 1] + 3.7e-9 * pitch
    l1 = (wx * g[:, 5] - wy * g[:, 4]) / g[:, 6]
    l2 = (g[:, 2] * wy - g[:, 3] * wx) / g[:, 6]
    inside = (l1 >= 0) & (l2 >= 0) & (l1 + l2 <= 1)
    g, l1, l2 = g[inside], l1[inside], l2[inside]
    z = g[:, 7] + l1 * g[:, 8] + l2 * g[:, 9]
    col = (ci * ny + cj)[inside]
    # voxel centre k of a column is inside when an odd number of crossings lies below it: a crossing
    # at s pitches above centre 0 flips every centre k > s, i.e. k >= floor(s) + 1 (a flip count per
    # (column, first flipped k), then a running sum along the column)
    first = np.clip(np.floor((z - origin[2]) / pitch).astype(np.int64) + 1, 0, nz)
    flips = np.bincount(col * (nz + 1) + first, minlength=nx * ny * (nz + 1)).reshape(nx * ny, nz + 1)
    occ = (np.cumsum(flips[:, :nz], axis=1) % 2) == 1
    return occ.reshape(nx, ny, nz), origin


def polygon_inside(polygon):
    """Exact occupancy test for :class:`BaseGrid` from a shapely (Multi)Polygon."""
    import shapely

    shapely.prepare(polygon)

    def inside(R: np.ndarray, axes, dims) -> np.ndarray:
        x = _rotated_centres(axes, R)
        return shapely.contains_xy(polygon, x[0].ravel(), x[1].ravel())

    return inside


def mesh_inside(vertices: np.ndarray, faces: np.ndarray, pitch: float):
    """Exact occupancy test for :class:`BaseGrid` from a closed mesh (voxelised in the rotated frame)."""

    def inside(R: np.ndarray, axes, dims) -> np.ndarray:
        occ, _ = voxelize_mesh(vertices @ R.T, faces, pitch, origin=np.array([a[0] for a in axes]), dims=dims)
        return occ.ravel()

    return inside


def base_grid(occ: np.ndarray, origin: np.ndarray, pitch: float, *, inside=None) -> BaseGrid:
    """Index the occupied cells of ``occ`` as samples (``inside``: see :class:`BaseGrid`)."""
    idx = np.argwhere(occ)
    sample_id = np.full(occ.shape, -1, dtype=np.int32)
    sample_id[tuple(idx.T)] = np.arange(len(idx), dtype=np.int32)
    samples = origin[None, :] + pitch * idx
    tree = None
    if inside is not None:
        from scipy.spatial import cKDTree

        tree = cKDTree(samples)
    return BaseGrid(occ=occ, origin=np.asarray(origin, float), pitch=float(pitch), sample_id=sample_id,
                    samples=samples, sample_index=idx, inside=inside, tree=tree)


def frame(up: np.ndarray) -> np.ndarray:
    """Orthonormal (d, d) rotation whose row 0 is ``up`` (deterministic for a given up)."""
    up = np.asarray(up, dtype=float)
    up = up / np.linalg.norm(up)
    if up.shape == (2,):
        return np.array([up, [-up[1], up[0]]])
    helper = np.eye(3)[int(np.argmin(np.abs(up)))]
    e1 = np.cross(up, helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(up, e1)
    return np.array([up, e1, e2])


@dataclass(frozen=True)
class DirectionGrid:
    """The shape re-rasterised in a frame whose axis 0 is ``up``.

    cell_sample : (H, W[, D]) int32 — sample standing for each rotated cell, -1 outside
    sample_cell : (n,) int64 — flat index of the rotated cell each sample falls in
    rotation : (d, d) — rows: up, then the base-plane axes
    lo : (d,) — rotated coordinates of the corner of cell 0
    """

    up: np.ndarray
    rotation: np.ndarray
    lo: np.ndarray
    cell_sample: np.ndarray
    sample_cell: np.ndarray

    @property
    def occ(self) -> np.ndarray:
        return self.cell_sample >= 0

    def flipped(self) -> "DirectionGrid":
        """The same raster seen along ``-up`` (rows reversed; no re-rasterisation)."""
        H = self.cell_sample.shape[0]
        C = self.cell_sample[0].size
        h, c = np.divmod(self.sample_cell, C)
        R = self.rotation.copy()
        R[0] = -R[0]
        return DirectionGrid(up=-self.up, rotation=R, lo=self.lo, cell_sample=self.cell_sample[::-1],
                             sample_cell=(H - 1 - h) * C + c)


class DirectionGrids:
    """Rotated rasters of one base grid, computed once per up-vector (``u`` and ``-u`` share one)."""

    def __init__(self, grid: BaseGrid, seed_grids: dict | None = None, *, tol_deg: float = 0.01):
        self.grid = grid
        self._axes: list[np.ndarray] = []
        self._grids: list[DirectionGrid] = []
        self._cos = float(np.cos(np.radians(tol_deg)))
        for dg in (seed_grids or []):
            self._axes.append(dg.up)
            self._grids.append(dg)

    def __call__(self, up: np.ndarray) -> DirectionGrid:
        up = np.asarray(up, dtype=float)
        up = up / np.linalg.norm(up)
        if self._axes:
            dots = np.array(self._axes) @ up
            i = int(np.argmax(np.abs(dots)))
            if abs(dots[i]) >= self._cos:
                return self._grids[i] if dots[i] > 0 else self._grids[i].flipped()
        dg = direction_grid(self.grid, up)
        self._axes.append(dg.up)
        self._grids.append(dg)
        return dg


def _rotated_centres(axes, R: np.ndarray) -> list[np.ndarray]:
    """Base-frame coordinates of the centres of a rotated raster, one broadcast array per base axis.

    axes : d arrays, ``axes[a]`` (dims[a],) the centres along rotated axis a; R : (d, d) rows = rotated axes.
    Returns d arrays of shape ``dims``: ``x_b = sum_a axes[a] * R[a, b]`` (no (cells, d) temporaries).
    """
    d = len(axes)
    out = []
    for b in range(d):
        acc = None
        for a in range(d):
            shape = [1] * d
            shape[a] = -1
            term = (axes[a] * R[a, b]).reshape(shape)
            acc = term if acc is None else acc + term
        out.append(acc)
    return out


def direction_grid(grid: BaseGrid, up: np.ndarray, *, mask: np.ndarray | None = None) -> DirectionGrid:
    """Re-rasterise the (optionally masked) samples of ``grid`` in the frame of ``up``.

    mask : (n,) bool — keep only these samples (others are outside).
    Each rotated cell takes the sample of the base cell its centre falls in (nearest centre), or, where
    the exact test ``grid.inside`` says the centre is inside but that base cell is empty, the nearest
    sample; every sample keeps at least the rotated cell it falls in.
    """
    R = frame(up)
    pitch = grid.pitch
    q = grid.samples @ R.T
    lo = q.min(axis=0) - pitch
    dims = np.ceil((q.max(axis=0) + pitch - lo) / pitch).astype(int) + 1
    axes = [lo[a] + pitch * (np.arange(dims[a]) + 0.5) for a in range(grid.dim)]
    shape = np.array(grid.occ.shape)
    flat = np.zeros(tuple(dims), dtype=np.int64)
    inb = np.ones(tuple(dims), dtype=bool)
    centres = _rotated_centres(axes, R)
    for b, xb in enumerate(centres):
        ib = np.rint((xb - grid.origin[b]) / pitch).astype(np.int64)
        inb &= (ib >= 0) & (ib < shape[b])
        flat = flat * shape[b] + ib
    inb = inb.ravel()
    cell_sample = np.full(inb.size, -1, dtype=np.int32)
    cell_sample[inb] = grid.sample_id.ravel()[flat.ravel()[inb]]
    if grid.inside is not None:
        exact = grid.inside(R, axes, tuple(dims))
        cell_sample[~exact] = -1
        lost = np.flatnonzero(exact & (cell_sample < 0))
        if len(lost):  # inside the shape but its nearest base cell is not: the nearest sample
            x = np.stack([c.ravel()[lost] for c in centres], axis=1)
            _, j = grid.tree.query(x, k=1)
            cell_sample[lost] = j
    sc_idx = np.floor((q - lo) / pitch).astype(np.int64)
    sample_cell = np.ravel_multi_index(tuple(sc_idx.T), tuple(dims))
    if mask is not None:
        gone = cell_sample >= 0
        gone[gone] = ~mask[cell_sample[gone]]
        cell_sample[gone] = -1
    empty = cell_sample[sample_cell] < 0
    if mask is not None:
        empty &= mask
    cell_sample[sample_cell[empty]] = np.flatnonzero(empty)
    return DirectionGrid(up=R[0], rotation=R, lo=lo, cell_sample=cell_sample.reshape(tuple(dims)),
                         sample_cell=sample_cell)
