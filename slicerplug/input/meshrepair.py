"""Turn a triangle soup into a closed volume: validate, and repair where trimesh / manifold3d can.

The public entry point is :func:`mesh_to_volume`; :mod:`slicerplug.input.shape` calls it for every 3D
input. Every problem is raised as :class:`slicerplug.errors.InputError` naming the file.

Repairs, in order, each only when needed and each recorded in the returned notes:

1. merge duplicate vertices (always: STL stores every triangle's corners separately),
   drop degenerate and duplicated triangles;
2. fill small holes (boundary loops whose perimeter is at most ``HOLE_PERIMETER_FRACTION`` of the
   bounding-box diagonal) with a fan around the loop's centroid;
3. make the winding consistent and the normals point outwards (trimesh ``fix_normals``);
4. a manifold3d round-trip (per connected piece, then a boolean union) to resolve self-touching
   (non-manifold edges, pinched vertices) and overlapping bodies.
"""
from __future__ import annotations

import numpy as np
import trimesh
import trimesh.grouping

from ..errors import InputError
from ..geometry import manifold as mf
from ..geometry.measure import shell_volumes, signed_volume

__all__ = ["mesh_to_volume", "HOLE_PERIMETER_FRACTION"]

HOLE_PERIMETER_FRACTION = 0.5
"""Holes (boundary loops) up to this fraction of the bounding-box diagonal in perimeter are filled."""

_ZERO_VOLUME_FRACTION = 1e-9  # volume below this * diagonal**3 counts as zero


def mesh_to_volume(vertices, faces, *, name: str = "<memory>", repair: bool = True):
    """Validate (and optionally repair) a triangle mesh into a watertight, outward-facing volume.

    Parameters
    ----------
    vertices : (n, 3) float
    faces : (m, 3) int
    name : str
        File name used in error messages.
    repair : bool
        When False nothing is changed beyond merging duplicate vertices; a mesh that is not a
        closed volume raises :class:`InputError`.

    Returns
    -------
    mesh : trimesh.Trimesh
        Watertight, consistently wound, positive volume.
    notes : list of str
        What was repaired or decided.
    bodies : int
        Number of disjoint solid bodies (cavities are not counted).
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces)
    if faces.size == 0 or len(vertices) == 0:
        raise InputError(name, "the mesh has no triangles")
    if vertices.ndim != 2 or vertices.shape[1] != 3 or faces.ndim != 2 or faces.shape[1] != 3:
        raise InputError(name, f"expected (n, 3) vertices and (m, 3) triangles, got {vertices.shape} and {faces.shape}")
    faces = faces.astype(np.int64)
    if faces.min() < 0 or faces.max() >= len(vertices):
        raise InputError(name, "triangle indices point outside the vertex list")
    used = np.zeros(len(vertices), dtype=bool)
    used[faces.ravel()] = True
    bad = ~np.isfinite(vertices[used]).all(axis=1)
    if bad.any():
        raise InputError(name, f"{int(bad.sum())} vertices have NaN or infinite coordinates")
    return _impl(vertices, faces, name=name, repair=repair)


def _impl(vertices, faces, *, name, repair):
    notes: list[str] = []
    mesh = trimesh.Trimesh(vertices, faces, process=False, validate=False)
    mesh.merge_vertices()
    mesh.remove_unreferenced_vertices()
    keep = _removable_faces(mesh.faces)
    if not keep.all():
        mesh.update_faces(keep)
        mesh.remove_unreferenced_vertices()
        notes.append(f"dropped {int((~keep).sum())} collapsed or duplicated triangles")
    if len(mesh.faces) == 0:
        raise InputError(name, "every triangle is degenerate (zero area)")
    diagonal = float(np.linalg.norm(mesh.extents))
    if diagonal == 0.0:
        raise InputError(name, "all vertices coincide (zero volume)")

    if not (mesh.is_watertight and mesh.is_winding_consistent):
        open_edges, nonmanifold_edges = _edge_defects(mesh)
        defect = f"{open_edges} open edges, {nonmanifold_edges} non-manifold edges"
        if not repair:
            raise InputError(name, f"not a closed volume ({defect}; repair is off)")
        mesh = _repair(mesh, name=name, defect=defect, notes=notes)

    volume = _signed_volume(mesh)
    if volume < 0:
        if not repair:
            raise InputError(name, "normals point inwards (negative volume; repair is off)")
        mesh.invert()
        volume = -volume
        notes.append("normals pointed inwards: flipped")
    if volume <= _ZERO_VOLUME_FRACTION * diagonal**3:
        raise InputError(name, "the mesh encloses zero volume")

    bodies = 1
    if mesh.body_count > 1:
        mesh = _drop_empty_shells(mesh, floor=_ZERO_VOLUME_FRACTION * diagonal**3, notes=notes)
    if mesh.body_count > 1:
        mesh, bodies = _resolve_bodies(mesh, name=name, repair=repair, notes=notes)
    if bodies > 1:
        notes.append(f"{bodies} disjoint bodies: they are decomposed together")
    return mesh, notes, bodies


def _signed_volume(mesh) -> float:
    """Enclosed volume (divergence theorem); cheaper than trimesh's full mass properties."""
    return signed_volume(mesh.triangles)


