"""Interfaces between cut parts, measured: where two parts touch on a cut plane, how much, which way.

A part's faces on a plane, projected into the plane and unioned, meet the other part's faces facing
the other way: their intersection is the contact region (shapely), whatever either side's triangulation.
"""
from __future__ import annotations

import numpy as np
import shapely
import trimesh


def measure_interfaces(parts: list[trimesh.Trimesh], planes: np.ndarray, *, tol_mm: float,
                       cache: "InterfaceCache | None" = None) -> list[list[dict]]:
    """The flat faces each part shares with each other part, measured as the contact region.

    On each cut plane, the faces of part x lying on it and facing one way are projected into the
    plane and unioned (shapely); so are part y's faces facing the other way. Their intersection is the
    contact: x and y touch where it has area. This does not depend on how either side's cut face is
    triangulated (manifold3d 4 merges coplanar triangles, so the vertices of one side's outline need not
    appear on the other side).

    parts : k closed meshes in one frame
    planes : (p, 4) float, rows ``(nx, ny, nz, offset)`` of the cut planes used
    tol_mm : how far a face's vertices may be from a plane to lie on it
    cache : an :class:`InterfaceCache` for these ``planes``, shared by calls on part lists that keep
        some of the same mesh objects (a part's faces on the planes, and each pair's interfaces, are
        then measured once per mesh object; the meshes must not be changed in place meanwhile)
    returns : per part, a list of ``{other, normal, point, area_mm2, max_dev_mm, faces, plane, contact}``
        (normal points out of the part; ``point`` is the contact's centroid; ``area_mm2`` the contact
        area; ``max_dev_mm`` is the largest distance of a vertex of the part's touching faces from their
        best-fit plane; ``faces`` index the part's faces that touch; ``plane`` is the dominant cut plane;
        ``contact`` is that plane's contact region as a shapely geometry in the coordinates of
        :func:`plane_frame` of the plane)
    """
    planes = np.asarray(planes, dtype=np.float64).reshape(-1, 4)
    out: list[list[dict]] = [[] for _ in parts]
    if len(planes) == 0:
        return out
    if cache is None or not cache.fits(planes):
        cache = InterfaceCache(planes)
    frames = cache.frames
    # regions[x][(p, sign)] = (face indices, their 2D triangles as polygons, their union)
    regions = [cache.regions(part, tol_mm) for part in parts]
    scale = max(float(np.ptp(np.concatenate([q.vertices for q in parts if len(q.vertices)]), axis=0).max()), 1e-9)
    min_area = max(tol_mm * scale, 1e-12 * scale * scale)
    for x in range(len(parts)):
        if not regions[x]:
            continue
        for y in range(len(parts)):
            if y == x or not regions[y]:
                continue
            rec = cache.record(parts[x], parts[y], y, regions[x], regions[y], tol_mm, min_area)
            if rec is not None:
                out[x].append(rec)
    return out


class InterfaceCache:
    """What :func:`measure_interfaces` measured per mesh object and per pair, for one set of planes.

    Parts that a later call gets unchanged (the same trimesh objects) are not measured again: their
    faces on the planes and their unions, and every pair's contacts and interface record, come from
    here. The cache holds a reference to each mesh it keys on (so an id is never reused meanwhile).
    """

    def __init__(self, planes: np.ndarray):
        self.planes = np.array(planes, dtype=np.float64).reshape(-1, 4)
        self.frames = [plane_frame(pl) for pl in self.planes]
        self._regions: dict = {}
        self._records: dict = {}

    def fits(self, planes: np.ndarray) -> bool:
        return planes.shape == self.planes.shape and bool(np.array_equal(planes, self.planes))

    def regions(self, part: trimesh.Trimesh, tol_mm: float) -> dict:
        key = (id(part), tol_mm)
        hit = self._regions.get(key)
        if hit is None:
            hit = self._regions[key] = (part, _part_regions(part, self.planes, self.frames, tol_mm))
        return hit[1]

    def record(self, part, other_part, y, mine, theirs, tol_mm, min_area):
        """Part ``part``'s interface record with part ``y`` (``other_part``), or None if they do not touch."""
        key = (id(part), id(other_part), y, tol_mm, min_area)
        hit = self._records.get(key)
        if hit is None:
            pieces = []
            for (p, sign), (sel, polys, union) in mine.items():
                other = theirs.get((p, -sign))
                if other is None:
                    continue
                contact = shapely.intersection(union, other[2])
                if contact.area <= min_area:
                    continue
                pieces.append((p, sign, contact, sel[_shares(polys, union, contact, min_area * 1e-3)]))
            rec = _interface_record(part, y, pieces, self.frames) if pieces else None
            hit = self._records[key] = (part, other_part, rec)
        return hit[2]


