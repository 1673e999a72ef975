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


# a plane normal this close to the face's (1.4e-5 rad: rounding, not geometry) takes the face's normal
SAME_DIRECTION_COS = 1.0 - 1e-10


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
        """The snapped offset (unchanged when no flat face is close enough); the normal is kept."""
        hit = self._level(normal, offset)
        return float(offset) if hit is None else hit[1]

    def plane(self, normal: np.ndarray, offset: float) -> tuple[np.ndarray, float]:
        """The snapped plane: onto the face plane itself, its normal included (normal, offset).

        Moving only the offset leaves the plane at the small angle between the given normal and the face's
        (a base direction merged from several face normals is 1e-7 rad off): across a 20 mm face that is
        2 µm, and the cut then shaves a wedge of the face's part off onto the other side (the 2PD cross:
        the post took a 2 µm slab of the bar's top with it, and stood on it 13 mm above its bed). Only a
        normal that differs from the face's by rounding (:data:`SAME_DIRECTION_COS`) takes the face's: a
        plane at a real angle (up to ``max_angle_deg``) keeps its own, as :meth:`offset` does (taking the
        face's normal there changed real answers: spice_bracket's best pair of cuts).
        """
        given = np.asarray(normal, float)
        hit = self._level(given, offset)
        if hit is None:
            return given, float(offset)
        n = given / np.linalg.norm(given)
        faces = hit[0]
        fn = (self._normals[faces] * (self._areas[faces] * np.sign(self._normals[faces] @ n))[:, None]).sum(axis=0)
        fn /= np.linalg.norm(fn)
        if fn @ n < SAME_DIRECTION_COS:  # a plane at a real angle to the face keeps its own normal
            return given, hit[1]
        level = float((self._centroids[faces] @ fn) @ self._areas[faces] / self._areas[faces].sum())
        return fn, level

    def _level(self, normal, offset):
        """(indices of the faces on the snapped level, that level along ``normal``) or None."""
        n = np.asarray(normal, float)
        n = n / np.linalg.norm(n)
        par = np.flatnonzero(np.abs(self._normals @ n) >= self._cos)
        if not len(par):
            return None
        d = self._centroids[par] @ n
        near = np.abs(d - offset) <= self._reach
        if not near.any():
            return None
        idx, d = par[near], d[near]
        a = self._areas[idx]
        key = np.round(d / 0.01).astype(np.int64)  # face planes 0.01 mm apart are one plane
        _, inv = np.unique(key, return_inverse=True)
        area = np.bincount(inv, weights=a)
        level = np.bincount(inv, weights=a * d) / area
        good = np.flatnonzero(area >= self._min_area)
        if not len(good):
            return None
        k = good[np.argmin(np.abs(level[good] - offset))]
        return idx[inv == k], float(level[k])
