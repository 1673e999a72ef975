"""Axis cuts scored by the cost model itself, for models small enough to cost every one (issue 14).

The engine's planar cuts (:mod:`slicerplug.decompose.planarcut`) are found on the voxels: ~10 k samples, a
pitch of about 1 mm on a small model. Features finer than that (an engraved letter 1 mm deep, the rim of a
2 mm plate) are invisible there, so the cut that removes their support is never offered: on the 20 mm xyz
cube every voxel cut ties at zero while the cost model (0.25 mm pixels) tells a 100 % saving from none.

For a small model (the whole's cost-model raster under :data:`MAX_VOXELS`) this module does what a person
with a slicer would: every axis plane at :data:`FRACTIONS` of the model's extent cut exactly, each side
costed standing on either side (``+normal`` / ``-normal``), the cheapest cut kept; then each side of that cut
cut again the same way (a pair of cuts, three sides). The two answers join the alternatives as a
``planar_cut`` and a ``cut_pair`` (their sides still turned over by the ranking where that prints better);
the ranking then weighs them against everything else. Not in the paper.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

FRACTIONS = (0.1, 0.23, 0.37, 0.5, 0.63, 0.77, 0.9)  # plane heights, as a share of the extent cut
MAX_VOXELS = 2.5e6  # cost-model raster voxels of the whole up to which every axis cut is costed
MIN_SHARE = 0.02  # a side under this share of the volume is no part


@dataclass(frozen=True)
class _Side:
    """One side of a cut: its solid, the up it prints best along and its support (mm³) and time (s)."""

    solid: object  # manifold3d.Manifold, input frame
    up: np.ndarray  # (3,)
    support_mm3: float
    time_s: float


@dataclass(frozen=True)
class _Cut:
    normal: np.ndarray  # (3,)
    offset: float
    sides: tuple  # (below, above) _Side

    @property
    def support_mm3(self) -> float:
        return sum(s.support_mm3 for s in self.sides)

    @property
    def key(self) -> tuple:
        return round(self.support_mm3, 1), sum(s.time_s for s in self.sides)


def costed_cuts(decomp, mesh, profile=None) -> list:
    """The best axis cut and the best pair of axis cuts of ``mesh`` by the cost model, as solutions on
    ``decomp``'s samples (:func:`~slicerplug.decompose.solutions.cut_solution`, ``cut_pair_solution``; the
    pair only where it needs less support than the cut); none for a 2D run or a model over
    :data:`MAX_VOXELS`. The ranking weighs them against the whole (it costs the whole once).

    decomp : the engine's :class:`~slicerplug.decompose.sampling.Decomposition` (3D); mesh : the input mesh
    (input frame); profile : a PrinterProfile, a shipped name or a path (None: the default)."""
    from costmodel.profiles import load_profile

    from .ranking import whole_voxels

    if decomp.grid.dim != 3:
        return []
    prof = load_profile(profile)  # a PrinterProfile passes through
    if whole_voxels(mesh, prof) > MAX_VOXELS:
        return []
    return _costed_impl(decomp, mesh, prof)


def _costed_impl(decomp, mesh, prof) -> list:
    from ..decompose.planarcut import CutPair, PlanarCut
    from ..decompose.solutions import cut_pair_solution, cut_solution
    from ..parts.cutting import to_manifold
    from ..parts.snapping import FaceSnapper

    solid = to_manifold(mesh)
    volume = float(solid.volume())
    grid_lines = _grid_lines(decomp.grid)
    pitch = float(decomp.grid.pitch)
    snap = FaceSnapper(mesh.vertices, mesh.faces, reach_mm=pitch, min_area_mm2=4.0 * pitch ** 2)  # as the export
    singles = _axis_cuts(solid, prof, volume, grid_lines, snap)
    if not singles:
        return []
    best = min(singles, key=lambda c: c.key)
    grid, x = decomp.grid, decomp.grid.samples
    cell_vol = grid.pitch ** 3
    kw = dict(whole_waste=decomp.whole_waste / cell_vol, cell_vol=cell_vol, grids=decomp.grids)
    out = []
    first = PlanarCut(normal=best.normal, offset=best.offset, above=x @ best.normal > best.offset,
                      ups=np.stack([s.up for s in best.sides]), deficit=0)
    if first.above.any() and (~first.above).any():
        out.append(cut_solution(grid, first, **kw))
    pair = _best_pair(best, prof, volume, grid_lines, snap)
    if pair is not None and pair[1] < best.support_mm3:
        second, _support, side = pair
        within = first.above if side == 1 else ~first.above
        above2 = within & (x @ second.normal > second.offset)
        if above2.any() and (within & ~above2).any():
            sec = PlanarCut(normal=second.normal, offset=second.offset, above=above2,
                            ups=np.stack([s.up for s in second.sides]), deficit=0, within=within)
            keep = ~within
            labels = np.where(keep, 0, np.where(above2, 2, 1)).astype(np.int32)
            out.append(cut_pair_solution(grid, CutPair(first=first, second=sec, labels=labels,
                                                       ups=np.stack([best.sides[1 - side].up, *sec.ups]),
                                                       deficit=0), **kw))
    return out


def _grid_lines(grid):
    """Per axis, ``(first, pitch)``: the planes halfway between the sample layers lie at
    ``first + pitch * (i + 0.5)``. A cut placed there is the plane the export fits to the voxel labels
    (it cuts along the labels' boundary), so what is costed here is what gets printed."""
    first = grid.samples.min(axis=0)
    return [(float(first[a]), float(grid.pitch)) for a in range(3)]


def _axis_cuts(solid, prof, volume: float, grid_lines, snap) -> list[_Cut]:
    """Every axis plane at FRACTIONS of ``solid``'s extent (moved to the nearest plane between sample
    layers, :func:`_grid_lines`), both sides costed both ways up. ``snap`` : the export's
    :class:`~slicerplug.parts.snapping.FaceSnapper`: the solid is cut where the export will cut (on a flat
    face of the model within a voxel of the plane), the samples split at the plane between layers."""
    box = np.asarray(solid.bounding_box(), dtype=float)  # (xmin, ymin, zmin, xmax, ymax, zmax)
    lo, hi = box[:3], box[3:]
    cuts = []
    for axis in range(3):
        n = np.eye(3)[axis]
        first, pitch = grid_lines[axis]
        offs = {first + pitch * (np.round((lo[axis] + f * (hi[axis] - lo[axis]) - first) / pitch - 0.5) + 0.5)
                for f in FRACTIONS}
        for off in sorted(float(o) for o in offs):
            above, below = solid.split_by_plane(tuple(float(v) for v in n), float(snap.offset(n, off)))
            if min(above.volume(), below.volume()) < MIN_SHARE * volume:
                continue
            cuts.append(_Cut(normal=n, offset=off, sides=(_side(below, -n, prof), _side(above, n, prof))))
    return cuts


def _best_pair(cut: _Cut, prof, volume: float, grid_lines, snap):
    """Each side of ``cut`` cut again by every axis plane over its own extent: ``(second cut, total support,
    the side cut)`` of the cheapest, or None."""
    best = None
    for i, side in enumerate(cut.sides):
        for c in _axis_cuts(side.solid, prof, volume, grid_lines, snap):
            total = c.support_mm3 + cut.sides[1 - i].support_mm3
            if best is None or (round(total, 1), c.key[1]) < (round(best[1], 1), best[0].key[1]):
                best = (c, total, i)
    return best


def _side(solid, face_down: np.ndarray, prof) -> _Side:
    """``solid`` costed standing on its cut face (up ``face_down``) and upside down; the cheaper
    (:func:`~slicerplug.result.ranking.cheaper_way_up`: support to 0.1 mm³, then time; the cut face on a tie)."""
    from ..parts.cutting import to_trimesh
    from .ranking import cheaper_way_up

    cost, turned = cheaper_way_up(to_trimesh(solid), prof, face_down)
    return _Side(solid=solid, up=-face_down if turned else np.asarray(face_down, dtype=float),
                 support_mm3=float(cost.support_volume_mm3), time_s=float(cost.time_s))