def _removable_faces(faces):
    """(m,) bool keep-mask: drop triangles with a repeated corner and exact duplicates.

    Zero-area triangles with three distinct corners are kept: OpenSCAD-style slivers close
    T-junctions, and removing them would open the surface.
    """
    f = np.asarray(faces)
    collapsed = (f[:, 0] == f[:, 1]) | (f[:, 1] == f[:, 2]) | (f[:, 2] == f[:, 0])
    # rotate each triangle so its smallest index comes first: same orientation -> same row
    first = np.argmin(f, axis=1)
    rows = np.arange(len(f))[:, None]
    rotated = f[rows, (first[:, None] + np.arange(3)) % 3]
    n = int(f.max()) + 1
    if n ** 3 < 2**62:  # one int64 key per triangle; a stable sort finds the first of equal keys
        key = (rotated[:, 0].astype(np.int64) * n + rotated[:, 1]) * n + rotated[:, 2]
        order = np.argsort(key, kind="stable")
        first = np.ones(len(f), dtype=bool)
        first[1:] = key[order[1:]] != key[order[:-1]]
        unique = np.zeros(len(f), dtype=bool)
        unique[order[first]] = True
    else:
        _, index = np.unique(rotated, axis=0, return_index=True)
        unique = np.zeros(len(f), dtype=bool)
        unique[index] = True
    return unique & ~collapsed


def _edge_defects(mesh) -> tuple[int, int]:
    """Numbers of boundary edges (used by one triangle) and non-manifold edges (by > 2)."""
    _, counts = np.unique(mesh.edges_sorted, axis=0, return_counts=True)
    return int((counts == 1).sum()), int((counts > 2).sum())


def _repair(mesh, *, name, defect, notes):
    """Fill small holes, fix normals, round-trip through manifold3d; raise if still not a volume."""
    filled = _fill_small_holes(mesh)
    if filled:
        notes.append(f"filled {filled} small holes")
    if mesh.is_watertight:
        if not mesh.is_winding_consistent:
            trimesh.repair.fix_normals(mesh, multibody=True)
            notes.append("made the triangle winding consistent")
        if mesh.is_watertight and mesh.is_winding_consistent:
            return mesh
    # self-touching, non-manifold edges or inconsistent winding: let manifold3d sort it out
    repaired = _manifold_union(mesh)
    if repaired is None:
        open_edges, _ = _edge_defects(mesh)
        why = "an open surface" if open_edges else "not a closed volume"
        raise InputError(name, f"{why} ({defect}) that could not be repaired")
    notes.append(f"resolved self-touching / non-manifold geometry ({defect}) with manifold3d")
    return repaired


def _fill_small_holes(mesh) -> int:
    """Close boundary loops with perimeter <= HOLE_PERIMETER_FRACTION * diagonal by centroid fans.

    Works on directed boundary edges: the edge a->b of the face it belongs to gets the fill
    triangle (b, a, centroid of its loop). Loops that touch at a vertex are told apart by walking
    the edges. Mutates ``mesh``; returns the number of loops filled.
    """
    single = trimesh.grouping.group_rows(mesh.edges_sorted, require_count=1)
    if len(single) == 0:
        return 0
    boundary = mesh.edges[single]  # (e, 2) directed, in face order
    label, closed = _boundary_loops(boundary)
    loops = len(closed)
    verts = mesh.vertices
    length = np.linalg.norm(verts[boundary[:, 1]] - verts[boundary[:, 0]], axis=1)
    perimeter = np.bincount(label, weights=length, minlength=loops)
    small = closed & (perimeter <= HOLE_PERIMETER_FRACTION * np.linalg.norm(mesh.extents))
    if not small.any():
        return 0
    take = small[label]
    b, lab = boundary[take], label[take]
    count = np.bincount(lab, minlength=loops)
    centroid = np.stack([np.bincount(lab, weights=verts[b[:, 0], k], minlength=loops) for k in range(3)], axis=1)
    loop_ids = np.flatnonzero(small)
    centroid = centroid[loop_ids] / count[loop_ids, None]
    new_index = np.full(loops, -1)
    new_index[loop_ids] = len(verts) + np.arange(len(loop_ids))
    fill = np.column_stack([b[:, 1], b[:, 0], new_index[lab]])
    mesh.vertices = np.vstack([verts, centroid])
    mesh.faces = np.vstack([mesh.faces, fill])
    return int(len(loop_ids))


