"""Pictures of a decomposition (PNG bytes): the one renderer behind ``decomposition.png`` and the
HTML report's pictures and thumbnails.

- :func:`decomposition_picture` (3D): panel 1, the parts in the input frame, shaded in their
  colours and pulled apart along their offsets from the model's centroid so the cuts show, from the
  3/4 view in which the parts hide each other least; panel 2, the parts as they lie on the plate
  (``to_print_frame`` applied, base down), side by side on a drawn bed, numbered as the part files.
- :func:`part_thumbnail` (3D): one part in its print frame on its bed square.
- :func:`polygon_picture` (2D, :mod:`.picture2d`, drawn with Pillow): coloured part polygons, each base as
  a thick line with the up-vector.

Drawing: orthographic projection, back faces culled (closed meshes), Lambert shading from a key
light above the viewer's left and a fill light from the front right (tops brightest, the two sides
apart, no face the viewer sees below 48 % of its colour), painter's algorithm (far faces first) into
one matplotlib ``PolyCollection`` per panel on a plain Agg canvas (no pyplot, no global state).
Meshes above ``max_faces`` are decimated by vertex clustering that keeps the two sides of thin walls.
"""
from __future__ import annotations

import io
import textwrap
from dataclasses import dataclass

import numpy as np

from .meshprep import cluster_decimate, is_closed, voxel_surface
from .palette import PALETTE, part_color
from .picture2d import polygon_picture  # noqa: F401  (re-exported: the one place pictures come from)

MAX_FACES = 20000  # faces drawn per picture (all parts, before culling); more are decimated
BED_RGB = (0.86, 0.87, 0.88)
GRID_RGB = (0.74, 0.75, 0.77)


@dataclass(frozen=True)
class PicturePart:
    """One part to draw.

    vertices : (v, 3) float, input frame; faces : (f, 3) int; color : a matplotlib colour;
    to_print_frame : (4, 4) float, maps input coordinates to the part's print frame (base on z = 0);
    label : written under the part on the plate (``parts_from_*``: the part's number, as in ``part_NN``).
    """

    vertices: np.ndarray
    faces: np.ndarray
    color: str
    to_print_frame: np.ndarray
    label: str = ""


def parts_from_print_frame(meshes: list, frames: list, *, colors: list | None = None) -> list[PicturePart]:
    """Parts as exported (print frame) -> :class:`PicturePart` in the input frame.

    meshes : [(vertices (v, 3), faces (f, 3)) or None] in each part's print frame (the part files;
    None or no faces: a part without a file, skipped); frames : [(4, 4)] each part's ``to_print_frame``;
    colors : one per part (default :data:`PALETTE` by the part's index, also past skipped parts).
    """
    if len(meshes) != len(frames):
        raise ValueError(f"{len(meshes)} meshes but {len(frames)} frames")
    out = []
    for i, (mesh, t) in enumerate(zip(meshes, frames)):
        if mesh is None or len(mesh[1]) == 0:
            continue
        v, f = mesh
        t = np.asarray(t if t is not None else np.zeros(0), dtype=np.float64)
        if t.shape != (4, 4):
            raise ValueError(f"to_print_frame of part {i} must be (4, 4), got {t.shape}")
        inv = np.linalg.inv(t)
        v = np.asarray(v, dtype=np.float64)
        out.append(PicturePart(v @ inv[:3, :3].T + inv[:3, 3], np.asarray(f, dtype=np.int64),
                               colors[i] if colors else part_color(i), t, str(i + 1)))
    return out


def parts_from_labels(labels: np.ndarray, origin: np.ndarray, pitch: float, ups: np.ndarray, *,
                      colors: list | None = None) -> list[PicturePart]:
    """Blocky parts from a label grid, for results without part files (``--no-export``).

    labels : (nx, ny, nz) int, -1 outside, else the part index; origin : (3,) centre of voxel (0, 0, 0);
    pitch : voxel size; ups : (k, 3) each part's up-vector (input frame). Each part is the boundary of
    its voxels (outward quads), its print frame the rotation of ``up`` to +z, lowest point on z = 0.
    """
    from ..parts.placement import rotation_to_z

    labels = np.asarray(labels)
    if labels.ndim != 3:
        raise ValueError(f"labels must be (nx, ny, nz), got shape {labels.shape}")
    ups = np.asarray(ups, dtype=np.float64).reshape(-1, 3)
    origin = np.asarray(origin, dtype=np.float64)
    out = []
    for i, up in enumerate(ups):
        v, f = voxel_surface(labels == i)
        if len(f) == 0:
            continue
        v = origin + pitch * (v - 0.5)
        r = rotation_to_z(up)
        t = np.eye(4)
        t[:3, :3] = r
        t[2, 3] = -float((v @ r.T)[:, 2].min())
        out.append(PicturePart(v, f, colors[i] if colors else part_color(i), t, str(i + 1)))
    return out


