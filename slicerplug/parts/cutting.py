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

from dataclasses import dataclass, field

import numpy as np
import trimesh
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from ..errors import ExportError
from ..geometry import manifold as mf
from ..geometry.grid import voxelize_mesh
from ..geometry.manifold import Manifold, checked
from ..geometry.measure import shell_volumes
from .snapping import FaceSnapper
from .interfaces import InterfaceCache, measure_interfaces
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
        comp_vol = shell_volumes(verts[faces], comp, ncomp)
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
    comp_vol = shell_volumes(verts[faces], comp, ncomp)
    real = int(np.count_nonzero(np.abs(comp_vol) > drop_below_mm3))
    if real <= 1:
        return [man] if real == 1 else []
    return [c for c in checked(man, "a cut piece").decompose() if abs(c.volume()) > drop_below_mm3]


def _face_components(faces: np.ndarray, nv: int):
    """Connected components of faces through shared vertices: (count, (nf,) label).

    Faces connect through vertices: the components of the graph of the faces' edges on the vertices,
    each face taking its first vertex's component.
    """
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]]])
    g = coo_matrix((np.ones(len(e), dtype=np.int8), (e[:, 0], e[:, 1])), shape=(nv, nv))
    _, lab = connected_components(g, directed=False)
    return _relabel(lab[faces[:, 0]])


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

    Steps: the input as one solid (overlapping shells merged) -> fragments split by patch planes
    while they hold several labels (:class:`_Cutter`) -> each label's fragments united -> interfaces
    made planar and measured.
    """
    vox = labelled_voxels(labels, origin, pitch)
    if vox.k == 0:
        raise ExportError("the label grid has no labelled voxel")
    solid, shells = _input_solid(mesh)
    sliver = 1e-9 * solid.volume()
    patches = interface_patches(labels, origin, pitch, ups=ups)
    cutter = _Cutter(vox=vox, patches=patches, ups=ups, min_voxels=min_voxels, min_share=min_share, max_aux=max_aux,
                     sliver=sliver, snap=FaceSnapper(mesh.vertices, mesh.faces, reach_mm=pitch, min_area_mm2=4.0 * pitch**2))
    frags, frag_label = cutter.run(list(shells))
    manifolds = []
    for label in range(vox.k):
        mine = [f for f, l in zip(frags, frag_label) if l == label]
        manifolds.append(mf.union(mine, step=f"union of part {label + 1}") if mine else Manifold())
    planes = np.array([[*n, d] for n, d in cutter.planes_used]).reshape(-1, 4)
    if len(planes):
        planes = np.unique(np.round(planes, 12), axis=0)
        manifolds, meshes, faces = _repair_planarity(manifolds, planes, vox, pitch=pitch, sliver=sliver)
    else:
        meshes = [to_trimesh(m, drop_below_mm3=sliver) if not m.is_empty() else _empty() for m in manifolds]
        faces = [[] for _ in meshes]
    return CutResult(manifolds, patches, sorted(cutter.used_any), len(frags), frag_label, planes, meshes, faces)


_INPUT_CACHE: dict = {}


def _input_solid(mesh: trimesh.Trimesh) -> tuple[Manifold, tuple]:
    """(the input as a manifold, its shells) — remembered for the last two meshes by their content, since
    every alternative of one model is cut from the same mesh (manifolds are immutable, so sharing is safe)."""
    import hashlib

    v = np.ascontiguousarray(mesh.vertices, dtype=np.float64)
    f = np.ascontiguousarray(mesh.faces, dtype=np.int64)
    key = (v.shape, f.shape, hashlib.blake2b(v.tobytes(), digest_size=16).digest(),
           hashlib.blake2b(f.tobytes(), digest_size=16).digest())
    hit = _INPUT_CACHE.get(key)
    if hit is None:
        solid = to_manifold(mesh)
        hit = (solid, tuple(_input_shells(solid)))
        while len(_INPUT_CACHE) >= 2:
            _INPUT_CACHE.pop(next(iter(_INPUT_CACHE)))
        _INPUT_CACHE[key] = hit
    return hit


def _input_shells(solid: Manifold) -> list[Manifold]:
    """The input's connected solids; overlapping shells (common in downloaded models) would give
    overlapping parts, so several are united first."""
    comps = components(checked(solid, "input"))
    if len(comps) > 1:
        comps = components(mf.union(comps, step="union of the input's shells"))
    return comps


@dataclass
class _Fragment:
    """A piece of the input still to be assigned: its solid, the labelled voxels inside it (None: not
    yet found) and the cut planes already used on its way (patch plane ids; auxiliary cuts negative)."""

    solid: Manifold
    voxels: np.ndarray | None
    used: frozenset


@dataclass
class _Cutter:
    """One run of the fragment splitting of :func:`cut_along_labels` and what it has used so far."""

    vox: Voxels
    patches: list
    ups: np.ndarray | None
    min_voxels: int
    min_share: float
    max_aux: int
    sliver: float
    snap: FaceSnapper
    used_any: set = field(default_factory=set)
    planes_used: list = field(default_factory=list)  # (normal, offset) of every cut made
    patch_plane: dict = field(default_factory=dict)  # patch index -> its one plane, whichever fragment it cuts
    n_split: int = 0
    n_aux: int = 0

    def __post_init__(self):
        self.tree = cKDTree(self.vox.centres)
        self.shared = np.bincount([p.plane_id for p in self.patches], minlength=len(self.patches))

    def run(self, solids: list[Manifold]) -> tuple[list[Manifold], list[int]]:
        """Split until every fragment holds one label; returns the fragments and their labels.

        A label left without any fragment (its voxels joined to another label's only through material
        thinner than a voxel, so no patch or contact plane separates them) is rescued once: the fragment
        holding most of its voxels is split by a plane between its voxels and that fragment's label's
        (:func:`_separating_plane`), and the pieces are split on as usual.
        """
        queue = [_Fragment(s, None, frozenset()) for s in solids]
        done: list[tuple[_Fragment, int]] = []
        rescued: set[int] = set()
        while True:
            self._drain(queue, done)
            labels_done = {l for _, l in done}
            sizes = np.bincount(self.vox.label, minlength=self.vox.k)
            lost = [l for l in range(self.vox.k) if l not in labels_done and l not in rescued
                    and sizes[l] >= self.min_voxels]
            if not lost or len(rescued) >= self.max_aux:
                break
            label = lost[0]
            rescued.add(label)
            held = [int(np.count_nonzero(self.vox.label[f.voxels] == label)) for f, _ in done]
            j = int(np.argmax(held)) if held else -1
            if j < 0 or held[j] < self.min_voxels:
                continue
            frag, owner = done[j]
            cut = _separating_plane(self.vox, frag.voxels, label, owner, self.patches, self.ups)
            if cut is None:
                continue
            normal, offset = cut
            s_normal, snapped = self.snap.plane(normal, offset)
            side = self.vox.centres[frag.voxels] @ s_normal > snapped
            lab = self.vox.label[frag.voxels]
            if side[lab == label].any() or not side[lab == owner].all():
                snapped = offset  # the snapped plane would not keep the two labels apart: stay in the gap
            else:
                normal = s_normal
            del done[j]
            self.n_aux += 1
            queue.extend(self._split(frag, frag.voxels, normal, snapped, -self.n_aux,
                                     f"separating cut {self.n_aux} (labels {label}|{owner})"))
        return [f.solid for f, _ in done], [l for _, l in done]

    def _drain(self, queue: list, done: list) -> None:
        """Split the queued fragments until each holds one label; append (fragment, label) to ``done``."""
        while queue:
            frag = queue.pop()
            vidx = frag.voxels if frag.voxels is not None else _voxels_in(frag.solid, self.vox,
                                                                           np.arange(len(self.vox.label)))
            frag.voxels = vidx
            counts = np.bincount(self.vox.label[vidx], minlength=self.vox.k)
            total = int(counts.sum())
            if total == 0:
                done.append((frag, _nearest_label(frag.solid, self.vox, self.tree)))
                continue
            present = counts >= max(self.min_voxels, self.min_share * total)
            cut = self._next_cut(vidx, counts, present, frag.used)
            if cut is None:
                done.append((frag, int(np.argmax(counts))))
                continue
            queue.extend(self._split(frag, vidx, *cut))

    def _best_patch(self, vidx: np.ndarray, present: np.ndarray, used: frozenset) -> int:
        """The unused patch between two present labels with the most voxel pairs inside; -1 if none."""
        if present.sum() <= 1:
            return -1
        inside = np.zeros(len(self.vox.label), dtype=bool)
        inside[vidx] = True
        best, best_score = -1, 0
        for pi, p in enumerate(self.patches):
            if p.plane_id in used or not (present[p.a] and present[p.b]):
                continue
            score = int(np.count_nonzero(inside[p.va] & inside[p.vb]))
            if score > best_score:
                best, best_score = pi, score
        return best

    def _next_cut(self, vidx, counts, present, used):
        """(normal, offset, tag, what) of the plane that splits this fragment next, or None."""
        best = self._best_patch(vidx, present, used)
        if best < 0:
            aux = None
            if present.sum() > 1 and sum(1 for u in used if u < 0) < self.max_aux:
                aux = _auxiliary_plane(self.patches, self.vox, vidx, counts, present, self.ups, self.min_voxels)
            if aux is None:
                return None
            normal, offset, pa, pb = aux
            self.n_aux += 1
            tag, what = -self.n_aux, f"auxiliary cut {self.n_aux} (labels {pa}|{pb})"
        else:
            p = self.patches[best]
            if not any(self.patches[u].plane_id == p.plane_id for u in self.used_any):
                self.used_any.add(best)
            if self.shared[p.plane_id] > 1:  # a plane shared by several patches stays as fitted
                normal, offset = p.normal, p.offset
            elif best in self.patch_plane:  # one plane per patch, whichever fragment it cuts
                normal, offset = self.patch_plane[best]
            else:
                normal, offset = _fragment_plane(p, self.vox, vidx, self.ups)
                self.patch_plane[best] = (normal, offset)
            tag, what = p.plane_id, f"plane cut {self.n_split + 1} (labels {p.a}|{p.b})"
        normal, offset = self.snap.plane(normal, offset)  # onto a flat face of the model within a voxel
        if best >= 0 and best in self.patch_plane:
            self.patch_plane[best] = (normal, offset)
        return normal, offset, tag, what

    def _split(self, frag: _Fragment, vidx, normal, offset, tag, what) -> list[_Fragment]:
        """The fragment's pieces on both sides of the plane, each with its voxels."""
        self.n_split += 1
        self.planes_used.append((normal, offset))
        pos, neg = checked(frag.solid.split_by_plane(tuple(normal), offset), what)
        side = self.vox.centres[vidx] @ normal > offset
        out = []
        for piece, pv in ((pos, vidx[side]), (neg, vidx[~side])):
            if piece.is_empty():
                continue
            comps = components(piece, drop_below_mm3=self.sliver)
            if len(comps) == 1:
                out.append(_Fragment(comps[0], pv, frag.used | {tag}))
            else:
                out.extend(_Fragment(c, _voxels_in(c, self.vox, pv), frag.used | {tag}) for c in comps)
        return out


