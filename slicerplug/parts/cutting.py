"""Exact planar cuts of the input mesh along a voxel labelling (paper §4.5).

Every boundary patch between two labels (the midpoints of face-adjacent voxels of the two labels,
split into connected patches) gets one best-fit plane. The input mesh is then cut with manifold3d,
on demand: a fragment is split by a patch plane only while it holds a substantial number of voxels of
both labels of a patch that lies inside it; pure fragments are assigned to their label, and each
part is the union of its fragments (internal cut faces vanish). Every cut face is exact and lies on
one plane, the original surface is kept everywhere else.

All manifold3d calls go through :func:`checked` because manifold3d fails quietly (an empty result
with a status code).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely
import trimesh
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from ..geometry.containment import points_inside
from ..errors import ExportError
from ..geometry import manifold as mf
from ..geometry.manifold import Manifold, checked
from .snapping import FaceSnapper
from .patches import Patch, Voxels, _auxiliary_plane, _fragment_plane, interface_patches, labelled_voxels

__all__ = ["CutResult", "Patch", "Voxels", "checked", "cut_along_labels", "interface_patches", "labelled_voxels",
           "measure_interfaces", "to_manifold", "to_trimesh"]


@dataclass
class CutResult:
    """Parts as manifolds (input frame), the patches and which of them were used as cuts."""

    manifolds: list
    patches: list
    used: list
    fragments: int
    fragment_label: list
    planes: np.ndarray  # (p, 4) rows (nx, ny, nz, offset): every distinct plane actually cut
    meshes: list  # the manifolds as trimesh (empty mesh for an empty part)
    interfaces: list  # per part, measure_interfaces() of ``meshes``


def to_manifold(mesh: trimesh.Trimesh, *, what: str = "input mesh") -> Manifold:
    """A manifold3d solid from a closed trimesh (raises :class:`ExportError` if not a volume)."""
    man, why = mf.solid(mesh.vertices, mesh.faces, merge=True)
    if man is None:
        if why in ("no triangles", "non-finite coordinates"):
            raise ExportError(f"{what} has {why}")
        raise ExportError(f"{what} is not a closed manifold volume (manifold3d: {mf.reason(why)}); repair it first")
    if man.volume() < 0:
        raise ExportError(f"{what} has inverted faces")
    return man


def to_trimesh(man: Manifold, *, drop_below_mm3: float = 0.0) -> trimesh.Trimesh:
    """A trimesh from a manifold, dropping the zero-volume slivers that unions can leave behind.

    drop_below_mm3 : components whose |volume| is below this are removed
    """
    verts, faces = mf.arrays(man)
    if len(faces) == 0:
        return trimesh.Trimesh(np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64), process=False)
    ncomp, comp = _face_components(faces, len(verts))
    if ncomp > 1:
        tri = verts[faces]
        vol6 = np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2]))
        comp_vol = np.bincount(comp, weights=vol6, minlength=ncomp) / 6.0
        keep = np.abs(comp_vol) > drop_below_mm3
        faces = faces[keep[comp]]
    out = trimesh.Trimesh(verts, faces, process=False)
    out.remove_unreferenced_vertices()
    return out


def components(man: Manifold, *, drop_below_mm3: float = 0.0) -> list[Manifold]:
    """The connected solids of ``man`` whose |volume| exceeds ``drop_below_mm3``.

    Components are counted on the mesh arrays first (vectorised): when only one is a real solid the
    manifold is returned as is (the zero-volume slivers that cuts and unions leave ride along and are
    dropped by :func:`to_trimesh`); otherwise ``Manifold.decompose`` splits it. (Rebuilding a solid
    from a sub-mesh is not safe: manifold3d's constructor can change such a mesh.)
    """
    verts, faces = mf.arrays(man)
    if len(faces) == 0:
        return []
    ncomp, comp = _face_components(faces, len(verts))
    if ncomp == 1:
        return [man]
    tri = verts[faces]
    vol6 = np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2]))
    comp_vol = np.bincount(comp, weights=vol6, minlength=ncomp) / 6.0
    real = int(np.count_nonzero(np.abs(comp_vol) > drop_below_mm3))
    if real <= 1:
        return [man] if real == 1 else []
    return [c for c in checked(man, "a cut piece").decompose() if abs(c.volume()) > drop_below_mm3]


def _face_components(faces: np.ndarray, nv: int):
    """Connected components of faces through shared vertices: (count, (nf,) label)."""
    nf = len(faces)
    rows = np.repeat(np.arange(nf), 3)
    g = coo_matrix((np.ones(3 * nf, dtype=np.int8), (rows, faces.reshape(-1))), shape=(nf, nv)).tocsr()
    # Faces connect through vertices: components of the bipartite face-vertex graph.
    n, lab = connected_components(_bipartite(g), directed=False)
    return _relabel(lab[:nf])


def _bipartite(fv):
    from scipy.sparse import bmat

    return bmat([[None, fv], [fv.T, None]]).tocsr()


def _relabel(lab):
    uniq, inv = np.unique(lab, return_inverse=True)
    return len(uniq), inv


def cut_along_labels(mesh: trimesh.Trimesh, labels: np.ndarray, origin: np.ndarray, pitch: float, *,
                     min_share: float = 0.002, min_voxels: int = 4, ups: np.ndarray | None = None,
                     max_aux: int = 8) -> CutResult:
    """Cut ``mesh`` into one solid per label with planar interfaces.

    labels : (nx, ny, nz) int, -1 outside else a part index in [0, k)
    min_share : a label counts as present in a fragment from this share of the fragment's voxels
        (and at least ``min_voxels``)
    ups : (k, 3) optional part up-vectors (candidate plane normals)
    max_aux : a fragment still holding several labels once its patch planes are spent may be split
        by up to this many auxiliary planes (fitted to the labels' contact inside the fragment), so
        that a part is not swallowed by its neighbour
    returns : ``CutResult`` with k manifolds (input frame; an empty manifold for a label that got no
        fragment)
    """
    solid = to_manifold(mesh)
    vox = labelled_voxels(labels, origin, pitch)
    if vox.k == 0:
        raise ExportError("the label grid has no labelled voxel")
    patches = interface_patches(labels, origin, pitch, ups=ups)
    snap = FaceSnapper(mesh.vertices, mesh.faces, reach_mm=pitch, min_area_mm2=4.0 * pitch**2)
    tree = cKDTree(vox.centres)
    total_vol = solid.volume()
    sliver = 1e-9 * total_vol
    comps = components(checked(solid, "input"))
    if len(comps) > 1:
        # overlapping shells (common in downloaded models) would give overlapping parts: merge them
        solid = mf.union(comps, step="union of the input's shells")
        comps = components(solid)
    queue = [(comp, None, frozenset()) for comp in comps]
    used_any: set[int] = set()
    planes_used: list[tuple[np.ndarray, float]] = []
    patch_plane: dict[int, tuple[np.ndarray, float]] = {}
    shared = np.bincount([p.plane_id for p in patches], minlength=len(patches))
    frags, frag_label = [], []
    n_split = n_aux = 0
    while queue:
        frag, vidx, used = queue.pop()
        if vidx is None:
            vidx = _voxels_in(frag, vox, np.arange(len(vox.label)))
        lab = vox.label[vidx]
        counts = np.bincount(lab, minlength=vox.k)
        total = int(counts.sum())
        if total == 0:
            frags.append(frag)
            frag_label.append(_nearest_label(frag, vox, tree))
            continue
        present = counts >= max(min_voxels, min_share * total)
        best = -1
        if present.sum() > 1:
            inside = np.zeros(len(vox.label), dtype=bool)
            inside[vidx] = True
            best_score = 0
            for pi, p in enumerate(patches):
                if p.plane_id in used or not (present[p.a] and present[p.b]):
                    continue
                score = int(np.count_nonzero(inside[p.va] & inside[p.vb]))
                if score > best_score:
                    best, best_score = pi, score
        if best < 0:
            aux = None
            if present.sum() > 1 and sum(1 for u in used if u < 0) < max_aux:
                aux = _auxiliary_plane(patches, vox, vidx, counts, present, ups, min_voxels)
            if aux is None:
                frags.append(frag)
                frag_label.append(int(np.argmax(counts)))
                continue
            normal, offset, pa, pb = aux
            n_aux += 1
            tag, what = -n_aux, f"auxiliary cut {n_aux} (labels {pa}|{pb})"
        else:
            p = patches[best]
            if not any(patches[u].plane_id == p.plane_id for u in used_any):
                used_any.add(best)
            if shared[p.plane_id] > 1:  # a plane shared by several patches stays as fitted
                normal, offset = p.normal, p.offset
            elif best in patch_plane:  # one plane per patch, whichever fragment it cuts
                normal, offset = patch_plane[best]
            else:
                normal, offset = _fragment_plane(p, vox, vidx, ups)
                patch_plane[best] = (normal, offset)
            tag, what = p.plane_id, f"plane cut {n_split + 1} (labels {p.a}|{p.b})"
        offset = snap.offset(normal, offset)  # onto a flat face of the model within a voxel
        if best >= 0 and best in patch_plane:
            patch_plane[best] = (normal, offset)
        n_split += 1
        planes_used.append((normal, offset))
        pos, neg = checked(frag.split_by_plane(tuple(normal), offset), what)
        side = vox.centres[vidx] @ normal > offset
        for piece, pv in ((pos, vidx[side]), (neg, vidx[~side])):
            if piece.is_empty():
                continue
            comps = components(piece, drop_below_mm3=sliver)
            if len(comps) == 1:
                queue.append((comps[0], pv, used | {tag}))
            else:
                for c in comps:
                    queue.append((c, _voxels_in(c, vox, pv), used | {tag}))
    manifolds = []
    for label in range(vox.k):
        mine = [f for f, l in zip(frags, frag_label) if l == label]
        if not mine:
            manifolds.append(Manifold())
            continue
        manifolds.append(mf.union(mine, step=f"union of part {label + 1}") if len(mine) > 1 else mine[0])
    planes = np.array([[*n, d] for n, d in planes_used]).reshape(-1, 4)
    if len(planes):
        planes = np.unique(np.round(planes, 12), axis=0)
        manifolds, meshes, faces = _repair_planarity(manifolds, planes, vox, pitch=pitch, sliver=sliver)
    else:
        meshes = [to_trimesh(m, drop_below_mm3=sliver) if not m.is_empty() else _empty() for m in manifolds]
        faces = [[] for _ in meshes]
    return CutResult(manifolds, patches, sorted(used_any), len(frags), frag_label, planes, meshes, faces)


def _badness(meshes, planes, pitch, tol_share=0.01):
    """(number of interfaces off their plane by > tol_share of the part size, their excess), interfaces."""
    diag = max((float(np.linalg.norm(np.ptp(m.vertices, axis=0))) for m in meshes if len(m.faces)), default=1.0)
    faces = measure_interfaces(meshes, planes, tol_mm=1e-6 * diag + 1e-9)
    count, excess = 0, 0.0
    for m, fl in zip(meshes, faces):
        size = float(np.linalg.norm(np.ptp(m.vertices, axis=0))) if len(m.faces) else 1.0
        for f in fl:
            over = f["max_dev_mm"] / size - tol_share
            if over > 0:
                count += 1
                excess += over
    return (count, excess), faces


def _repair_planarity(manifolds, planes, vox, *, pitch, sliver, max_rounds: int = 12, max_trials: int = 8,
                      budget_s: float = 3.0):
    """Re-divide pairs of parts whose shared interface spans several planes.

    Parts x and y meet on faces of several cut planes when fragments on both sides of a later cut
    were assigned differently. Their union is split again by the pair's dominant plane alone and each
    piece goes to x or y by its voxels, so their interface becomes that one plane (the union's
    boundary with every other part is unchanged). A re-division is kept only if the number (then the
    excess) of non-planar interfaces drops.
    """
    meshes = [to_trimesh(m, drop_below_mm3=sliver) if not m.is_empty() else _empty() for m in manifolds]
    score, faces = _badness(meshes, planes, pitch)
    if score[0] == 0:
        return manifolds, meshes, faces
    import time

    t_end = time.perf_counter() + budget_s
    tried: set[tuple[int, int, int]] = set()
    for _ in range(max_rounds):
        if score[0] == 0:
            break
        cands = []
        for x, fl in enumerate(faces):
            if not fl:
                continue
            size = float(np.linalg.norm(np.ptp(meshes[x].vertices, axis=0)))
            for f in fl:
                y = f["other"]
                if x < y and f["max_dev_mm"] > 0.01 * size and (x, y, f["plane"]) not in tried:
                    cands.append((f["max_dev_mm"] / size, x, y, f["plane"]))
        if not cands:
            break
        improved = False
        for _, x, y, pl in sorted(cands, reverse=True):
            if len(tried) >= max_trials or time.perf_counter() > t_end:
                break
            tried.add((x, y, pl))
            trial = _redivide(manifolds, x, y, planes[pl], vox, sliver)
            if trial is None:
                continue
            tmeshes = list(meshes)
            tmeshes[x], tmeshes[y] = (to_trimesh(trial[0], drop_below_mm3=sliver), to_trimesh(trial[1], drop_below_mm3=sliver))
            if not len(tmeshes[x].faces) or not len(tmeshes[y].faces):
                continue
            tscore, tfaces = _badness(tmeshes, planes, pitch)
            if tscore < score:
                manifolds = list(manifolds)
                manifolds[x], manifolds[y] = trial
                meshes, score, faces = tmeshes, tscore, tfaces
                improved = True
                break
        if not improved:
            break
    return manifolds, meshes, faces


def _redivide(manifolds, x, y, plane, vox, sliver):
    """Parts x and y re-divided by one plane: (new x, new y) or None.

    Each solid piece of their union goes to the label with more voxels in it; if that gives one
    label everything, the two sides of the plane go to the label that dominates each side.
    """
    both = mf.union([manifolds[x], manifolds[y]], step=f"union of parts {x + 1} and {y + 1}")
    pos, neg = checked(both.split_by_plane(tuple(plane[:3]), float(plane[3])), f"re-cut of parts {x + 1}/{y + 1}")
    cand = np.flatnonzero((vox.label == x) | (vox.label == y))
    pieces = []  # (solid, side, voxels of x, voxels of y)
    for side, piece in enumerate((pos, neg)):
        if piece.is_empty():
            continue
        for comp in components(piece, drop_below_mm3=sliver):
            inside = _voxels_in(comp, vox, cand)
            pieces.append((comp, side, int(np.count_nonzero(vox.label[inside] == x)),
                           int(np.count_nonzero(vox.label[inside] == y))))
    to_x = [nx >= ny for _, _, nx, ny in pieces]
    if all(to_x) or not any(to_x):
        sx = [sum(p[2] for p in pieces if p[1] == s) for s in (0, 1)]
        sy = [sum(p[3] for p in pieces if p[1] == s) for s in (0, 1)]
        x_side = 0 if sx[0] - sy[0] >= sx[1] - sy[1] else 1
        to_x = [p[1] == x_side for p in pieces]
    side_x = [p[0] for p, t in zip(pieces, to_x) if t]
    side_y = [p[0] for p, t in zip(pieces, to_x) if not t]
    if not side_x or not side_y:
        return None
    ux = mf.union(side_x, step=f"union of part {x + 1}") if len(side_x) > 1 else side_x[0]
    uy = mf.union(side_y, step=f"union of part {y + 1}") if len(side_y) > 1 else side_y[0]
    return ux, uy


def _empty() -> trimesh.Trimesh:
    return trimesh.Trimesh(np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64), process=False)


def _voxels_in(frag: Manifold, vox: Voxels, candidates: np.ndarray) -> np.ndarray:
    """Indices (subset of ``candidates``) of labelled voxels whose centre lies inside ``frag``."""
    if len(candidates) == 0:
        return candidates
    verts, faces = mf.arrays(frag)
    pts = vox.centres[candidates]
    lo, hi = verts.min(axis=0), verts.max(axis=0)
    box = np.all((pts >= lo) & (pts <= hi), axis=1)
    cand = candidates[box]
    if len(cand) == 0:
        return cand
    return cand[points_inside(verts, faces, vox.centres[cand])]


def _nearest_label(frag: Manifold, vox: Voxels, tree: cKDTree) -> int:
    verts, _ = mf.arrays(frag)
    if len(verts) > 200:
        verts = verts[:: len(verts) // 200]
    _, nn = tree.query(verts)
    return int(np.bincount(vox.label[nn], minlength=vox.k).argmax())


def measure_interfaces(parts: list[trimesh.Trimesh], planes: np.ndarray, *, tol_mm: float) -> list[list[dict]]:
    """The flat faces each part shares with each other part, measured as the contact region.

    On each cut plane, the faces of part x lying on it and facing one way are projected into the
    plane and unioned (shapely); so are part y's faces facing the other way. Their intersection is the
    contact: x and y touch where it has area. This does not depend on how either side's cut face is
    triangulated (manifold3d 4 merges coplanar triangles, so the vertices of one side's outline need not
    appear on the other side).

    parts : k closed meshes in one frame
    planes : (p, 4) float, rows ``(nx, ny, nz, offset)`` of the cut planes used
    tol_mm : how far a face's vertices may be from a plane to lie on it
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
    frames = [plane_frame(pl) for pl in planes]
    # regions[x][(p, sign)] = (face indices, their 2D triangles as polygons, their union)
    regions: list[dict] = []
    for part in parts:
        mine: dict = {}
        if len(part.faces):
            tri = part.vertices[part.faces]
            dist = np.abs(np.einsum("fvc,pc->fpv", tri, planes[:, :3]) - planes[None, :, 3:4])
            align = part.face_normals @ planes[:, :3].T
            on = (dist.max(axis=2) < tol_mm) & (np.abs(align) > 1 - 1e-6)
            cut = np.flatnonzero(on.any(axis=1))
            pl = np.argmax(on[cut], axis=1)
            sg = np.sign(align[cut, pl])
            for p in np.unique(pl):
                for sign in (1.0, -1.0):
                    sel = cut[(pl == p) & (sg == sign)]
                    if len(sel):
                        polys = _triangles_2d(tri[sel], frames[p])
                        mine[(int(p), sign)] = (sel, polys, shapely.union_all(polys))
        regions.append(mine)
    scale = max(float(np.ptp(np.concatenate([q.vertices for q in parts if len(q.vertices)]), axis=0).max()), 1e-9)
    min_area = max(tol_mm * scale, 1e-12 * scale * scale)
    for x in range(len(parts)):
        touching: dict[int, list] = {}
        for (p, sign), (sel, polys, union) in regions[x].items():
            for y in range(len(parts)):
                other = regions[y].get((p, -sign)) if y != x else None
                if other is None:
                    continue
                contact = shapely.intersection(union, other[2])
                if contact.area <= min_area:
                    continue
                share = shapely.area(shapely.intersection(polys, contact))
                touching.setdefault(y, []).append((p, sign, contact, sel[share > min_area * 1e-3]))
        for y, pieces in sorted(touching.items()):
            out[x].append(_interface_record(parts[x], y, pieces, frames))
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