def shade(normals: np.ndarray, color_rgb: np.ndarray, *, light: np.ndarray | None = None,
          fill: np.ndarray | None = None) -> np.ndarray:
    """Lambert shading with a key light and a weaker fill light, never below 48 % of the colour.

    normals : (f, 3) unit; color_rgb : (3,) or (f, 3) in 0..1; light, fill : (3,) directions
    towards the lights (default: key from above on the left, fill from the front right) -> (f, 4) RGBA.
    """
    n = np.asarray(normals, dtype=np.float64)
    key = np.array([-0.4, -0.3, 1.0]) if light is None else np.asarray(light, dtype=np.float64)
    fill = np.array([0.6, -1.0, 0.3]) if fill is None else np.asarray(fill, dtype=np.float64)
    key, fill = key / np.linalg.norm(key), fill / np.linalg.norm(fill)
    k = 0.48 + 0.45 * np.clip(n @ key, 0.0, 1.0) + 0.2 * np.clip(n @ fill, 0.0, 1.0)
    k = np.minimum(k, 1.0)[:, None]  # never past the colour itself
    rgb = np.clip(np.broadcast_to(np.asarray(color_rgb, dtype=np.float64), (len(n), 3)) * k, 0.0, 1.0)
    return np.hstack([rgb, np.ones((len(rgb), 1))])


def view_basis(elev_deg: float, azim_deg: float) -> np.ndarray:
    """(3, 3) rows: screen right, screen up, towards the camera, for a camera at elevation
    ``elev_deg`` above the xy-plane and azimuth ``azim_deg`` about +z (matplotlib's convention)."""
    el, az = np.radians(elev_deg), np.radians(azim_deg)
    toward = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    right = np.array([-np.sin(az), np.cos(az), 0.0])
    up = np.cross(toward, right)
    return np.vstack([right, up, toward])


@dataclass(frozen=True)
class _Solid:
    """A mesh ready to draw: tri (f, 3, 3), unit outward normals (f, 3), rgb (3,), cull (closed)."""

    tri: np.ndarray
    normals: np.ndarray
    rgb: np.ndarray
    cull: bool

    def moved(self, offset: np.ndarray) -> "_Solid":
        return _Solid(self.tri + offset, self.normals, self.rgb, self.cull)

    def transformed(self, t: np.ndarray) -> "_Solid":
        return _Solid(self.tri @ t[:3, :3].T + t[:3, 3], self.normals @ t[:3, :3].T, self.rgb, self.cull)


def _solid(vertices: np.ndarray, faces: np.ndarray, color, max_faces: int) -> _Solid:
    import matplotlib.colors as mcolors

    closed = is_closed(np.asarray(faces, dtype=np.int64))  # of the mesh as given: clustering keeps the winding
    v, f = cluster_decimate(vertices, faces, max_faces=max_faces)
    tri = v[f]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    signed_volume = float(np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum()) / 6.0
    if signed_volume < 0:  # wound inward: turn the normals out
        n = -n
    norm = np.linalg.norm(n, axis=1, keepdims=True)
    n = np.divide(n, norm, out=np.zeros_like(n), where=norm > 0)
    return _Solid(tri, n, np.array(mcolors.to_rgb(color)), closed and signed_volume != 0.0)


def _check_mesh(vertices, faces, what: str) -> tuple[np.ndarray, np.ndarray]:
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    if v.ndim != 2 or v.shape[1] != 3 or len(v) == 0:
        raise ValueError(f"{what}: vertices must be a non-empty (n, 3) array, got shape {v.shape}")
    if f.ndim != 2 or f.shape[1] != 3 or len(f) == 0:
        raise ValueError(f"{what}: faces must be a non-empty (f, 3) array, got shape {f.shape}")
    if f.min() < 0 or f.max() >= len(v):
        raise ValueError(f"{what}: faces index vertices that do not exist")
    if not np.all(np.isfinite(v)):
        raise ValueError(f"{what}: vertices are not all finite")
    return v, f