def _separating_plane(vox: Voxels, vidx: np.ndarray, a: int, b: int, patches: list, ups) -> tuple | None:
    """(normal, offset) of a plane with label ``a``'s voxels (of ``vidx``) below it and label ``b``'s above,
    in the middle of the widest gap between them, or None when no candidate normal leaves half a voxel.

    Candidate normals: the 26 grid directions, both labels' up-vectors, the normals of ``a``'s patches
    and the direction from ``a``'s centroid to ``b``'s.
    """
    lab = vox.label[vidx]
    pa, pb = vox.centres[vidx[lab == a]], vox.centres[vidx[lab == b]]
    if not len(pa) or not len(pb):
        return None
    steps = np.array([(i, j, k) for i in (-1, 0, 1) for j in (-1, 0, 1) for k in (-1, 0, 1) if i or j or k], float)
    cands = [steps, pb.mean(axis=0, keepdims=True) - pa.mean(axis=0, keepdims=True)]
    if ups is not None:
        cands.append(np.asarray(ups, float)[[a, b]])
    cands += [np.array([p.normal, -np.asarray(p.normal)]) for p in patches if a in (p.a, p.b)]
    normals = np.concatenate(cands)
    length = np.linalg.norm(normals, axis=1)
    normals = normals[length > 1e-12] / length[length > 1e-12, None]
    top_a = (pa @ normals.T).max(axis=0)
    low_b = (pb @ normals.T).min(axis=0)
    gap = low_b - top_a
    best = int(np.argmax(gap))
    if gap[best] < 0.5 * vox.pitch:
        return None
    return normals[best], float(0.5 * (top_a[best] + low_b[best]))