def _part_regions(part: trimesh.Trimesh, planes: np.ndarray, frames: list, tol_mm: float) -> dict:
    """{(plane, sign): (face indices, their 2D triangles, their union)} of one part's faces on the planes.

    A face lies on a plane when its normal is (anti)parallel to the plane's and its three vertices are
    within ``tol_mm``; the distances are computed only for the faces whose normal is aligned with some plane.
    """
    mine: dict = {}
    if not len(part.faces):
        return mine
    align = part.face_normals @ planes[:, :3].T
    aligned = np.abs(align) > 1 - 1e-6
    cand = np.flatnonzero(aligned.any(axis=1))
    if not len(cand):
        return mine
    tri = part.vertices[part.faces[cand]]
    dist = np.abs(np.einsum("fvc,pc->fpv", tri, planes[:, :3]) - planes[None, :, 3:4])
    on = (dist.max(axis=2) < tol_mm) & aligned[cand]
    hit = np.flatnonzero(on.any(axis=1))
    cut = cand[hit]
    pl = np.argmax(on[hit], axis=1)
    sg = np.sign(align[cut, pl])
    for p in np.unique(pl):
        for sign in (1.0, -1.0):
            m = (pl == p) & (sg == sign)
            if m.any():
                polys = _triangles_2d(tri[hit[m]], frames[p])
                mine[(int(p), sign)] = (cut[m], polys, _union(polys))
    return mine


def _union(polys: np.ndarray):
    """The union of triangles that tile a region (a part's faces on one plane, facing one way).

    Such triangles do not overlap, so the (much faster) coverage union applies; it is checked by its
    area (a valid coverage keeps the sum of the triangles' areas) and the general union used otherwise.
    """
    areas = shapely.area(polys)
    try:
        union = shapely.coverage_union_all(polys)
    except shapely.errors.GEOSException:
        union = None
    total = float(areas.sum())
    if union is None or not union.is_valid or abs(union.area - total) > 1e-9 * max(total, 1e-300):
        return shapely.union_all(polys)
    return union


def _shares(polys: np.ndarray, region, contact, eps: float) -> np.ndarray:
    """Which triangles (shapely polygons tiling ``region``) overlap ``contact`` (a part of ``region``) by
    more than ``eps`` of area: (t,) bool.

    A triangle loses at most ``region.area - contact.area`` to the part of the region outside the
    contact, so most are decided by their own area; only the rest are intersected with the contact.
    """
    areas = shapely.area(polys)
    slack = 1e-9 * max(float(region.area), 1e-300)
    deficit = max(float(region.area) - float(contact.area), 0.0) + slack
    sure = areas - deficit > eps * (1 + 1e-9) + slack
    never = areas < eps * (1 - 1e-9)
    todo = ~sure & ~never
    out = sure.copy()
    if todo.any():
        shapely.prepare(contact)
        idx = np.flatnonzero(todo)
        near = shapely.intersects(contact, polys[idx])
        idx = idx[near]
        if len(idx):
            out[idx] = shapely.area(shapely.intersection(polys[idx], contact)) > eps
    return out


def plane_frame(plane: np.ndarray) -> np.ndarray:
    """(3, 3) rows ``(e1, e2, origin)`` spanning a plane ``(nx, ny, nz, offset)``: 3D = origin + u e1 + v e2."""
    n = np.asarray(plane[:3], dtype=np.float64)
    basis = _plane_basis(n)
    return np.vstack([basis, n * float(plane[3])])


def _triangles_2d(tri: np.ndarray, frame: np.ndarray) -> np.ndarray:
    """Shapely polygons of triangles (m, 3, 3) projected into a :func:`plane_frame`."""
    uv = (tri - frame[2]) @ frame[:2].T
    return shapely.polygons(np.concatenate([uv, uv[:, :1]], axis=1))


def _interface_record(part: trimesh.Trimesh, other: int, pieces: list, frames: list) -> dict:
    """One interface dict (see :func:`measure_interfaces`) from its per-plane contacts."""
    areas = np.array([c.area for _, _, c, _ in pieces])
    cents = []
    for p, _, contact, _ in pieces:
        c = np.asarray(contact.centroid.coords[0])
        cents.append(frames[p][2] + c[0] * frames[p][0] + c[1] * frames[p][1])
    point = (np.array(cents) * areas[:, None]).sum(axis=0) / areas.sum()
    faces = np.unique(np.concatenate([f for *_, f in pieces])).astype(np.int64)
    a = part.area_faces[faces]
    normal = (part.face_normals[faces] * a[:, None]).sum(axis=0)
    normal /= np.linalg.norm(normal)
    verts = part.vertices[np.unique(part.faces[faces])]
    dev = 0.0
    if len(verts) >= 3:
        _, _, vt = np.linalg.svd(verts - verts.mean(axis=0), full_matrices=False)
        pn = vt[-1] if vt[-1] @ normal >= 0 else -vt[-1]
        dev = float(np.abs((verts - verts.mean(axis=0)) @ pn).max())
    main = int(np.argmax(areas))
    return {"other": int(other), "normal": normal.tolist(), "point": point.tolist(), "area_mm2": float(areas.sum()),
            "max_dev_mm": dev, "faces": faces, "plane": int(pieces[main][0]), "contact": pieces[main][2],
            "frame": frames[pieces[main][0]]}


def _plane_basis(n: np.ndarray) -> np.ndarray:
    """(2, 3) orthonormal in-plane axes for unit normal ``n``."""
    e1 = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    return np.stack([e1, np.cross(n, e1)])