# ------------------------------------------------------------------------------------------ scene

def _project(solids: list[_Solid], basis: np.ndarray):
    """Front faces of ``solids`` seen through ``basis`` (3, 3), far first:
    polys (f, 3, 2), rgba (f, 4)."""
    right, _, toward = basis  # key from above, on the viewer's left; fill from the front right:
    light = -0.4 * right + 0.3 * toward + np.array([0.0, 0.0, 1.0])  # tops bright, two sides apart
    fill = toward + 0.6 * right
    polys, rgba, depth = [], [], []
    for s in solids:
        facing = s.normals @ basis[2]
        keep = facing > 0 if s.cull else np.ones(len(facing), dtype=bool)
        n = s.normals[keep] * np.where(facing[keep] < 0, -1.0, 1.0)[:, None]  # two-sided if open
        p = s.tri[keep] @ basis.T
        polys.append(p[:, :, :2])
        depth.append(p[:, :, 2].mean(axis=1))
        rgba.append(shade(n, s.rgb, light=light, fill=fill))
    if not polys:
        return np.zeros((0, 3, 2)), np.zeros((0, 4))
    polys, rgba, depth = np.concatenate(polys), np.concatenate(rgba), np.concatenate(depth)
    order = np.argsort(depth, kind="stable")
    return polys[order], rgba[order]