def _badness(meshes, planes, pitch, tol_share=0.01, cache: InterfaceCache | None = None):
    """(number of interfaces off their plane by > tol_share of the part size, their excess), interfaces.

    cache : shared by the calls of one repair, so parts left unchanged by a trial are not measured again
    """
    sizes = [float(np.linalg.norm(np.ptp(m.vertices, axis=0))) if len(m.faces) else None for m in meshes]
    diag = max((d for d in sizes if d is not None), default=1.0)
    faces = measure_interfaces(meshes, planes, tol_mm=1e-6 * diag + 1e-9, cache=cache)
    count, excess = 0, 0.0
    for d, fl in zip(sizes, faces):
        size = d if d is not None else 1.0
        for f in fl:
            over = f["max_dev_mm"] / size - tol_share
            if over > 0:
                count += 1
                excess += over
    return (count, excess), faces


def _repair_planarity(manifolds, planes, vox, *, pitch, sliver, max_rounds: int = 12, max_trials: int = 8):
    """Re-divide pairs of parts whose shared interface spans several planes.

    Parts x and y meet on faces of several cut planes when fragments on both sides of a later cut
    were assigned differently. Their union is split again by the pair's dominant plane alone and each
    piece goes to x or y by its voxels, so their interface becomes that one plane (the union's
    boundary with every other part is unchanged). A re-division is kept only if the number (then the
    excess) of non-planar interfaces drops. At most ``max_trials`` re-divisions are tried: a count, not a
    clock, so the parts do not depend on the machine's load (idle, the largest repair of the 80 mm
    armadillo's alternatives took 2.7 s).
    """
    meshes = [to_trimesh(m, drop_below_mm3=sliver) if not m.is_empty() else _empty() for m in manifolds]
    cache = InterfaceCache(planes)
    score, faces = _badness(meshes, planes, pitch, cache=cache)
    if score[0] == 0:
        return manifolds, meshes, faces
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
            if len(tried) >= max_trials:
                break
            tried.add((x, y, pl))
            trial = _redivide(manifolds, x, y, planes[pl], vox, sliver)
            if trial is None:
                continue
            tmeshes = list(meshes)
            tmeshes[x], tmeshes[y] = (to_trimesh(trial[0], drop_below_mm3=sliver), to_trimesh(trial[1], drop_below_mm3=sliver))
            if not len(tmeshes[x].faces) or not len(tmeshes[y].faces):
                continue
            tscore, tfaces = _badness(tmeshes, planes, pitch, cache=cache)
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
    # the voxel centres are lattice points: the sampler's own column-parity voxeliser on the sub-lattice
    # spanning them (the one point-in-mesh of the package; geometry/grid.py)
    pts = vox.centres[cand]
    corner = pts.min(axis=0)
    ijk = np.rint((pts - corner) / vox.pitch).astype(np.int64)
    occ, _ = voxelize_mesh(verts, faces, vox.pitch, origin=corner, dims=ijk.max(axis=0) + 1)
    return cand[occ[tuple(ijk.T)]]


def _nearest_label(frag: Manifold, vox: Voxels, tree: cKDTree) -> int:
    verts, _ = mf.arrays(frag)
    if len(verts) > 200:
        verts = verts[:: len(verts) // 200]
    _, nn = tree.query(verts)
    return int(np.bincount(vox.label[nn], minlength=vox.k).argmax())
