"""Snap cut planes onto flat faces of the input mesh that they nearly coincide with.

Interfaces come from voxel labels, so a cut meant to follow a flat face of the model (the underside of
a mushroom's cap, the top of a box) lands up to a voxel away from it. A cut half a voxel below such a
face leaves a thin stub under the part above it, which then floats off the bed and needs support
everywhere — exactly what the decomposition was for. A plane whose normal is within ``max_angle_deg``
of a face normal and whose offset is within ``reach`` of that face's plane moves onto it, provided the
faces on that plane have at least ``min_area_mm2`` of area.
"""
from __future__ import annotations

import numpy as np


class FaceSnapper:
    """Caches the boundary's flat pieces (mesh faces, or polygon edges in 2D); :meth:`offset` snaps
    one plane / line (``normal . x = offset``).

    vertices, faces : a triangle mesh; or, in 2D, ``vertices`` (e, 2, 2) boundary segments and
    ``faces=None`` (a segment's "area" is its length).
    """

    def __init__(self, vertices: np.ndarray, faces: np.ndarray | None, *, reach_mm: float,
                 max_angle_deg: float = 2.0, min_area_mm2: float = 1.0):
        if faces is None:
            seg = np.asarray(vertices, float)
            vec = seg[:, 1] - seg[:, 0]
            length = np.linalg.norm(vec, axis=1)
            ok = length > 0
            self._normals = np.stack([-vec[ok, 1], vec[ok, 0]], axis=1) / length[ok, None]
            self._areas = length[ok]
            self._centroids = seg[ok].mean(axis=1)
        else:
            tri = np.asarray(vertices, float)[np.asarray(faces)]
            cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
            area2 = np.linalg.norm(cross, axis=1)
            ok = area2 > 0
            self._normals = cross[ok] / area2[ok, None]
            self._areas = area2[ok] / 2
            self._centroids = tri[ok].mean(axis=1)
        self._cos = float(np.cos(np.radians(max_angle_deg)))
        self._reach = float(reach_mm)
        self._min_area = float(min_area_mm2)

    def offset(self, normal: np.ndarray, offset: float) -> float:
        """The snapped offset (unchanged when no flat face is close enough)."""
        n = np.asarray(normal, float)
        n = n / np.linalg.norm(n)
        par = np.abs(self._normals @ n) >= self._cos
        if not par.any():
            return float(offset)
        d = self._centroids[par] @ n
        near = np.abs(d - offset) <= self._reach
        if not near.any():
            return float(offset)
        d, a = d[near], self._areas[par][near]
        key = np.round(d / 0.01).astype(np.int64)  # face planes 0.01 mm apart are one plane
        uk, inv = np.unique(key, return_inverse=True)
        area = np.bincount(inv, weights=a)
        level = np.bincount(inv, weights=a * d) / area
        good = area >= self._min_area
        if not good.any():
            return float(offset)
        cand = level[good]
        return float(cand[np.argmin(np.abs(cand - offset))])