def _visible_share(solids: list[_Solid], basis: np.ndarray, *, grid: int = 48, samples: int = 3000) -> np.ndarray:
    """(k,) for each solid, the share of its own silhouette cells (``grid`` x ``grid`` over the view)
    where it is the nearest surface: 1 = nothing hides it, 0 = hidden."""
    rng = np.random.default_rng(0)
    pts, ids = [], []
    for i, s in enumerate(solids):
        area = 0.5 * np.linalg.norm(np.cross(s.tri[:, 1] - s.tri[:, 0], s.tri[:, 2] - s.tri[:, 0]), axis=1)
        front = (s.normals @ basis[2] > 0) if s.cull else np.ones(len(area), dtype=bool)
        w = area * front
        if w.sum() <= 0:
            continue
        m = max(samples // len(solids), 200)
        fi = rng.choice(len(w), size=m, p=w / w.sum())
        r = rng.random((m, 2))
        flip = r.sum(axis=1) > 1
        r[flip] = 1 - r[flip]
        t = s.tri[fi]
        pts.append(t[:, 0] + r[:, :1] * (t[:, 1] - t[:, 0]) + r[:, 1:] * (t[:, 2] - t[:, 0]))
        ids.append(np.full(m, i))
    share = np.zeros(len(solids))
    if not pts:
        return share
    p = np.concatenate(pts) @ basis.T
    ids = np.concatenate(ids)
    lo, hi = p[:, :2].min(axis=0), p[:, :2].max(axis=0)
    cell = np.floor((p[:, :2] - lo) / ((hi - lo).max() / grid + 1e-12)).astype(np.int64)
    key = cell[:, 0] * (grid + 1) + cell[:, 1]
    order = np.lexsort((-p[:, 2], key))  # per cell, nearest first
    first = order[np.unique(key[order], return_index=True)[1]]
    for i in range(len(solids)):
        own = len(np.unique(key[ids == i]))
        share[i] = np.count_nonzero(ids[first] == i) / own if own else 0.0
    return share


def _best_view(solids: list[_Solid], azimuths, elevations) -> tuple[float, float]:
    """The (elev, azim) in which the least visible solid shows most: every azimuth at the first
    elevation, then the other elevations at the two best azimuths. An earlier candidate wins
    unless a later one is better by more than 0.02 (of the visible share)."""
    if len(solids) < 2:
        return elevations[0], azimuths[0]

    def pick(views):
        scores = {}
        best = views[0]
        for v in views:
            share = _visible_share(solids, view_basis(*v))
            scores[v] = float(share.min()) + 0.25 * float(share.mean())
            if scores[v] > scores[best] + 0.02:
                best = v
        return best, scores

    best, scores = pick([(elevations[0], a) for a in azimuths])
    runner_up = [v for v in sorted(scores, key=scores.get, reverse=True) if v != best][:1]
    return pick([best] + [(e, a) for _, a in [best, *runner_up] for e in elevations[1:]])[0]


def _draw(ax, polys: np.ndarray, rgba: np.ndarray, *, zorder: float = 2.0) -> None:
    from matplotlib.collections import PolyCollection

    # edges in the face colour close the hairline seams antialiasing leaves between triangles
    ax.add_collection(PolyCollection(polys, facecolors=rgba, edgecolors=rgba, linewidths=0.8,
                                     antialiased=True, zorder=zorder), autolim=False)


def _frame_axes(ax, points: np.ndarray, *, margin: float = 0.04) -> None:
    """Limits around ``points`` (n, 2) with equal scales on both axes (the range along the axes'
    longer side is widened to the axes' shape, the points centred), no axes drawn."""
    lo, hi = points.min(axis=0), points.max(axis=0)
    span = np.maximum(hi - lo, 1e-12)
    span = span + 2 * margin * float(span.max())
    fig_w, fig_h = ax.figure.get_size_inches()
    box = ax.get_position()
    shape = (box.height * fig_h) / (box.width * fig_w)  # height / width of the axes
    if span[1] / span[0] < shape:
        span[1] = span[0] * shape
    else:
        span[0] = span[1] / shape
    c = (lo + hi) / 2
    ax.set_xlim(c[0] - span[0] / 2, c[0] + span[0] / 2)
    ax.set_ylim(c[1] - span[1] / 2, c[1] + span[1] / 2)
    ax.set_axis_off()


def _nice_step(length: float, n: int = 8) -> float:
    raw = max(length / n, 1e-12)
    k = 10 ** np.floor(np.log10(raw))
    return float(min((s * k for s in (1, 2, 5, 10) if s * k >= raw), default=10 * k))


def _draw_bed(ax, lo: np.ndarray, hi: np.ndarray, basis: np.ndarray) -> np.ndarray:
    """A bed rectangle [lo, hi] (2,) at z = 0 with grid lines; returns its projected corners (4, 2)."""
    from matplotlib.collections import LineCollection, PolyCollection

    corners = np.array([[lo[0], lo[1], 0.0], [hi[0], lo[1], 0.0], [hi[0], hi[1], 0.0], [lo[0], hi[1], 0.0]])
    c2 = (corners @ basis.T)[:, :2]
    ax.add_collection(PolyCollection([c2], facecolors=[BED_RGB], edgecolors=[(0.55, 0.56, 0.58)],
                                     linewidths=1.0, zorder=0), autolim=False)
    step = _nice_step(float((hi - lo).max()))
    lines = []
    for x in np.arange(np.ceil(lo[0] / step) * step, hi[0], step):
        lines.append([[x, lo[1], 0.0], [x, hi[1], 0.0]])
    for y in np.arange(np.ceil(lo[1] / step) * step, hi[1], step):
        lines.append([[lo[0], y, 0.0], [hi[0], y, 0.0]])
    if lines:
        seg = (np.asarray(lines) @ basis.T)[:, :, :2]
        ax.add_collection(LineCollection(seg, colors=[GRID_RGB], linewidths=0.5, zorder=1), autolim=False)
    return c2


def _exploded(solids: list[_Solid], ups: list[np.ndarray], *, explode: float) -> list[_Solid]:
    """Each solid moved away from the model's centroid along its own centroid's offset, the
    farthest by ``explode`` x the model's size (the others in proportion); along +up when the
    centroids coincide."""
    if len(solids) < 2 or explode <= 0:
        return solids
    cents, weights = [], []
    for s in solids:
        vol = np.einsum("ij,ij->i", s.tri[:, 0], np.cross(s.tri[:, 1], s.tri[:, 2])) / 6.0
        area = 0.5 * np.linalg.norm(np.cross(s.tri[:, 1] - s.tri[:, 0], s.tri[:, 2] - s.tri[:, 0]), axis=1)
        if abs(vol.sum()) > 1e-12 * (np.ptp(s.tri.reshape(-1, 3), axis=0).max() ** 3):
            cents.append((vol[:, None] * s.tri.sum(axis=1) / 4.0).sum(axis=0) / vol.sum())
            weights.append(abs(float(vol.sum())))
        else:  # open or flat: the surface's centroid, weighted by area
            cents.append((area[:, None] * s.tri.mean(axis=1)).sum(axis=0) / (area.sum() or 1.0))
            weights.append(0.0)
    cents = np.asarray(cents)
    allv = np.concatenate([s.tri.reshape(-1, 3) for s in solids])
    size = float(np.ptp(allv, axis=0).max()) or 1.0
    w = np.asarray(weights)
    centre = np.average(cents, axis=0, weights=w if w.sum() > 0 else None)
    off = cents - centre
    reach = float(np.linalg.norm(off, axis=1).max())
    if reach < 1e-6 * size:
        off = np.asarray(ups, dtype=np.float64)
        reach = 1.0
    return [s.moved(o * explode * size / reach) for s, o in zip(solids, off)]


def _plate_layout(solids: list[_Solid], *, gap: float) -> tuple[list[_Solid], np.ndarray, np.ndarray]:
    """Print-frame solids laid side by side on one bed, reading order (first row at the back):
    (moved solids, footprint boxes (k, 2, 2) [[xmin, ymin], [xmax, ymax]], bed [lo, hi] (2, 2))."""
    n = len(solids)
    ncols = n if n <= 3 else int(np.ceil(np.sqrt(n)))
    boxes = [np.array([s.tri[:, :, :2].reshape(-1, 2).min(axis=0), s.tri[:, :, :2].reshape(-1, 2).max(axis=0)])
             for s in solids]
    rows = [list(range(r, min(r + ncols, n))) for r in range(0, n, ncols)]
    moved, placed = [None] * n, [None] * n
    y = 0.0
    for row in reversed(rows):  # the last row in front (y small), the first at the back
        depth = max(boxes[i][1, 1] - boxes[i][0, 1] for i in row)
        x = 0.0
        for i in row:
            b = boxes[i]
            w, d = b[1] - b[0]
            shift = np.array([x - b[0, 0], y + (depth - d) / 2 - b[0, 1], -_min_z(solids[i])])
            moved[i] = solids[i].moved(shift)
            placed[i] = b + shift[:2]
            x += w + gap
        y += depth + gap
    placed = np.asarray(placed)
    lo, hi = placed[:, 0].min(axis=0), placed[:, 1].max(axis=0)
    margin = gap + 0.04 * float((hi - lo).max())
    return moved, placed, np.array([lo - margin, hi + margin])


def _min_z(solid: _Solid) -> float:
    """Lowest z of a solid (its base lies there in the print frame)."""
    return float(solid.tri[:, :, 2].min())


def _canvas(width_px: int, height_px: int):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    dpi = 100
    fig = Figure(figsize=(width_px / dpi, height_px / dpi), dpi=dpi, facecolor="white")
    FigureCanvasAgg(fig)
    return fig


def _png(fig) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=fig.dpi, facecolor="white")
    return buf.getvalue()


