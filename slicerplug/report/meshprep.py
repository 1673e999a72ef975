"""Meshes made drawable for the pictures: the closed surface of a voxel set, and a decimation that keeps
thin walls (used by :mod:`.picture`)."""
from __future__ import annotations

import numpy as np


def voxel_surface(occ: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The boundary of a voxel set as triangles wound outward.

    occ : (nx, ny, nz) bool -> vertices (v, 3) float in voxel-corner units (voxel (i, j, k) spans
    [i, i+1] x [j, j+1] x [k, k+1]), faces (f, 3) int.
    """
    occ = np.pad(np.asarray(occ, dtype=bool), 1)
    quads = []
    for axis in range(3):
        for side in (-1, 1):
            nb = np.roll(occ, -side, axis=axis)
            cells = np.argwhere(occ & ~nb) - 1  # back to unpadded indices
            if len(cells) == 0:
                continue
            a, b = [(axis + 1) % 3, (axis + 2) % 3]
            base = cells.astype(np.float64)
            base[:, axis] += 1.0 if side > 0 else 0.0
            corners = np.repeat(base[:, None, :], 4, axis=1)
            for c, (da, db) in enumerate(((0, 0), (1, 0), (1, 1), (0, 1))):
                corners[:, c, a] += da
                corners[:, c, b] += db
            if side < 0:  # (a, b, axis) is right-handed: counter-clockwise seen from +axis
                corners = corners[:, ::-1]
            quads.append(corners)
    if not quads:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    q = np.concatenate(quads)
    verts, inv = np.unique(q.reshape(-1, 3), axis=0, return_inverse=True)
    idx = inv.reshape(-1, 4)
    faces = np.concatenate([idx[:, [0, 1, 2]], idx[:, [0, 2, 3]]])
    return verts, faces.astype(np.int64)


# ---------------------------------------------------------------------------------------- geometry


def cluster_decimate(vertices: np.ndarray, faces: np.ndarray, *, max_faces: int) -> tuple[np.ndarray, np.ndarray]:
    """Vertex-clustering decimation to at most about ``max_faces`` faces (a picture's worth).

    vertices : (v, 3); faces : (f, 3) -> (v', 3), (f', 3). Vertices in one cell of a regular grid
    that face the same way (the dominant axis of their normal, with its sign) merge into their
    mean, so the two sides of a wall thinner than a cell stay apart; faces that collapse or repeat
    are dropped. Meshes already small enough are returned as they are.
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    if len(f) <= max_faces:
        return v, f
    fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])  # area-weighted face normals
    vn = np.stack([np.bincount(f.ravel(), weights=np.repeat(fn[:, k], 3), minlength=len(v)) for k in range(3)],
                  axis=1)
    axis = np.abs(vn).argmax(axis=1)
    facing = 2 * axis + (vn[np.arange(len(v)), axis] > 0)  # 0..5
    lo = v.min(axis=0)
    size = float(np.ptp(v, axis=0).max()) or 1.0
    cells_per_side = 1.6 * np.sqrt(max_faces)
    best = (v, f)
    for _ in range(6):
        cell = np.floor((v - lo) / (size / cells_per_side)).astype(np.int64)
        side = int(cell.max()) + 1
        key = ((cell[:, 0] * side + cell[:, 1]) * side + cell[:, 2]) * 6 + facing
        _, cluster, counts = np.unique(key, return_inverse=True, return_counts=True)
        nv = np.stack([np.bincount(cluster, weights=v[:, k], minlength=len(counts)) for k in range(3)], axis=1)
        nv /= counts[:, None]
        nf = cluster[f]
        ok = (nf[:, 0] != nf[:, 1]) & (nf[:, 1] != nf[:, 2]) & (nf[:, 0] != nf[:, 2])
        nf = nf[ok]
        srt = np.sort(nf, axis=1)
        _, first = np.unique((srt[:, 0] * len(counts) + srt[:, 1]) * len(counts) + srt[:, 2], return_index=True)
        nf = nf[np.sort(first)]
        best = (nv, nf)
        if len(nf) <= max_faces:
            break
        cells_per_side *= 0.92 * np.sqrt(max_faces / len(nf))
    return best


def is_closed(faces: np.ndarray) -> bool:
    """faces : (f, 3) -> True when every edge is shared by exactly two faces."""
    e = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    _, counts = np.unique(e[:, 0] * (int(faces.max()) + 1) + e[:, 1], return_counts=True)
    return bool(len(counts)) and bool(np.all(counts == 2))
