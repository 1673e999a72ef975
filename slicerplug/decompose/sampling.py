"""The samples and up-vectors of a shape (§4.1) and the :class:`Decomposition` record every method returns.

Shared by :mod:`.pipeline` (the paper's method) and :mod:`.greedy` (§5's baseline), so neither imports the other.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from ..errors import DecompositionError
from ..geometry.grid import (BaseGrid, DirectionGrids, base_grid, mesh_inside, pitch_for, polygon_inside,
                             rasterize_polygon, voxelize_mesh)
from .directions import directions_2d, directions_3d
from .solutions import Solution

if TYPE_CHECKING:
    from ..input.shape import Shape


@dataclass
class Decomposition:
    shape: "Shape"
    grid: BaseGrid
    ups: np.ndarray
    best: Solution
    alternatives: list[Solution]  # every part count found, ranked by pd_score (best first)
    counts: dict = field(default_factory=dict)
    timing_s: dict = field(default_factory=dict)
    whole_pyramidality: float = 0.0
    whole_waste: float = 0.0
    whole_up: np.ndarray | None = None
    grids: DirectionGrids | None = field(default=None, repr=False)  # rotated-raster cache
    slope_deg: float | None = None  # the slope the slope-aware covers used


def default_samples(dimension: int) -> int:
    """n = 5000 in 2D (the paper's setting); 10000 in 3D, where the samples are also the voxel grid that
    measures pyramidality: at 5000 a model is only ~17 voxels across and the one-voxel staircase of its
    boundary dominates the deficit (benchmarks/RESULTS.md compares both)."""
    return 5000 if dimension == 2 else 10000


def shape_grid(shape: Shape, n_samples: int | None) -> BaseGrid:
    """Uniform interior samples: the occupied cells of a grid with about ``n_samples`` cells."""
    n_samples = n_samples or default_samples(shape.dimension)
    pitch = pitch_for(shape.size, shape.dimension, n_samples)
    for _ in range(6):
        if shape.dimension == 2:
            occ, origin = rasterize_polygon(shape.polygon, pitch)
        else:
            occ, origin = voxelize_mesh(np.asarray(shape.mesh.vertices), np.asarray(shape.mesh.faces), pitch)
        if occ.sum() >= 0.5 * n_samples:
            break
        pitch *= 0.8  # thin shapes: the first guess misses cells
    if occ.sum() < 8:
        raise DecompositionError(f"{shape.path}: shape is too thin to sample at {n_samples} samples")
    if shape.dimension == 2:
        inside = polygon_inside(shape.polygon)
    else:
        inside = mesh_inside(np.asarray(shape.mesh.vertices), np.asarray(shape.mesh.faces), pitch)
    return base_grid(occ, origin, pitch, inside=inside)


def shape_ups(shape: Shape, m: int) -> np.ndarray:
    """§4.1 / §4.5 up-vectors with boundary bias, (2m, d)."""
    if shape.dimension == 2:
        edges = []
        for poly in shape.polygon.geoms:
            for ring in [poly.exterior, *poly.interiors]:
                c = np.asarray(ring.coords)
                edges.append(np.stack([c[:-1], c[1:]], axis=1))
        return directions_2d(np.concatenate(edges), m=m)
    mesh = shape.mesh
    return directions_3d(np.asarray(mesh.face_normals), np.asarray(mesh.area_faces), m=m)
