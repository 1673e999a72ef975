"""Synthetic ground truth for the paper's 2PD test: shapes with an exact 2-part pyramidal
decomposition by one planar cut that are clearly non-pyramidal as a whole.

Every generator builds its shape in a canonical frame (y up in 2D, z up in 3D), cuts it with one
line / plane into two exactly pyramidal parts, then applies a random rotation and translation so
that the cut is not along an axis. It returns ``(geometry, GroundTruth)``: a shapely Polygon
(2D) or a watertight trimesh.Trimesh (3D, built with manifold3d), and the cut and the parts' up-
vectors in the output frame. Sizes are millimetres (about ``size_mm`` across).

2D families: mushroom (dome cap, flared stem), cross, house (eaves, chimney, door), hourglass,
letter_h (optional hole), frame (a window whose hole straddles the cut), dumbbell.
3D families: mushroom (revolved, dome cap), cross (T-beam crossing a post), dumbbell (revolved),
spool (revolved monotone profiles with a waist), house (hip roof with eaves).

Holes only appear where each part stays pyramidal: a hole centred on the cut, in parts whose
up-vector points towards the cut. ``tests/test_synthetic.py`` checks, with the independent
evaluator :func:`pyramidality`, that each part is >= 0.99 pyramidal along its up-vector and the
whole is < 0.9 along its best direction.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import shapely
import shapely.affinity
import trimesh

from slicerplug.testing.pymeval import best_pyramidality, candidate_ups, coverage_and_overlap, pyramidal_measures, pyramidality

__all__ = ["GroundTruth", "FAMILIES_2D", "FAMILIES_3D", "generate", "random_2pd", "mushroom_mesh", "cube_mesh",
           "grooved_box", "pyramidality", "pyramidal_measures", "best_pyramidality", "candidate_ups", "coverage_and_overlap",
           "random_rotation"]

_SEGMENTS = 48  # circle segments of curved outlines


@dataclass(frozen=True)
class GroundTruth:
    """The known 2-part decomposition of a synthetic shape (all in the shape's output frame).

    cut_point : (d,) a point on the cut line / plane
    cut_normal : (d,) unit normal, pointing from part 0 into part 1
    ups : (2, d) unit up-vectors of part 0 and part 1
    parts : the two parts (shapely Polygons or trimesh.Trimesh), part 0 on the -normal side
    transform : (d+1, d+1) homogeneous map from the canonical frame to the output frame
    """

    family: str
    dimension: int
    cut_point: np.ndarray
    cut_normal: np.ndarray
    ups: np.ndarray
    parts: tuple
    transform: np.ndarray
    params: dict = field(default_factory=dict)


def _rng(rng):
    return rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)


def random_rotation(rng, dim: int) -> np.ndarray:
    """(d, d) uniformly random proper rotation."""
    rng = _rng(rng)
    if dim == 2:
        a = rng.uniform(0, 2 * np.pi)
        return np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    return q


# ------------------------------------------------------------------------------ 2D canonical shapes
# each returns (polygon, cut_y or cut_x, axis, ups (2, 2) for (part below/left, part above/right))

def _half_ellipse(rx, ry, cx=0.0, cy=0.0, *, up=True):
    t = np.linspace(0, np.pi, _SEGMENTS + 1)
    s = 1 if up else -1
    sin = np.sin(t)
    sin[[0, -1]] = 0.0  # exactly on the base line, so unions with the stem are exact
    return shapely.Polygon(np.column_stack([cx + rx * np.cos(t), cy + s * ry * sin]))


def _mushroom_2d(rng):
    cap_h, stem_r, stem_l = rng.uniform(0.6, 1.0), rng.uniform(0.2, 0.4), rng.uniform(0.7, 1.3)
    foot_r = stem_r * rng.uniform(1.0, 1.8)
    stem = shapely.Polygon([(-foot_r, -stem_l), (foot_r, -stem_l), (stem_r, 0), (-stem_r, 0)])
    poly = shapely.union_all([stem, _half_ellipse(1.0, cap_h)])
    return poly, ("y", 0.0), [(0, 1), (0, 1)], dict(cap_height=cap_h, stem_radius=stem_r, stem_length=stem_l,
                                                   foot_radius=foot_r)


def _cross_2d(rng):
    a, w, b = rng.uniform(0.15, 0.3), rng.uniform(0.8, 1.3), rng.uniform(0.2, 0.4)
    below, above = rng.uniform(0.9, 1.5), rng.uniform(0.5, 1.0)
    poly = shapely.union_all([shapely.box(-a, -below, a, b + above), shapely.box(-w, 0, w, b)])
    return poly, ("y", 0.0), [(0, -1), (0, 1)], dict(half_width=a, arm=w, bar=b, below=below, above=above)


def _house_2d(rng):
    h, eave, roof_h, apex_x = rng.uniform(0.8, 1.3), rng.uniform(1.3, 1.6), rng.uniform(0.6, 1.1), rng.uniform(-0.3, 0.3)
    pieces = [shapely.box(-1, 0, 1, h), shapely.Polygon([(-eave, h), (eave, h), (apex_x, h + roof_h)])]
    if rng.random() < 0.5:  # chimney standing on the roof's base line
        cx = rng.uniform(0.3, 0.7) * (1 if apex_x < 0 else -1)
        pieces.append(shapely.box(cx - 0.12, h, cx + 0.12, h + roof_h * 0.95))
    poly = shapely.union_all(pieces)
    if rng.random() < 0.5:  # a door: a notch from the ground, fine for the body printed top-down
        dx = rng.uniform(-0.5, 0.5)
        poly = poly.difference(shapely.box(dx - 0.2, -1, dx + 0.2, 0.55 * h))
    return poly, ("y", h), [(0, -1), (0, 1)], dict(height=h, eave=eave, roof_height=roof_h, apex_x=apex_x)


def _hourglass_2d(rng):
    b1, b2, w0 = rng.uniform(0.9, 1.2), rng.uniform(0.9, 1.2), rng.uniform(0.15, 0.3)
    h1, h2, xw = rng.uniform(0.9, 1.3), rng.uniform(0.9, 1.3), rng.uniform(-0.3, 0.3)
    poly = shapely.Polygon([(-b1, -h1), (b1, -h1), (xw + w0, 0), (b2, h2), (-b2, h2), (xw - w0, 0)])
    return poly, ("y", 0.0), [(0, 1), (0, -1)], dict(bottom=b1, top=b2, waist=w0, waist_x=xw)


def _letter_h_2d(rng):
    t, height, bar = rng.uniform(0.25, 0.4), rng.uniform(1.6, 2.4), rng.uniform(0.25, 0.45)
    y0 = rng.uniform(0.3, 0.55) * height
    poly = shapely.union_all([shapely.box(-1, 0, -1 + t, height), shapely.box(1 - t, 0, 1, height),
                              shapely.box(-1 + t, y0, 1 - t, y0 + bar)])
    hole = rng.random() < 0.5
    if hole:  # centred on the cut: each half stays a height field from its outer leg
        poly = poly.difference(shapely.box(-0.3, y0 + 0.3 * bar, 0.3, y0 + 0.7 * bar))
    return poly, ("x", 0.0), [(1, 0), (-1, 0)], dict(leg=t, height=height, bar=bar, bar_y=y0, hole=hole)


def _frame_2d(rng):
    w, h = rng.uniform(0.8, 1.3), rng.uniform(0.7, 1.1)
    hx, hy = w * rng.uniform(0.5, 0.7), h * rng.uniform(0.5, 0.7)
    kind = rng.choice(["ellipse", "rectangle", "diamond"])
    if kind == "ellipse":
        t = np.linspace(0, 2 * np.pi, 2 * _SEGMENTS, endpoint=False)
        hole = shapely.Polygon(np.column_stack([hx * np.cos(t), hy * np.sin(t)]))
    elif kind == "rectangle":
        hole = shapely.box(-hx, -hy, hx, hy)
    else:
        hole = shapely.Polygon([(-hx, 0), (0, -hy), (hx, 0), (0, hy)])
    poly = shapely.box(-w, -h, w, h).difference(hole)
    return poly, ("y", 0.0), [(0, 1), (0, -1)], dict(width=w, height=h, hole=str(kind), hole_x=hx, hole_y=hy)


def _dumbbell_2d(rng):
    x0, depth, rh, tb = rng.uniform(1.3, 2.0), rng.uniform(0.4, 0.7), rng.uniform(0.7, 1.0), rng.uniform(0.15, 0.3)
    t = np.linspace(-np.pi / 2, np.pi / 2, _SEGMENTS + 1)
    cos = np.cos(t)
    cos[[0, -1]] = 0.0  # flat outer face exactly at x = -x0
    left = shapely.Polygon(np.column_stack([-x0 + depth * cos, rh * np.sin(t)]))
    right = shapely.affinity.scale(left, -1, 1, origin=(0, 0))
    poly = shapely.union_all([left, right, shapely.box(-x0, -tb, x0, tb)])
    return poly, ("x", 0.0), [(1, 0), (-1, 0)], dict(half_length=x0, head_depth=depth, head_radius=rh, bar=tb)


_BUILDERS_2D = {"mushroom": _mushroom_2d, "cross": _cross_2d, "house": _house_2d, "hourglass": _hourglass_2d,
                "letter_h": _letter_h_2d, "frame": _frame_2d, "dumbbell": _dumbbell_2d}
FAMILIES_2D = tuple(_BUILDERS_2D)


def _generate_2d(family, rng, size_mm, rotate):
    poly, (axis, c), ups, params = _BUILDERS_2D[family](rng)
    normal = np.array([0.0, 1.0]) if axis == "y" else np.array([1.0, 0.0])
    point = normal * c
    minx, miny, maxx, maxy = poly.bounds
    big = 10 * max(maxx - minx, maxy - miny)
    if axis == "y":
        halves = [shapely.box(minx - big, miny - big, maxx + big, c), shapely.box(minx - big, c, maxx + big, maxy + big)]
    else:
        halves = [shapely.box(minx - big, miny - big, c, maxy + big), shapely.box(c, miny - big, maxx + big, maxy + big)]
    parts = [_largest_polygon(poly.intersection(hp)) for hp in halves]
    scale = size_mm / max(maxx - minx, maxy - miny)
    rot = random_rotation(rng, 2) if rotate else np.eye(2)
    shift = rng.uniform(-100, 100, size=2) if rotate else np.zeros(2)
    m = np.eye(3)
    m[:2, :2] = rot * scale
    m[:2, 2] = shift
    coeffs = [m[0, 0], m[0, 1], m[1, 0], m[1, 1], m[0, 2], m[1, 2]]
    out = shapely.affinity.affine_transform(poly, coeffs)
    parts = tuple(shapely.affinity.affine_transform(p, coeffs) for p in parts)
    truth = GroundTruth(family=family, dimension=2, cut_point=m[:2, :2] @ point + shift, cut_normal=rot @ normal,
                        ups=np.asarray(ups, dtype=float) @ rot.T, parts=parts, transform=m, params=params)
    return out, truth


def _largest_polygon(geom):
    polys = [g for g in shapely.get_parts(geom) if isinstance(g, shapely.Polygon)]
    return max(polys, key=lambda p: p.area) if len(polys) == 1 else shapely.MultiPolygon(polys)


# ------------------------------------------------------------------------------ 3D canonical shapes

def _manifold():
    from ..geometry import manifold

    return manifold


def _revolve(profile, segments=_SEGMENTS):
    """Solid of revolution about z of a (k, 2) (r, z) profile polygon (r >= 0)."""
    m3 = _manifold()
    profile = np.asarray(profile, dtype=float)
    x, y = profile[:, 0], profile[:, 1]
    if np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y) < 0:  # manifold fills counter-clockwise
        profile = profile[::-1]
    solid = m3.Manifold.revolve(m3.CrossSection([profile]), segments)
    if solid.is_empty() or not m3.is_ok(solid):
        raise RuntimeError("revolving the profile failed")
    return solid


def _dome(radius, height, z0, n=12):
    """(n+1, 2) profile points of a half-ellipsoid dome from (radius, z0) up to the axis."""
    t = np.linspace(0, np.pi / 2, n + 1)
    return np.column_stack([radius * np.cos(t), z0 + height * np.sin(t)])


def _mushroom_3d(rng):
    cap_h, rim, stem_r = rng.uniform(0.5, 0.9), rng.uniform(0.0, 0.2), rng.uniform(0.2, 0.4)
    stem_l, foot_r = rng.uniform(0.8, 1.4), stem_r * rng.uniform(1.0, 1.6)
    profile = np.vstack([[(0, -stem_l), (foot_r, -stem_l), (stem_r, 0.0), (1.0, 0.0)],
                         _dome(1.0, cap_h, rim), [(0, rim + cap_h)]])
    return _revolve(_dedupe(profile)), 0.0, [(0, 0, 1), (0, 0, 1)], dict(
        cap_height=cap_h, rim=rim, stem_radius=stem_r, stem_length=stem_l, foot_radius=foot_r)


def _dedupe(profile):
    keep = np.ones(len(profile), dtype=bool)
    keep[1:] = np.linalg.norm(np.diff(profile, axis=0), axis=1) > 1e-12
    return profile[keep]


def _cross_3d(rng):
    m3 = _manifold()
    a = rng.uniform(0.15, 0.25)
    d, w, b = a * rng.uniform(2.5, 3.5), rng.uniform(0.8, 1.2), rng.uniform(0.2, 0.35)
    below, above = rng.uniform(1.0, 1.5), rng.uniform(0.6, 1.0)
    post = m3.Manifold.cube((2 * a, 2 * a, below + b + above)).translate((-a, -a, -below))
    bar = m3.Manifold.cube((2 * w, 2 * d, b)).translate((-w, -d, 0))
    return post + bar, 0.0, [(0, 0, -1), (0, 0, 1)], dict(post=a, bar_depth=d, arm=w, bar=b, below=below, above=above)


def _dumbbell_3d(rng):
    z0, depth, rh, rb = rng.uniform(1.2, 1.8), rng.uniform(0.4, 0.7), rng.uniform(0.7, 1.0), rng.uniform(0.15, 0.3)
    t = np.linspace(0, np.pi / 2, 13)
    head = np.column_stack([rh * np.cos(t), -z0 + depth * np.sin(t)])   # rim to axis, going inwards
    head = head[head[:, 0] > rb]
    z_join = -z0 + depth * np.sqrt(max(0.0, 1 - (rb / rh) ** 2))
    lower = np.vstack([[(0, -z0)], head, [(rb, z_join)]])
    upper = lower[::-1] * np.array([1, -1])
    profile = np.vstack([lower, upper])
    return _revolve(_dedupe(profile)), 0.0, [(0, 0, 1), (0, 0, -1)], dict(
        half_length=z0, head_depth=depth, head_radius=rh, bar_radius=rb)


def _spool_3d(rng):
    waist, r1, r2 = rng.uniform(0.2, 0.4), rng.uniform(0.8, 1.2), rng.uniform(0.8, 1.2)
    h1, h2 = rng.uniform(0.6, 1.2), rng.uniform(0.6, 1.2)

    def side(r_end, h):  # monotone radius from the waist (z=0) out to r_end at height h
        knots = np.sort(rng.uniform(0, 1, 2))
        radii = np.sort(rng.uniform(0, 1, 2))
        z = np.concatenate([[0.0], knots, [1.0]]) * h
        r = waist + np.concatenate([[0.0], radii, [1.0]]) * (r_end - waist)
        return np.column_stack([r, z])

    low = side(r1, h1) * np.array([1, -1])
    up = side(r2, h2)
    profile = np.vstack([[(0, -h1)], low[::-1], up[1:], [(0, h2)]])
    return _revolve(_dedupe(profile)), 0.0, [(0, 0, 1), (0, 0, -1)], dict(waist=waist, bottom=r1, top=r2,
                                                                           below=h1, above=h2)


def _house_3d(rng):
    m3 = _manifold()
    wy, h = rng.uniform(0.6, 1.0), rng.uniform(0.6, 1.0)
    ex, ey, roof_h = rng.uniform(1.35, 1.6), rng.uniform(1.35, 1.6), rng.uniform(0.6, 1.0)
    ridge = rng.uniform(0.0, 0.3)
    body = m3.Manifold.cube((2.0, 2 * wy, h)).translate((-1.0, -wy, 0))
    # a door: a notch from the ground into the front wall; the body prints top-down (up -z)
    dx, depth = rng.uniform(-0.5, 0.5), 0.4 * wy
    door = m3.Manifold.cube((0.5, depth + 1.0, 0.6 * h + 1.0)).translate((dx - 0.25, -wy - 1.0, -1.0))
    base = [(sx * ex, sy * wy * ey, h) for sx in (-1, 1) for sy in (-1, 1)]
    apex = [(-ridge, 0, h + roof_h), (ridge, 0, h + roof_h)]
    roof = m3.Manifold.hull_points(np.array(base + apex, dtype=float))
    return (body - door) + roof, h, [(0, 0, -1), (0, 0, 1)], dict(
        depth=wy, height=h, eave_x=ex, eave_y=ey, roof_height=roof_h, ridge=ridge, door_x=dx)


_BUILDERS_3D = {"mushroom": _mushroom_3d, "cross": _cross_3d, "dumbbell": _dumbbell_3d, "spool": _spool_3d,
                "house": _house_3d}
FAMILIES_3D = tuple(_BUILDERS_3D)


def _to_trimesh(m):
    verts, faces = _manifold().arrays(m)
    return trimesh.Trimesh(verts, faces, process=False)


def _generate_3d(family, rng, size_mm, rotate):
    solid, c, ups, params = _BUILDERS_3D[family](rng)
    normal = np.array([0.0, 0.0, 1.0])
    above, below = solid.split_by_plane(tuple(normal), c)
    lo, hi = np.asarray(solid.bounding_box()).reshape(2, 3)
    scale = size_mm / float(np.max(hi - lo))
    rot = random_rotation(rng, 3) if rotate else np.eye(3)
    shift = rng.uniform(-100, 100, size=3) if rotate else np.zeros(3)
    m = np.eye(4)
    m[:3, :3] = rot * scale
    m[:3, 3] = shift
    meshes = [_to_trimesh(x).apply_transform(m) for x in (solid, below, above)]
    truth = GroundTruth(family=family, dimension=3, cut_point=m[:3, :3] @ (normal * c) + shift,
                        cut_normal=rot @ normal, ups=np.asarray(ups, dtype=float) @ rot.T,
                        parts=(meshes[1], meshes[2]), transform=m, params=params)
    return meshes[0], truth


# ------------------------------------------------------------------------------ public API

def generate(family: str, rng=None, *, dimension: int = 2, size_mm: float = 40.0, rotate: bool = True):
    """One synthetic 2PD shape of ``family`` in ``dimension`` (2 or 3).

    Parameters
    ----------
    family : str
        One of :data:`FAMILIES_2D` / :data:`FAMILIES_3D`.
    rng : numpy.random.Generator or int seed
    size_mm : float
        Largest extent of the shape.
    rotate : bool
        Apply a random rotation and translation (False: canonical frame, cut along an axis).

    Returns
    -------
    geometry : shapely.Polygon (2D) or trimesh.Trimesh (3D)
    truth : GroundTruth
    """
    builders = {2: _BUILDERS_2D, 3: _BUILDERS_3D}.get(dimension)
    if builders is None:
        raise ValueError(f"dimension must be 2 or 3, got {dimension}")
    if family not in builders:
        raise ValueError(f"unknown {dimension}D family {family!r}; choose from {', '.join(builders)}")
    if not size_mm > 0:
        raise ValueError(f"size_mm must be positive, got {size_mm}")
    rng = _rng(rng)
    if dimension == 2:
        return _generate_2d(family, rng, float(size_mm), rotate)
    return _generate_3d(family, rng, float(size_mm), rotate)


def random_2pd(rng=None, *, dimension: int = 2, size_mm: float = 40.0):
    """A shape of a family drawn uniformly at random; see :func:`generate`."""
    rng = _rng(rng)
    families = FAMILIES_2D if dimension == 2 else FAMILIES_3D
    return generate(families[int(rng.integers(len(families)))], rng, dimension=dimension, size_mm=size_mm)


def mushroom_mesh(*, stem_radius_mm: float = 6.0, stem_height_mm: float = 18.0, cap_radius_mm: float = 20.0,
                  cap_height_mm: float = 12.0, cap_rim_mm: float = 3.0, cap: str = "dome",
                  segments: int = 64) -> trimesh.Trimesh:
    """A watertight mushroom standing on z = 0: a cylinder stem, then a wider cap whose flat
    underside is at ``z = stem_height_mm`` (``cap="dome"``: a rim of ``cap_rim_mm`` then a
    half-ellipsoid dome; ``cap="cylinder"``: a disc ``cap_height_mm`` thick). Cutting at the cap's
    underside gives two parts that print without support (stem up +z, cap up +z)."""
    if not 0 < stem_radius_mm < cap_radius_mm:
        raise ValueError("need 0 < stem_radius_mm < cap_radius_mm")
    if min(stem_height_mm, cap_height_mm) <= 0 or cap_rim_mm < 0 or segments < 8:
        raise ValueError("heights must be positive, the rim non-negative and segments >= 8")
    z = stem_height_mm
    if cap == "dome":
        top = np.vstack([[(cap_radius_mm, z)], _dome(cap_radius_mm, cap_height_mm, z + cap_rim_mm, n=16),
                         [(0, z + cap_rim_mm + cap_height_mm)]])
    elif cap == "cylinder":
        top = np.array([(cap_radius_mm, z), (cap_radius_mm, z + cap_height_mm), (0, z + cap_height_mm)])
    else:
        raise ValueError(f"cap must be 'dome' or 'cylinder', got {cap!r}")
    profile = np.vstack([[(0, 0), (stem_radius_mm, 0), (stem_radius_mm, z)], top])
    return _to_trimesh(_revolve(_dedupe(profile), segments))


def cube_mesh(size_mm: float = 20.0, *, center=None) -> trimesh.Trimesh:
    """A watertight axis-aligned cube of edge ``size_mm``; its minimum corner at the origin, or
    centred on ``center`` (3,) if given."""
    if not size_mm > 0:
        raise ValueError(f"size_mm must be positive, got {size_mm}")
    mesh = trimesh.creation.box(extents=(size_mm, size_mm, size_mm))
    offset = np.asarray(center, dtype=float) if center is not None else np.full(3, size_mm / 2)
    return mesh.apply_translation(offset)


def grooved_box(size_mm: float, grooves, *, width_mm: float = 0.6, depth_mm: float = 1.0) -> trimesh.Trimesh:
    """A cube of edge ``size_mm`` (base on z = 0, centred in x and y) with grooves ``width_mm`` wide and
    ``depth_mm`` deep, each all round it: ``grooves`` ((axis, at), ...), the groove about ``axis`` (0, 1, 2)
    centred on that coordinate at ``at`` mm. A horizontal groove's ceiling needs support; a vertical one
    does not."""
    if not size_mm > 2 * depth_mm:
        raise ValueError(f"size_mm must exceed twice the groove depth, got {size_mm}")
    box = trimesh.creation.box(extents=[size_mm, size_mm, size_mm])
    box.apply_translation([0.0, 0.0, size_mm / 2])
    rings = []
    for axis, at in grooves:
        outer, inner = np.full(3, size_mm + 2 * depth_mm), np.full(3, size_mm - 2 * depth_mm)
        outer[axis] = inner[axis] = width_mm
        ring = trimesh.boolean.difference([trimesh.creation.box(extents=outer), trimesh.creation.box(extents=inner)],
                                          engine="manifold")
        shift = np.array([0.0, 0.0, size_mm / 2])
        shift[axis] = at
        ring.apply_translation(shift)
        rings.append(ring)
    return trimesh.boolean.difference([box, *rings], engine="manifold")
