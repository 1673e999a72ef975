"""Cuts scored by the cost model itself: a greedy tree of exact planes, on models of moderate size (issue 14).

The engine's planar cuts (:mod:`slicerplug.decompose.planarcut`) and BSP covers are found on the voxels:
~10 k samples, a pitch of about 1 mm on a small model. Features finer than that (an engraved letter 1 mm
deep, the rim of a 2 mm plate, a lip leaning out 0.3 mm above the bed) are invisible there, so the cut that
removes their support is never offered: on the 20 mm xyz cube every voxel cut ties at zero while the cost
model (0.25 mm pixels) tells a 100 % saving from none.

For a model of moderate size (the whole's cost-model raster under :data:`MAX_VOXELS`, at most
:data:`MAX_TRIANGLES` triangles; above :data:`SEARCH_VOXELS` the search costs sides on a coarser raster,
the ranking then costs the exported parts exactly) this module does what a person with a slicer would,
greedily (a best-first BSP as in Chopper, Luo et al. 2012, scored by the cost model instead of a proxy).
Not in the paper.

- A *leaf* is a solid (exact, input frame) with its samples, the up it prints best along and its support.
- The best *split* of a leaf: every plane normal to an axis (and to the seed's cut, below) at
  :data:`FRACTIONS` of the leaf's extent, cut exactly; each side costed standing on its cut face, upside
  down and along the leaf's own up (:func:`~slicerplug.result.ranking.cheapest_up`); the plane whose two
  sides need the least support (then time) wins. Computed once per leaf.
- Each step applies the split that removes the most support, until :data:`MAX_PARTS` leaves (holding at
  most :data:`MAX_BODIES_PER_PART` times as many solid bodies), or no split removes :data:`MIN_GAIN_SHARE`
  of the first cut's support (and 0.5 mm³), or :data:`MAX_SPLITS_TRIED` leaves were searched.
- Two seeds. **The whole model**: its first split is always taken (the best single cut, ``planar_cut``),
  the next is the best pair (``cut_pair``), then ``cut_tree`` (three planes or more). **The engine's best
  planar cut**, whose plane can lie along any base direction (its normal joins the split normals): its
  sides are split further, each state from two planes on an alternative.

Every state becomes a solution on the engine's samples (:func:`~slicerplug.decompose.solutions.plane_solution`:
each side's solid pieces are parts; the interface between two sides lies on the plane of
their nearest common split). Axis planes are placed halfway between sample layers, where the export's
label boundary puts them, and cut where the export snaps them (onto a flat face within a voxel), so what is
costed here is what gets printed; the ranking then costs the exported parts again and weighs them against
everything else.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

FRACTIONS = (0.1, 0.23, 0.37, 0.5, 0.63, 0.77, 0.9)  # plane heights, as a share of the extent cut
MAX_VOXELS = 8e6  # cost-model raster voxels of the whole up to which the tree is searched
SEARCH_VOXELS = 2.5e6  # above this the search costs sides on a coarser raster (the ranking's stays exact)
MAX_TRIANGLES = 40_000  # and up to this many input triangles (each cut and raster scans them all)
MIN_SHARE = 0.02  # a side under this share of the volume is no part
MAX_PARTS = 6  # leaves of a tree ("a few parts"; their solid pieces may be more, up to --max-parts)
MIN_GAIN_SHARE = 0.01  # a split must remove this share of the first cut's support (and MIN_GAIN_MM3)
MIN_GAIN_MM3 = 0.5
MAX_BODIES_PER_PART = 2  # a tree of k leaves may hold up to 2k solid bodies (a cut through legs: several)
MAX_SPLITS_TRIED = 10  # leaves whose best split is searched, per seed (up to 126 support costings each)
MIN_SAMPLES = 4  # a side with fewer engine samples cannot be labelled


@dataclass
class _Leaf:
    """A solid of a tree: ``mask`` (n,) bool its samples, ``path`` the (plane id, side) splits that cut it
    out, root first; ``split`` the cached best split (False: none).

    Its support is the least over its candidate ``ups`` (:func:`costmodel.support_volume`, to 0.1 mm³);
    the up among those tied on it that prints fastest is chosen (a full :func:`costmodel.estimate` each)
    only when :meth:`resolve` is called: when the leaf is split, printed, or compared on time."""

    solid: object  # manifold3d.Manifold, input frame
    mask: np.ndarray
    support_mm3: float
    ups: list  # (3,) arrays tied on the least support, in preference order
    mesh: object = field(default=None, repr=False)  # trimesh of ``solid``
    path: tuple = ()
    bodies: int = 1  # solid bodies (parts to print)
    split: object = field(default=None, repr=False)
    _time_s: float | None = field(default=None, repr=False)

    def resolve(self, prof) -> None:
        if self._time_s is not None:
            return
        if self.mesh is None:  # the root: never printed as a leaf of a state
            self._time_s = np.inf
            return
        from .ranking import cheapest_up

        cost, i = cheapest_up(self.mesh, prof, self.ups)  # the ups are tied on the search's support
        self.ups = [self.ups[i]]
        self._time_s = float(cost.time_s)

    def up(self, prof) -> np.ndarray | None:
        self.resolve(prof)
        return self.ups[0] if self.ups else None

    def time_s(self, prof) -> float:
        self.resolve(prof)
        return self._time_s


@dataclass(frozen=True)
class _Split:
    plane: int
    sides: tuple  # (below, above) _Leaf

    @property
    def support_mm3(self) -> float:
        return sum(s.support_mm3 for s in self.sides)

    def key(self, prof) -> tuple:
        return round(self.support_mm3, 1), sum(s.time_s(prof) for s in self.sides)


def costed_cuts(decomp, mesh, profile=None, *, seed=None, max_parts: int = 8, progress=None) -> list:
    """The states of the cost model's cut trees as solutions on ``decomp``'s samples (2 parts or more, see
    the module docstring); none for a 2D run, a model over :data:`MAX_VOXELS` or a mesh of more than
    :data:`MAX_TRIANGLES` triangles.

    decomp : the engine's :class:`~slicerplug.decompose.sampling.Decomposition` (3D); mesh : the input mesh
    (input frame); profile : a PrinterProfile, a shipped name or a path (None: the default)
    seed : a ``planar_cut`` :class:`~slicerplug.decompose.solutions.Solution` of the engine whose sides are
        split further (None: the whole model only)
    max_parts : the most parts a solution may have (2..64; the pipeline's ``--max-parts``); a tree grows to
        ``min(MAX_PARTS, max_parts)`` leaves, whose sides may hold more solid pieces (table legs)
    progress : a Reporter, told the stage when the search runs
    """
    from costmodel.profiles import load_profile

    from .ranking import whole_voxels

    if not 2 <= int(max_parts) <= 64:
        raise ValueError(f"max_parts must be in 2..64, got {max_parts}")
    if decomp.grid.dim != 3:
        return []
    prof = load_profile(profile)  # a PrinterProfile passes through
    voxels = whole_voxels(mesh, prof)
    if voxels > MAX_VOXELS or len(mesh.faces) > MAX_TRIANGLES:
        return []
    if progress is not None:
        progress.stage("cuts costed by the cost model")
    return _costed_impl(decomp, mesh, prof, seed, int(max_parts), _search_pixel_mm(voxels))


def _search_pixel_mm(voxels: float) -> float | None:
    """The raster pitch (mm) the search costs sides on: the cost model's own up to :data:`SEARCH_VOXELS`
    (None), above it grown so that the whole's raster would hold about that many voxels."""
    from costmodel.mesh.cost import PIXEL_MM

    return None if voxels <= SEARCH_VOXELS else PIXEL_MM * float(np.sqrt(voxels / SEARCH_VOXELS))


def _costed_impl(decomp, mesh, prof, seed, max_parts: int, pixel_mm: float | None = None) -> list:
    from ..decompose.solutions import plane_solution
    from ..parts.cutting import to_manifold

    tree = _Tree(decomp, to_manifold(mesh), prof, mesh, pixel_mm=pixel_mm)
    axes = list(np.eye(3))
    root = _Leaf(solid=tree.solid, mask=np.ones(decomp.grid.n, dtype=bool), support_mm3=np.inf, ups=[],
                 bodies=len(tree.solid.decompose()))
    leaves = min(MAX_PARTS, max_parts)
    states = tree.grow([root], axes, max_parts=leaves)
    seeded = []
    if seed is not None and seed.planes:
        first = states[0] if states else None
        start = tree.seed_leaves(seed)
        if start is not None and (first is None or not _same_plane(tree.planes[start[0].path[0][0]],
                                                                   tree.planes[first[0].path[0][0]], tree.pitch)):
            normal = tree.planes[start[0].path[0][0]].normal
            extra = [] if np.isclose(np.abs(normal).max(), 1.0) else [normal]
            seeded = tree.grow(start, axes + extra, max_parts=leaves, min_gain_of=start)[1:]
    grid = decomp.grid
    cell_vol = grid.pitch ** 3
    kw = dict(whole_waste=decomp.whole_waste / cell_vol, cell_vol=cell_vol, grids=decomp.grids)
    out = []
    for state in states + seeded:
        sides = np.zeros(grid.n, dtype=np.int64)
        for i, leaf in enumerate(state):
            sides[leaf.mask] = i
        ups = np.stack([leaf.up(prof) for leaf in state])
        used = {p for leaf in state for p, _ in leaf.path}

        def plane_of(a, b, state=state):
            pa, pb = state[a].path, state[b].path
            at = next(i for i, (u, v) in enumerate(zip(pa, pb)) if u != v)
            return tree.planes[pa[at][0]]

        source = {1: "planar_cut", 2: "cut_pair"}.get(len(used), "cut_tree")
        sol = plane_solution(grid, sides, ups, plane_of, source=source, **kw)
        if sol.part_count <= max_parts:
            out.append(sol)
    return out


def _same_plane(a, b, pitch: float) -> bool:
    """Planes ``a``, ``b`` (``normal``, ``offset``) parallel and within a pitch of each other."""
    c = float(a.normal @ b.normal)
    return abs(c) > 0.999 and abs(a.offset - np.sign(c) * b.offset) < pitch


class _Tree:
    """The planes cut so far and the cost model's verdict on each side; the split search and the greedy growth."""

    def __init__(self, decomp, solid, prof, mesh, *, pixel_mm: float | None = None):
        from ..parts.snapping import FaceSnapper

        self.solid, self.prof, self.pixel_mm = solid, prof, pixel_mm
        self.volume = float(solid.volume())
        self.x = decomp.grid.samples
        self.pitch = float(decomp.grid.pitch)
        self.first = self.x.min(axis=0)  # sample layers: first + pitch * i
        self.snap = FaceSnapper(mesh.vertices, mesh.faces, reach_mm=self.pitch,
                                min_area_mm2=4.0 * self.pitch ** 2)  # as the export snaps
        self.planes: list = []

    def plane_id(self, normal, offset) -> int:
        from ..decompose.bsp import Plane

        self.planes.append(Plane(normal=np.asarray(normal, dtype=float), offset=float(offset)))
        return len(self.planes) - 1

    def grow(self, leaves: list, normals: list, *, max_parts: int, min_gain_of=None) -> list:
        """States (lists of leaves) after each greedy split of ``leaves``, up to ``max_parts`` leaves holding
        at most :data:`MAX_BODIES_PER_PART` x ``max_parts`` solid bodies (a plane through a coil or a knot
        leaves many on a side; each is one more thing to glue); the first split of a lone root is taken
        whatever it gains. min_gain_of : leaves whose support sets the gain threshold (None: the first
        state's)."""
        states = [list(leaves)]
        tried = 0
        floor = None if min_gain_of is None else self._min_gain(min_gain_of)
        while len(states[-1]) < max_parts:
            cur = states[-1]
            room = MAX_BODIES_PER_PART * max_parts - sum(leaf.bodies for leaf in cur)  # bodies a split may add

            def fits(leaf):
                return leaf.split and sum(s.bodies for s in leaf.split.sides) - leaf.bodies <= room

            best = max((leaf.support_mm3 - leaf.split.support_mm3 for leaf in cur if fits(leaf)), default=-np.inf)
            # a split gains at most its leaf's support: leaves are searched, most support first, only while
            # one could still beat the best gain known and the floor
            for leaf in sorted((leaf for leaf in cur if leaf.split is None), key=lambda leaf: -leaf.support_mm3):
                if leaf.support_mm3 <= max(0.05, floor or 0.0, best) or tried >= MAX_SPLITS_TRIED or room < 1:
                    break
                leaf.split = self.best_split(leaf, normals, max_bodies=leaf.bodies + room) or False
                tried += 1
                if fits(leaf):
                    best = max(best, leaf.support_mm3 - leaf.split.support_mm3)
            gains = [(leaf.support_mm3 - leaf.split.support_mm3, -i) for i, leaf in enumerate(cur) if fits(leaf)]
            if not gains:
                break
            gain, neg_i = max(gains)
            if floor is not None and gain < floor:
                break
            i = -neg_i
            states.append(cur[:i] + list(cur[i].split.sides) + cur[i + 1:])
            if floor is None:
                floor = self._min_gain(states[-1])
        return states[1:] if min_gain_of is None else states

    @staticmethod
    def _min_gain(leaves) -> float:
        return max(MIN_GAIN_MM3, MIN_GAIN_SHARE * sum(leaf.support_mm3 for leaf in leaves))

    def best_split(self, leaf: _Leaf, normals: list, *, max_bodies: int = 64) -> _Split | None:
        """The plane among ``normals`` x :data:`FRACTIONS` of ``leaf``'s extent whose sides need the least
        support (to 0.1 mm³; then the least time); None when no plane leaves two sides of
        :data:`MIN_SHARE` of the volume with at most ``max_bodies`` solid bodies between them."""
        from ..geometry.manifold import arrays

        verts, _ = arrays(leaf.solid)
        h_x = self.x @ np.array(normals).T  # (n, q)
        parent_up = leaf.up(self.prof)
        j = len(self.planes)  # the id the chosen plane gets
        found = []  # (rounded support, _Split, normal, offset)
        for q, n in enumerate(normals):
            h = verts @ n
            lo, hi = float(h.min()), float(h.max())
            for off in self._offsets(n, lo, hi):
                cut = self._cut(leaf.solid, leaf.mask, n, off, h_x[:, q])
                if cut is None:
                    continue
                (below, above), masks = cut
                bodies = (len(below.decompose()), len(above.decompose()))
                if sum(bodies) > max_bodies:
                    continue
                least = min((f[0] for f in found), default=np.inf)
                sides = []
                for k, (solid, m, face_down) in enumerate(((below, masks[0], -n), (above, masks[1], n))):
                    ups = [face_down, -face_down]  # on its cut face, upside down, as its leaf printed
                    if parent_up is not None and abs(float(parent_up @ face_down)) < 0.999:
                        ups.append(parent_up)
                    sides.append(self._side(solid, m, ups, leaf.path + ((j, k),), bodies=bodies[k]))
                    if round(sides[0].support_mm3, 1) > least:
                        break  # one side alone needs more support than the best pair: no better
                if len(sides) == 2:
                    split = _Split(plane=j, sides=tuple(sides))
                    found.append((round(split.support_mm3, 1), split, n, off))
        if not found:
            return None
        least = min(f[0] for f in found)
        _, split, n, off = min((f for f in found if f[0] == least), key=lambda f: f[1].key(self.prof)[1])
        self.plane_id(n, off)  # == j
        return split

    def _cut(self, solid, mask, n, off: float, h):
        """``solid`` cut exactly by ``n . x = off`` where the export cuts it (snapped onto a flat face within a
        voxel), its samples ``mask`` (n,) bool split at the plane itself (``h`` (n,): the samples' ``n . x``):
        ``((below, above), (mask below, mask above))``, or None when a side holds under :data:`MIN_SHARE`
        of the volume or :data:`MIN_SAMPLES` samples."""
        above, below = solid.split_by_plane(tuple(float(v) for v in n), float(self.snap.offset(n, off)))
        if min(above.volume(), below.volume()) < MIN_SHARE * self.volume:
            return None
        up_side = h > off
        masks = (mask & ~up_side, mask & up_side)
        if min(int(m.sum()) for m in masks) < MIN_SAMPLES:
            return None
        return (below, above), masks

    def _offsets(self, n, lo: float, hi: float) -> list[float]:
        """Plane offsets at FRACTIONS of [lo, hi]; along an axis moved halfway between sample layers."""
        offs = [lo + f * (hi - lo) for f in FRACTIONS]
        a = int(np.argmax(np.abs(n)))
        if np.isclose(abs(n[a]), 1.0):
            s = float(np.sign(n[a]))
            first = s * self.first[a]  # layers of n . x lie at s * (first + pitch * i)
            offs = [first + self.pitch * (np.round((o - first) / self.pitch - 0.5) + 0.5) for o in offs]
        return sorted({float(o) for o in offs})

    def _side(self, solid, mask, ups, path, *, bodies: int = 1) -> _Leaf:
        """A side costed along each of ``ups`` by its support alone (the fastest of the tied ups is chosen
        when needed, :meth:`_Leaf.resolve`)."""
        import costmodel

        from ..parts.cutting import to_trimesh

        mesh = to_trimesh(solid)
        sup = [costmodel.support_volume(mesh, self.prof, up=u, pixel_mm=self.pixel_mm) for u in ups]
        least = min(round(v, 1) for v in sup)
        tied = [i for i, v in enumerate(sup) if round(v, 1) == least]
        return _Leaf(solid=solid, mask=mask, support_mm3=float(sup[tied[0]]),
                     ups=[np.asarray(ups[i], dtype=float) for i in tied], mesh=mesh, path=path, bodies=bodies)

    def seed_leaves(self, seed) -> list | None:
        """The two sides of the engine's planar cut ``seed`` (one plane: its first interface), each costed
        along its parts' up and upside down; None when the plane leaves no two sides."""
        itf = seed.planes[0]
        n = np.asarray(itf.normal, dtype=float)
        n = n / np.linalg.norm(n)
        off = float(itf.offset) / float(np.linalg.norm(itf.normal))
        cut = self._cut(self.solid, np.ones(len(self.x), dtype=bool), n, off, self.x @ n)
        if cut is None:
            return None
        pid = self.plane_id(n, off)
        out = []
        for k, (s, m) in enumerate(zip(*cut)):
            share = [int((p.mask & m).sum()) for p in seed.parts]
            up = np.asarray(seed.parts[int(np.argmax(share))].up, dtype=float)
            out.append(self._side(s, m, [up, -up], ((pid, k),), bodies=len(s.decompose())))
        return out