def _boundary_loops(boundary):
    """Split directed boundary edges (e, 2) into loops: (label (e,) int, closed (loops,) bool).

    Repair-only path, so a plain walk over the edges is fine. Loops that touch at a vertex are
    separated by starting walks at such vertices and closing a loop as soon as it returns there.
    """
    order = np.argsort(boundary[:, 0], kind="stable")
    starts = boundary[order, 0]
    out_degree = np.bincount(boundary[:, 0])
    label = np.full(len(boundary), -1, dtype=np.int64)
    closed = []
    for e0 in np.argsort(-out_degree[boundary[:, 0]], kind="stable"):
        if label[e0] >= 0:
            continue
        k = len(closed)
        e = e0
        while True:
            label[e] = k
            head = boundary[e, 1]
            if head == boundary[e0, 0]:
                closed.append(True)
                break
            lo, hi = np.searchsorted(starts, head, side="left"), np.searchsorted(starts, head, side="right")
            nxt = [c for c in order[lo:hi] if label[c] < 0]
            if not nxt:
                closed.append(False)
                break
            e = int(nxt[0])
    return label, np.asarray(closed, dtype=bool)


def _to_manifold(mesh):
    """The mesh as a manifold3d solid, or None if manifold3d rejects it (any major version)."""
    return mf.solid(mesh.vertices, mesh.faces)[0]


def _from_manifold(m):
    verts, faces = mf.arrays(m)
    return trimesh.Trimesh(verts, faces, process=False)


def _manifold_union(mesh, *, split: bool = False):
    """The mesh as one manifold3d volume: directly, else (or if ``split``) per connected piece
    joined by a boolean union (which also resolves overlaps between pieces)."""
    m = None if split else _to_manifold(mesh)
    if m is None:
        pieces = mesh.split(only_watertight=False)
        manifolds = []
        for piece in pieces:
            if not piece.is_winding_consistent or piece.volume < 0:
                trimesh.repair.fix_normals(piece)
            pm = _to_manifold(piece)
            if pm is None:
                return None
            manifolds.append(pm)
        if not manifolds:
            return None
        try:
            m = mf.union(manifolds, step="joining the pieces")
        except mf.ManifoldFailure:
            return None
        if m.is_empty():
            return None
    out = _from_manifold(m)
    if out.volume < 0:
        out.invert()
    return out


def _components(mesh):
    """Per connected shell: (labels (F,) int, volumes (k,), lo (k, 3), hi (k, 3)), vectorised."""
    labels = trimesh.graph.connected_component_labels(mesh.face_adjacency, node_count=len(mesh.faces))
    k = int(labels.max()) + 1
    tri = np.asarray(mesh.triangles, dtype=np.float64)
    volumes = shell_volumes(tri, labels, k)
    lo = np.full((k, 3), np.inf)
    hi = np.full((k, 3), -np.inf)
    np.minimum.at(lo, labels, tri.min(axis=1))
    np.maximum.at(hi, labels, tri.max(axis=1))
    return labels, volumes, lo, hi


def _drop_empty_shells(mesh, *, floor: float, notes):
    """``mesh`` without its closed shells that enclose no volume (|volume| <= ``floor``: a flat sliver, a
    shell folded onto itself). Such a shell is nothing to print; left in, it goes into a part's file as a
    body of its own (cycloidal's repaired mesh carried 45 of them)."""
    labels, volumes, _, _ = _components(mesh)
    empty = np.abs(volumes) <= floor
    if not empty.any() or empty.all():
        return mesh
    mesh = mesh.copy()
    mesh.update_faces(~empty[labels])
    mesh.remove_unreferenced_vertices()
    k = int(empty.sum())
    notes.append(f"dropped {k} shell{'s' if k != 1 else ''} enclosing no volume")
    return mesh


def _resolve_bodies(mesh, *, name, repair, notes):
    """Count solid bodies; union bodies whose boxes overlap (intersecting or nested shells)."""
    _, volumes, lo, hi = _components(mesh)
    overlap = (lo[:, None, :] < hi[None, :, :]).all(-1) & (lo[None, :, :] < hi[:, None, :]).all(-1)
    np.fill_diagonal(overlap, False)
    solid = int((volumes > 0).sum())
    if not overlap.any() or not repair:
        return mesh, max(solid, 1)
    if (volumes < 0).any():
        # cavities: negative shells inside positive ones are meant; keep the mesh as it is
        return mesh, max(solid, 1)
    merged = _manifold_union(mesh, split=True)
    if merged is None:
        raise InputError(name, "overlapping bodies could not be merged into one volume")
    count = int((_components(merged)[1] > 0).sum())
    if count < len(volumes):
        notes.append(f"{len(volumes)} overlapping shells merged into {count} "
                     f"bod{'ies' if count != 1 else 'y'} by a boolean union")
        return merged, count
    return mesh, solid
