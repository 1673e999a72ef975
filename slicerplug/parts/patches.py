"""Boundary patches between voxel labels and the planes that cut them (paper §4.5).

A *patch* is a connected set of faces between face-adjacent voxels of two labels; its plane is a
PCA fit of the face midpoints. Patches of one part that lie on one plane share it. When a plane cuts
a fragment of the mesh, its normal and offset are re-chosen among a few candidates to misclassify the
fewest voxels of the two labels in that fragment; :func:`_auxiliary_plane` finds a new plane when a
fragment is still mixed after its patches are spent.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree


@dataclass(frozen=True)
class Patch:
    """One connected boundary patch between labels ``a < b`` and its best-fit plane.

    ``normal`` points from label ``a`` into label ``b``; the plane is ``normal . x = offset``.
    ``va``/``vb`` index the labelled voxels on either side of each patch face (into ``Voxels``).
    """

    a: int
    b: int
    normal: np.ndarray
    offset: float
    point: np.ndarray
    n_faces: int
    max_dev_mm: float
    va: np.ndarray = field(repr=False)
    vb: np.ndarray = field(repr=False)
    mids: np.ndarray = field(repr=False, default=None)
    dirs: np.ndarray = field(repr=False, default=None)
    plane_id: int = -1


@dataclass(frozen=True)
class Voxels:
    """Labelled voxels flattened: ``centres`` (n, 3) in the input frame, ``label`` (n,) int."""

    centres: np.ndarray
    label: np.ndarray
    pitch: float
    k: int


def labelled_voxels(labels: np.ndarray, origin: np.ndarray, pitch: float) -> Voxels:
    """Flatten a label grid (nx, ny, nz) int to its labelled voxel centres."""
    idx = np.argwhere(labels >= 0)
    lab = labels[tuple(idx.T)].astype(np.int64)
    k = int(lab.max()) + 1 if len(lab) else 0
    return Voxels(np.asarray(origin, float) + pitch * idx, lab, float(pitch), k)


def interface_patches(labels: np.ndarray, origin: np.ndarray, pitch: float, *, merge_angle_deg: float = 10.0,
                      merge_dist_voxels: float = 2.0, ups: np.ndarray | None = None) -> list[Patch]:
    """Connected boundary patches between labels, each with its PCA plane.

    Patches of one label pair whose planes agree (normals within ``merge_angle_deg``, each centroid
    within ``merge_dist_voxels`` voxels of the other's plane) are merged and refitted as one.

    labels : (nx, ny, nz) int, -1 outside
    ups : (k, 3) optional part up-vectors, tried as plane normals (a part often rests on its interface)
    returns : patches sorted by size, largest first
    """
    nx, ny, nz = labels.shape
    flat_index = -np.ones(labels.shape, dtype=np.int64)
    mask = labels >= 0
    flat_index[mask] = np.arange(int(mask.sum()))
    # argwhere order == C order == the order of flat_index numbering above.
    la, lb, mids, dirs, ia, ib = [], [], [], [], [], []
    for axis in range(3):
        sl0 = [slice(None)] * 3
        sl1 = [slice(None)] * 3
        sl0[axis] = slice(0, labels.shape[axis] - 1)
        sl1[axis] = slice(1, None)
        l0, l1 = labels[tuple(sl0)], labels[tuple(sl1)]
        hit = (l0 >= 0) & (l1 >= 0) & (l0 != l1)
        if not hit.any():
            continue
        pos = np.argwhere(hit)
        a0, a1 = l0[hit].astype(np.int64), l1[hit].astype(np.int64)
        step = np.zeros(3)
        step[axis] = 1.0
        f0 = flat_index[tuple(sl0)][hit]
        f1 = flat_index[tuple(sl1)][hit]
        swap = a0 > a1
        la.append(np.where(swap, a1, a0))
        lb.append(np.where(swap, a0, a1))
        ia.append(np.where(swap, f1, f0))
        ib.append(np.where(swap, f0, f1))
        mids.append(np.asarray(origin, float) + pitch * (pos + 0.5 * step))
        d = np.tile(step, (len(pos), 1))
        d[swap] *= -1.0
        dirs.append(d)
    if not la:
        return []
    la, lb = np.concatenate(la), np.concatenate(lb)
    ia, ib = np.concatenate(ia), np.concatenate(ib)
    mids, dirs = np.concatenate(mids), np.concatenate(dirs)
    patches = []
    pair_key = la * (int(lb.max()) + 1) + lb
    for key in np.unique(pair_key):
        sel = np.flatnonzero(pair_key == key)
        comp_n, comp = _patch_components(mids[sel], pitch)
        groups = [sel[comp == c] for c in range(comp_n)]
        fits = [_fit_patch(int(la[g[0]]), int(lb[g[0]]), mids[g], dirs[g], ia[g], ib[g], pitch) for g in groups]
        # Disconnected patches of one pair that lie on (nearly) one plane share one plane, so
        # the pair's interface stays a single flat face.
        order = sorted(range(len(groups)), key=lambda i: -len(groups[i]))
        merged: list[np.ndarray] = []
        merged_fit: list[Patch] = []
        for i in order:
            g, f = groups[i], fits[i]
            for m, mf in enumerate(merged_fit):
                if (f.normal @ mf.normal >= np.cos(np.radians(merge_angle_deg))
                        and abs(mf.normal @ f.point - mf.offset) <= merge_dist_voxels * pitch
                        and abs(f.normal @ mf.point - f.offset) <= merge_dist_voxels * pitch):
                    merged[m] = np.concatenate([merged[m], g])
                    s_ = merged[m]
                    merged_fit[m] = _fit_patch(int(la[s_[0]]), int(lb[s_[0]]), mids[s_], dirs[s_], ia[s_], ib[s_], pitch)
                    break
            else:
                merged.append(g)
                merged_fit.append(f)
        patches.extend(merged_fit)
    patches.sort(key=lambda p: -p.n_faces)
    patches = _share_planes(patches, pitch, merge_angle_deg, merge_dist_voxels)
    return patches


def _auxiliary_plane(patches, vox: Voxels, vidx: np.ndarray, counts: np.ndarray, present: np.ndarray, ups,
                     min_voxels: int):
    """A new plane separating two labels still mixed in one fragment: (normal, offset, a, b) or None.

    The contact faces of every present pair inside the fragment get a plane (as a patch would);
    the pair whose plane most reduces the voxels outvoted in their piece wins, if it helps enough.
    """
    inside = np.zeros(len(vox.label), dtype=bool)
    inside[vidx] = True
    by_pair: dict[tuple[int, int], list[tuple[Patch, np.ndarray]]] = {}
    for q in patches:
        if not (present[q.a] and present[q.b]):
            continue
        m = inside[q.va] & inside[q.vb]
        if np.count_nonzero(m) >= 3:
            by_pair.setdefault((q.a, q.b), []).append((q, m))
    if not by_pair:
        # labels meeting only diagonally or across sub-voxel material: voxel pairs within two voxels
        # stand in for contact faces
        by_pair = _near_contacts(vox, vidx, present)
        if not by_pair:
            return None
    total = int(counts.sum())
    now = total - int(counts.max())
    lab = vox.label[vidx]
    best = None
    for (a, b), items in by_pair.items():
        mids = np.concatenate([q.mids[m] for q, m in items])
        dirs = np.concatenate([q.dirs[m] for q, m in items])
        va = np.concatenate([q.va[m] for q, m in items])
        vb = np.concatenate([q.vb[m] for q, m in items])
        tmp = _fit_patch(a, b, mids, dirs, va, vb, vox.pitch)
        n, off = _fragment_plane(tmp, vox, vidx, ups)
        side = vox.centres[vidx] @ n > off
        left = 0
        for sd in (side, ~side):
            c = np.bincount(lab[sd], minlength=vox.k)
            left += int(c.sum() - c.max()) if c.sum() else 0
        gain = now - left
        if best is None or gain > best[0]:
            best = (gain, n, off, a, b)
    second = int(np.sort(counts)[-2])
    if best is None or best[0] < max(min_voxels, 0.25 * second):
        return None
    return best[1], best[2], best[3], best[4]


def _near_contacts(vox: Voxels, vidx: np.ndarray, present: np.ndarray) -> dict:
    """Pseudo-patches between present labels from voxel pairs at most two voxels apart."""
    lab = vox.label[vidx]
    keep = present[lab]
    idx, lab = vidx[keep], lab[keep]
    if len(idx) < 2:
        return {}
    pts = vox.centres[idx]
    pairs = cKDTree(pts).query_pairs(r=2.01 * vox.pitch, output_type="ndarray")
    if len(pairs) == 0:
        return {}
    la, lb = lab[pairs[:, 0]], lab[pairs[:, 1]]
    diff = la != lb
    pairs, la, lb = pairs[diff], la[diff], lb[diff]
    out: dict = {}
    swap = la > lb
    i0 = np.where(swap, pairs[:, 1], pairs[:, 0])
    i1 = np.where(swap, pairs[:, 0], pairs[:, 1])
    a_all, b_all = np.minimum(la, lb), np.maximum(la, lb)
    for a, b in set(zip(a_all.tolist(), b_all.tolist())):
        m = (a_all == a) & (b_all == b)
        if np.count_nonzero(m) < 3:
            continue
        pa, pb = pts[i0[m]], pts[i1[m]]
        d = pb - pa
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        fake = Patch(a, b, np.zeros(3), 0.0, np.zeros(3), int(m.sum()), 0.0, idx[i0[m]], idx[i1[m]],
                     0.5 * (pa + pb), d)
        out[(a, b)] = [(fake, np.ones(int(m.sum()), dtype=bool))]
    return out


def _fragment_plane(p: Patch, vox: Voxels, vidx: np.ndarray, ups) -> tuple[np.ndarray, float]:
    """The cut plane for patch ``p`` in a fragment holding voxels ``vidx``: (normal, offset).

    A plane cuts the whole fragment, not only the patch, so it is chosen to misclassify the fewest
    voxels of the patch's two labels *in the fragment*: candidates are the PCA normal, the two parts'
    up-vectors, the mean face direction and the axes, each at its best offset within two voxels of
    the patch (ties: PCA first for a large flat patch, up-vectors and axes first otherwise).
    """
    lab = vox.label[vidx]
    sel = vidx[(lab == p.a) | (lab == p.b)]
    pts, is_b = vox.centres[sel], vox.label[sel] == p.b
    mean_dir = p.dirs.mean(axis=0)
    # Order = preference on ties. A large, flat patch trusts its PCA plane; a small or ragged one
    # prefers a plane normal to a part's up-vector (that part then rests flat on it) or an axis.
    up_c = [] if ups is None else [np.asarray(ups[p.a], float), np.asarray(ups[p.b], float)]
    axes = [np.eye(3)[0], np.eye(3)[1], np.eye(3)[2]]
    if p.n_faces >= 30 and p.max_dev_mm <= vox.pitch:
        cands = [p.normal, *up_c, mean_dir, *axes]
    else:
        cands = [*up_c, *axes, p.normal, mean_dir]
    scored = []
    for n in cands:
        if np.linalg.norm(n) < 1e-9:
            continue
        n = n / np.linalg.norm(n)
        if n @ mean_dir < 0:
            n = -n
        if n @ mean_dir <= 0.2 * np.linalg.norm(mean_dir):
            continue  # not a plausible normal for this patch
        span = p.mids @ n
        err, off = _best_offset(pts @ n, is_b, span.min() - 2 * vox.pitch, span.max() + 2 * vox.pitch)
        scored.append((err, len(scored), n, off))
    if not scored:
        return p.normal, p.offset
    err, _, n, off = min(scored, key=lambda t: (t[0], t[1]))
    if not np.isfinite(err):
        return p.normal, p.offset
    return n, off


def _best_offset(s: np.ndarray, is_b: np.ndarray, lo: float, hi: float) -> tuple[float, float]:
    """The threshold t in [lo, hi] minimising #(a with s > t) + #(b with s < t); (errors, t)."""
    order = np.argsort(s, kind="stable")
    s, b = s[order], is_b[order]
    b_below = np.concatenate([[0], np.cumsum(b)])  # b's at or below each cut position
    a_above = np.concatenate([[0], np.cumsum(~b)])[-1] - np.concatenate([[0], np.cumsum(~b)])
    err = (b_below + a_above).astype(np.float64)
    # the threshold of cut position i lies midway between sorted values i-1 and i
    ext = np.concatenate([[min(lo, s[0] if len(s) else lo) - 1.0], s, [max(hi, s[-1] if len(s) else hi) + 1.0]])
    t = 0.5 * (ext[:-1] + ext[1:])
    t = np.clip(t, lo, hi)
    i = int(np.argmin(err))
    return float(err[i]), float(t[i])


def _share_planes(patches: list[Patch], pitch: float, angle_deg: float, dist_voxels: float) -> list[Patch]:
    """Give one plane to patches of one part that lie on (nearly) one plane.

    Patches (a, b) and (a, c) sharing label a with agreeing planes (normals oriented away from a)
    form one flat face of part a; fitting them separately would leave small steps where b meets c.
    """
    n = len(patches)
    parent = list(range(n))

    def find(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    cos_max = np.cos(np.radians(angle_deg))
    for i in range(n):
        for j in range(i + 1, n):
            pi, pj = patches[i], patches[j]
            shared = {pi.a, pi.b} & {pj.a, pj.b}
            if len(shared) != 1:
                continue
            x = shared.pop()
            ni = pi.normal if pi.a == x else -pi.normal
            nj = pj.normal if pj.a == x else -pj.normal
            if ni @ nj < cos_max:
                continue
            if abs(ni @ (pj.point - pi.point)) > dist_voxels * pitch or abs(nj @ (pi.point - pj.point)) > dist_voxels * pitch:
                continue
            parent[find(j)] = find(i)
    roots = [find(i) for i in range(n)]
    # Validate each group: the common plane must pass within 3/4 voxel of every member's centroid
    # and agree with its normal; otherwise (e.g. the two opposite faces of a thin part chained
    # through a third patch) the members keep their own planes.
    for r in set(roots):
        members = [j for j in range(n) if roots[j] == r]
        if len(members) == 1:
            continue
        ref = patches[members[0]]
        mids = np.concatenate([patches[j].mids for j in members])
        dirs = np.concatenate([patches[j].dirs if patches[j].normal @ ref.normal >= 0 else -patches[j].dirs
                               for j in members])
        fit = _fit_patch(ref.a, ref.b, mids, dirs, ref.va, ref.vb, pitch)
        ok = all(abs(fit.normal @ patches[j].point - fit.offset) <= 0.75 * pitch
                 and abs(fit.normal @ patches[j].normal) >= cos_max for j in members)
        if not ok:
            for j in members:
                roots[j] = j
    out = []
    for i, p in enumerate(patches):
        members = [j for j in range(n) if roots[j] == roots[i]]
        if len(members) == 1:
            out.append(replace(p, plane_id=roots[i]))
            continue
        # refit on all members' midpoints, with every face direction oriented like patch p
        mids, dirs = [], []
        for j in members:
            q = patches[j]
            mids.append(q.mids)
            dirs.append(q.dirs if q.normal @ p.normal >= 0 else -q.dirs)
        fit = _fit_patch(p.a, p.b, np.concatenate(mids), np.concatenate(dirs), p.va, p.vb, pitch)
        own_dev = float(np.abs((p.mids - fit.point) @ fit.normal).max())
        out.append(replace(p, normal=fit.normal, offset=fit.offset, max_dev_mm=own_dev, plane_id=roots[i]))
    return out


def _patch_components(mids: np.ndarray, pitch: float):
    if len(mids) == 1:
        return 1, np.zeros(1, dtype=np.int64)
    pairs = cKDTree(mids).query_pairs(r=1.01 * pitch, output_type="ndarray")
    n = len(mids)
    g = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n)) if len(pairs) else coo_matrix((n, n))
    return connected_components(g, directed=False)


def _fit_patch(a, b, mids, dirs, ia, ib, pitch) -> Patch:
    centre = mids.mean(axis=0)
    mean_dir = dirs.mean(axis=0)
    normal = None
    if len(mids) >= 3:
        _, s, vt = np.linalg.svd(mids - centre, full_matrices=False)
        # A patch that is one row of faces (second singular value tiny) has no defined plane.
        if len(s) == 3 and s[1] > 0.5 * pitch * np.sqrt(len(mids)):
            normal = vt[2]
    if normal is None or np.linalg.norm(mean_dir) < 1e-9:
        normal = mean_dir if np.linalg.norm(mean_dir) > 1e-9 else np.array([0.0, 0.0, 1.0])
    normal = normal / np.linalg.norm(normal)
    if normal @ mean_dir < 0:
        normal = -normal
    dev = np.abs((mids - centre) @ normal)
    return Patch(a, b, normal, float(normal @ centre), centre, len(mids), float(dev.max()), ia, ib, mids, dirs)
