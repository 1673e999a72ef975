"""Input: load, validate and repair a 2D or 3D shape into a :class:`Shape`.

3D ``.stl .obj .off .ply .3mf`` are read with trimesh (scenes are concatenated with their
transforms) and made into a watertight, outward-facing volume by :mod:`slicerplug.input.meshrepair`.
A mesh with zero extent along one axis (a planar triangle mesh, e.g. a 2D silhouette stored as
an OBJ) is read as the 2D polygon covered by its triangles.

2D ``.geojson`` (a bare geometry, a Feature or a FeatureCollection of (Multi)Polygons), ``.wkt``,
``.svg`` (:mod:`slicerplug.input.svgread`) and binary silhouettes ``.png .gif .pgm``
(:mod:`slicerplug.input.silhouette`) become a shapely MultiPolygon in input coordinates, holes kept.

Every problem raises :class:`slicerplug.errors.InputError` (message ``"<file>: <problem>"``);
every repair or decision is recorded in :attr:`Shape.notes` for the user.
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path

from typing import TYPE_CHECKING

import numpy as np
import shapely

from slicerplug.errors import InputError

if TYPE_CHECKING:  # trimesh is imported where a mesh is read: a 2D run never needs it
    import trimesh

__all__ = ["Shape", "load_shape", "shape_from_polygon", "shape_from_mesh",
           "MESH_SUFFIXES", "POLYGON_SUFFIXES", "IMAGE_SUFFIXES", "SUPPORTED_SUFFIXES"]

MESH_SUFFIXES = (".stl", ".obj", ".off", ".ply", ".3mf")
POLYGON_SUFFIXES = (".geojson", ".wkt", ".svg")
IMAGE_SUFFIXES = (".png", ".gif", ".pgm")
SUPPORTED_SUFFIXES = MESH_SUFFIXES + POLYGON_SUFFIXES + IMAGE_SUFFIXES

_PLANAR_FRACTION = 1e-9   # extent below this fraction of the largest one counts as zero
_SLIVER_FRACTION = 1e-12  # polygon pieces below this fraction of the bounding-box area are dropped


@dataclass
class Shape:
    """A validated input shape.

    Attributes
    ----------
    path : str
        Source file name, or ``"<memory>"``.
    dimension : int
        2 or 3.
    polygon : shapely.MultiPolygon or None
        2D shapes, in input coordinates, holes kept, exteriors counter-clockwise.
    mesh : trimesh.Trimesh or None
        3D shapes: watertight volume with outward normals.
    bodies : int
        Number of disjoint bodies (all kept; the engine decomposes them together).
    notes : list of str
        What was repaired or decided, for the user.
    """

    path: str
    dimension: int
    polygon: shapely.MultiPolygon | None = None
    mesh: trimesh.Trimesh | None = None
    bodies: int = 1
    notes: list[str] = field(default_factory=list)

    @property
    def size(self) -> float:
        """Area (2D) or volume (3D) in input units."""
        return float(self.polygon.area) if self.dimension == 2 else float(self.mesh.volume)

    @property
    def bounds(self) -> np.ndarray:
        """(2, d) float: minimum and maximum corner of the axis-aligned bounding box."""
        if self.dimension == 2:
            return np.asarray(self.polygon.bounds, dtype=np.float64).reshape(2, 2)
        return np.asarray(self.mesh.bounds, dtype=np.float64)


def load_shape(path, *, repair: bool = True) -> Shape:
    """Read a shape file (see the module docstring for the formats).

    Parameters
    ----------
    path : str or os.PathLike
    repair : bool
        Repair meshes that are not closed volumes and invalid polygons where possible; when False
        such inputs raise :class:`InputError` instead.
    """
    name = str(path)
    p = Path(path)
    if not p.exists():
        raise InputError(name, "file not found")
    if p.is_dir():
        raise InputError(name, "is a directory, not a shape file")
    suffix = p.suffix.lower()
    if suffix not in SUPPORTED_SUFFIXES:
        kind = f"'{p.suffix}'" if p.suffix else "(none)"
        raise InputError(name, f"unsupported file type {kind}; supported: {' '.join(SUPPORTED_SUFFIXES)}")
    try:
        empty = os.path.getsize(p) == 0
    except OSError as exc:
        raise InputError(name, f"cannot be read ({exc.strerror or exc})") from None
    if empty:
        raise InputError(name, "the file is empty")
    if suffix in MESH_SUFFIXES:
        return _load_mesh_file(p, name=name, suffix=suffix, repair=repair)
    try:
        if suffix in IMAGE_SUFFIXES:
            from slicerplug.input.silhouette import read_silhouette

            geom, notes = read_silhouette(p)
        elif suffix == ".svg":
            from slicerplug.input.svgread import read_svg

            geom, notes = read_svg(p)
        elif suffix == ".geojson":
            geom, notes = _read_geojson(p)
        else:
            geom, notes = _read_wkt(p)
    except InputError:
        raise
    except (OSError, ValueError, TypeError, KeyError, shapely.errors.ShapelyError) as exc:
        raise InputError(name, f"cannot be read as {suffix[1:].upper()} ({_reason(exc)})") from None
    return _polygon_shape(geom, name=name, notes=notes, repair=repair)


def shape_from_polygon(polygon, *, name: str = "<memory>", repair: bool = True) -> Shape:
    """A 2D :class:`Shape` from a shapely (Multi)Polygon (or a GeometryCollection of them)."""
    if not isinstance(polygon, shapely.Geometry):
        raise InputError(name, f"expected a shapely polygon, got {type(polygon).__name__}")
    return _polygon_shape(polygon, name=name, notes=[], repair=repair)


def shape_from_mesh(mesh, *, name: str = "<memory>", repair: bool = True) -> Shape:
    """A 3D :class:`Shape` from a trimesh.Trimesh (or a 2D one if the mesh is planar)."""
    import trimesh

    if isinstance(mesh, trimesh.Scene):
        mesh = mesh.to_mesh()
    if not isinstance(mesh, trimesh.Trimesh):
        raise InputError(name, f"expected a triangle mesh, got {type(mesh).__name__}")
    return _mesh_shape(np.asarray(mesh.vertices), np.asarray(mesh.faces), name=name, notes=[], repair=repair)


def _reason(exc) -> str:
    text = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
    return text[:200]


# ----------------------------------------------------------------------------------------- 3D

def _load_mesh_file(p, *, name, suffix, repair):
    import trimesh

    notes: list[str] = []
    try:
        loaded = trimesh.load(str(p), file_type=suffix[1:], process=False)
    except Exception as exc:  # trimesh raises many kinds on malformed files  # noqa: BLE001
        raise InputError(name, f"cannot be read as {suffix[1:].upper()} ({_reason(exc)})") from None
    units = None
    if isinstance(loaded, trimesh.Scene):
        units = loaded.units or loaded.metadata.get("units")
        meshes = [g for g in loaded.dump() if isinstance(g, trimesh.Trimesh) and len(g.faces)]
        if len(meshes) > 1:
            notes.append(f"{len(meshes)} meshes in the file were combined")
        loaded = trimesh.util.concatenate(meshes) if meshes else None
    elif isinstance(loaded, trimesh.Trimesh):
        units = loaded.units or loaded.metadata.get("units")
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise InputError(name, "contains no triangles")
    vertices = np.asarray(loaded.vertices, dtype=np.float64)
    if units and str(units).lower() not in ("mm", "millimeter", "millimeters", "millimetre", "millimetres"):
        try:
            factor = trimesh.units.unit_conversion(str(units), "millimeters")
        except (ValueError, KeyError):
            factor = None
        if factor is not None and factor != 1.0:
            vertices = vertices * factor
            notes.append(f"file units are {units}: scaled by {factor:g} to mm")
    return _mesh_shape(vertices, np.asarray(loaded.faces), name=name, notes=notes, repair=repair)


def _mesh_shape(vertices, faces, *, name, notes, repair):
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces)
    if faces.size and vertices.size:
        index = faces.astype(np.int64).ravel()
        if index.min() >= 0 and index.max() < len(vertices):
            used = np.zeros(len(vertices), dtype=bool)
            used[index] = True
            pts = vertices[used]
            if np.isfinite(pts).all():
                extent = np.ptp(pts, axis=0)
                if extent.max() > 0 and extent.min() <= _PLANAR_FRACTION * extent.max():
                    return _planar_mesh_shape(pts, vertices, faces, extent, name=name, notes=notes, repair=repair)
    from slicerplug.input.meshrepair import mesh_to_volume

    mesh, more, bodies = mesh_to_volume(vertices, faces, name=name, repair=repair)
    notes = notes + more
    if max(mesh.extents) < 1.0:
        notes.append(f"the model is only {max(mesh.extents):.3g} mm across (units taken as mm)")
    return Shape(path=name, dimension=3, polygon=None, mesh=mesh, bodies=bodies, notes=notes)


def _planar_mesh_shape(pts, vertices, faces, extent, *, name, notes, repair):
    """A planar triangle mesh read as the union of its triangles, in the two non-flat axes."""
    flat = int(np.argmin(extent))
    keep = [(flat + 1) % 3, (flat + 2) % 3]
    keep.sort()
    tri = vertices[faces.astype(np.int64)][:, :, keep]
    area2 = np.abs((tri[:, 1, 0] - tri[:, 0, 0]) * (tri[:, 2, 1] - tri[:, 0, 1])
                   - (tri[:, 2, 0] - tri[:, 0, 0]) * (tri[:, 1, 1] - tri[:, 0, 1]))
    tri = tri[area2 > 0]
    if len(tri) == 0:
        raise InputError(name, "planar mesh with zero area")
    polys = shapely.polygons(np.concatenate([tri, tri[:, :1]], axis=1))
    geom = shapely.union_all(polys)
    axis = "xyz"[flat]
    notes = notes + [f"planar mesh (zero extent in {axis}): read as a 2D polygon in "
                     f"({'xyz'[keep[0]]}, {'xyz'[keep[1]]}), the union of its {len(tri)} triangles"]
    return _polygon_shape(geom, name=name, notes=notes, repair=repair)


# ----------------------------------------------------------------------------------------- 2D

def _read_geojson(p):
    with open(p, "rb") as fh:
        data = json.loads(fh.read().decode("utf-8-sig"))
    if not isinstance(data, dict) or "type" not in data:
        raise ValueError("not a GeoJSON object (no 'type')")
    kind = data["type"]
    if kind == "FeatureCollection":
        geoms = [f.get("geometry") for f in data.get("features", []) if isinstance(f, dict)]
    elif kind == "Feature":
        geoms = [data.get("geometry")]
    else:
        geoms = [data]
    with np.errstate(invalid="ignore"):  # NaN coordinates are reported by the validation
        geoms = [shapely.geometry.shape(g) for g in geoms if g]
    if not geoms:
        raise ValueError("no geometry in the file")
    return shapely.GeometryCollection(geoms), []


def _read_wkt(p):
    text = p.read_text(encoding="utf-8-sig").strip()
    try:
        return shapely.from_wkt(text), []
    except shapely.errors.ShapelyError:
        lines = [line.strip() for line in text.splitlines() if line.strip()]
        if len(lines) < 2:
            raise
        return shapely.GeometryCollection([shapely.from_wkt(line) for line in lines]), []


def _polygon_parts(geom):
    """(polygons, names of skipped non-polygon geometry types)."""
    polys, skipped = [], set()
    for part in shapely.get_parts(geom):
        if isinstance(part, shapely.Polygon):
            polys.append(part)
        elif isinstance(part, shapely.MultiPolygon | shapely.GeometryCollection):
            sub, skip = _polygon_parts(part)
            polys += sub
            skipped |= skip
        elif not part.is_empty:
            skipped.add(part.geom_type)
    return polys, skipped


def _polygon_shape(geom, *, name, notes, repair):
    notes = list(notes)
    polys, skipped = _polygon_parts(geom)
    if skipped:
        if not polys:
            raise InputError(name, f"contains no polygons (only {', '.join(sorted(skipped))})")
        notes.append(f"ignored non-polygon geometry: {', '.join(sorted(skipped))}")
    polys = [q for q in polys if not q.is_empty]
    if not polys:
        raise InputError(name, "contains no polygons (empty geometry)")
    coords = shapely.get_coordinates(polys)
    if not np.isfinite(coords).all():
        bad = int((~np.isfinite(coords).all(axis=1)).sum())
        raise InputError(name, f"{bad} points have NaN or infinite coordinates")
    if shapely.has_z(polys).any():
        polys = list(shapely.force_2d(polys))
        notes.append("z coordinates ignored")
    invalid = [q for q in polys if not q.is_valid]
    if invalid:
        reason = shapely.is_valid_reason(invalid[0])
        if not repair:
            raise InputError(name, f"invalid polygon ({reason}; repair is off)")
        polys = [shapely.make_valid(q) if not q.is_valid else q for q in polys]
        notes.append(f"repaired {len(invalid)} invalid polygon{'s' if len(invalid) > 1 else ''} ({reason})")
    merged = shapely.union_all(polys) if len(polys) > 1 else polys[0]
    parts, _ = _polygon_parts(merged)
    if not parts:
        raise InputError(name, "the shape has zero area")
    box = np.asarray(shapely.GeometryCollection(parts).bounds)
    box_area = max(float((box[2] - box[0]) * (box[3] - box[1])), 0.0)
    parts = [q for q in parts if q.area > _SLIVER_FRACTION * box_area]
    if not parts or sum(q.area for q in parts) <= 0:
        raise InputError(name, "the shape has zero area")
    parts.sort(key=lambda q: -q.area)
    multi = shapely.MultiPolygon([shapely.geometry.polygon.orient(q, 1.0) for q in parts])
    if len(parts) > 1:
        notes.append(f"{len(parts)} disjoint bodies: they are decomposed together")
    return Shape(path=name, dimension=2, polygon=multi, mesh=None, bodies=len(parts), notes=notes)