def _wrap(title: str, width_px: int, fontsize: float) -> str:
    chars = max(20, int(width_px / (0.6 * fontsize * 100 / 72)))
    return "\n".join(textwrap.wrap(title, chars)) if title else ""


EXPLODE_AZIMUTHS = (-60, -30, -45, -120, -150, -135, 30, 60, 45, 120, 150, 135)  # 3/4 views only
EXPLODE_ELEVATIONS = (28, 42, 16)
PLATE_VIEW = (35.0, -72.0)


def decomposition_picture(parts: list[PicturePart], *, title: str = "", width_px: int = 1100,
                          height_px: int = 560, explode: float = 0.22, max_faces: int = MAX_FACES,
                          azimuths=EXPLODE_AZIMUTHS, elevations=EXPLODE_ELEVATIONS, plate_view=PLATE_VIEW,
                          labels: bool = True) -> bytes:
    """PNG of a 3D decomposition in two panels: the parts exploded (input frame) and on the plate.

    parts : :class:`PicturePart` (vertices (v, 3) input frame, faces (f, 3), colour, to_print_frame (4, 4));
    title : shown on top, wrapped to the width (the caller quotes the summary's ``estimated_saving``);
    explode : how far the farthest part moves, as a share of the model's size; azimuths, elevations :
    the views tried for panel 1 (degrees), the one in which the least visible part shows most wins,
    the first of each on ties; plate_view :
    (elev, azim) of panel 2; labels : each part's ``label`` under it on the plate.
    """
    if not parts:
        raise ValueError("decomposition_picture needs at least one part")
    checked = [_check_mesh(p.vertices, p.faces, f"part {i + 1}") for i, p in enumerate(parts)]
    frames = [np.asarray(p.to_print_frame, dtype=np.float64) for p in parts]
    for i, t in enumerate(frames):
        if t.shape != (4, 4) or not np.all(np.isfinite(t)):
            raise ValueError(f"part {i + 1}: to_print_frame must be a finite (4, 4) matrix")
    total = sum(len(f) for _, f in checked)
    solids = [_solid(v, f, p.color, max(600, int(max_faces * len(f) / total)))
              for (v, f), p in zip(checked, parts)]
    ups = [t[2, :3] for t in frames]  # print +z in the input frame: R^T e_z
    fig = _canvas(width_px, height_px)
    top = 0.93 if title else 0.99
    if title:
        fs = 11
        text = _wrap(title, width_px, fs)
        fig.text(0.5, 0.985, text, ha="center", va="top", fontsize=fs)
        top = 0.985 - (0.045 * (text.count("\n") + 1) * 560 / height_px) - 0.01
    panel_h = top - 0.05

    exploded = _exploded(solids, ups, explode=explode)
    view = _best_view(exploded, tuple(azimuths), tuple(elevations))
    basis = view_basis(*view)
    ax = fig.add_axes([0.005, 0.05, 0.49, panel_h])
    polys, rgba = _project(exploded, basis)
    _draw(ax, polys, rgba)
    _frame_axes(ax, polys.reshape(-1, 2))
    fig.text(0.25, 0.02, "exploded at the cuts" if len(parts) > 1 else "the whole model",
             ha="center", fontsize=9, color="#555")

    printed = [s.transformed(t) for s, t in zip(solids, frames)]
    size = max(float(np.ptp(s.tri.reshape(-1, 3)[:, :2], axis=0).max()) for s in printed)
    laid, boxes, bed = _plate_layout(printed, gap=0.15 * size)
    basis = view_basis(*plate_view)
    ax = fig.add_axes([0.505, 0.05, 0.49, panel_h])
    corners = _draw_bed(ax, bed[0], bed[1], basis)
    polys, rgba = _project(laid, basis)
    _draw(ax, polys, rgba)
    pts = [corners, polys.reshape(-1, 2)]
    if labels and len(parts) > 1:
        for p, b in zip(parts, boxes):
            anchor = np.array([(b[0, 0] + b[1, 0]) / 2, b[0, 1] - 0.05 * size, 0.0]) @ basis.T
            ax.text(anchor[0], anchor[1], p.label, ha="center", va="top", fontsize=9, color="#333", zorder=5)
    _frame_axes(ax, np.concatenate(pts))
    fig.text(0.75, 0.02, "on the plate, base down" + (" (numbers: part_NN files)" if labels and len(parts) > 1 else ""),
             ha="center", fontsize=9, color="#555")
    return _png(fig)


def part_thumbnail(vertices, faces, *, color: str = PALETTE[0], size_px: int = 180, bed: bool = True,
                   view=(22.0, -60.0), max_faces: int = MAX_FACES // 2) -> bytes:
    """PNG of one part already in its print frame (+z up, standing on z = 0), on a bed square.

    vertices : (n, 3) float mm; faces : (f, 3) int; color : a matplotlib colour.
    """
    v, f = _check_mesh(vertices, faces, "part")
    solid = _solid(v, f, color, max_faces)
    basis = view_basis(*view)
    fig = _canvas(size_px, size_px)
    ax = fig.add_axes([0, 0, 1, 1])
    pts = []
    if bed:
        lo, hi = v[:, :2].min(axis=0), v[:, :2].max(axis=0)
        c, s = (lo + hi) / 2, 0.6 * float((hi - lo).max() or 1.0)
        pts.append(_draw_bed(ax, c - s, c + s, basis))
    polys, rgba = _project([solid], basis)
    _draw(ax, polys, rgba)
    pts.append(polys.reshape(-1, 2))
    _frame_axes(ax, np.concatenate(pts), margin=0.03)
    return _png(fig)
