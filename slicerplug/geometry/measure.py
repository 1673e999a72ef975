"""Volumes of closed triangle meshes by the divergence theorem, vectorised.

The signed volume of a closed, outward-wound surface is the sum over its triangles (a, b, c) of the
signed volumes of the tetrahedra (0, a, b, c): ``a · (b × c) / 6``. Per shell, the same sum over
that shell's triangles (a bincount), so a mesh made of several shells gets one volume each.
"""
from __future__ import annotations

import numpy as np


def tetra_volumes(tri: np.ndarray) -> np.ndarray:
    """tri : (f, 3, 3) float triangles -> (f,) signed volumes of the tetrahedra (origin, a, b, c)."""
    tri = np.asarray(tri, dtype=np.float64)
    return np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])) / 6.0


def signed_volume(tri: np.ndarray) -> float:
    """Enclosed signed volume of closed triangles (f, 3, 3); negative when wound inward."""
    return float(tetra_volumes(tri).sum())


def shell_volumes(tri: np.ndarray, shell: np.ndarray, n_shells: int) -> np.ndarray:
    """(n_shells,) signed volume of each shell; shell : (f,) int, the shell of each triangle."""
    return np.bincount(shell, weights=tetra_volumes(tri), minlength=n_shells)
