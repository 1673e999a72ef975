"""The 2D decomposition picture (PNG bytes), drawn with Pillow: no plotting library on the 2D path.

A 2D run is otherwise a second's work; importing and starting matplotlib alone cost more than that
(0.6 s of imports, 0.5 s for one figure), so polygons are rasterised here directly:

- every part is one mask (its exterior filled, its holes cleared) through which its colour is pasted,
  so a part lying in another part's hole is never painted over;
- outlines, each base (the chord lowest along the part's up-vector) as a thick line and the up-vector
  as an arrow from the base's middle;
- drawn at ``SUPERSAMPLE`` times the size and reduced with a Lanczos filter (anti-aliasing);
- the data frame: equal scales on both axes, the parts centred with a margin (as the 3D panels).

Widths are given in points at 100 dpi, as the 3D pictures' matplotlib widths, so both read alike.
"""
from __future__ import annotations

import io
import textwrap

import numpy as np

from .palette import part_color

SUPERSAMPLE = 2
PT_PX = 100.0 / 72.0  # one point in pixels at 100 dpi


def polygon_picture(polygons: list, ups: list, *, title: str = "", size_px: int = 560,
                    colors: list[str] | None = None) -> bytes:
    """PNG of a 2D decomposition: each part's polygon filled in its colour, its base (the chord
    lowest along ``up``) as a thick line and its up-vector as an arrow from the base.

    polygons : shapely (Multi)Polygons in the input frame; ups : (k, 2) unit up-vectors;
    colors : one ``#rrggbb`` per part (default: :func:`.palette.part_color`).
    """
    if len(polygons) != len(ups):
        raise ValueError(f"{len(polygons)} polygons but {len(ups)} up-vectors")
    if size_px < 64:
        raise ValueError(f"size_px must be >= 64, got {size_px}")
    if colors is None:
        colors = [part_color(i) for i in range(len(polygons))]
    return _polygon_picture_impl(polygons, [np.asarray(u, dtype=np.float64) for u in ups], title, size_px, colors)


def _polygon_picture_impl(polygons, ups, title, size_px, colors) -> bytes:
    from PIL import Image, ImageDraw

    s = SUPERSAMPLE
    W = H = size_px * s
    img = Image.new("RGB", (W, H), "white")
    draw = ImageDraw.Draw(img)
    top_px = 0.0
    if title:
        top_px = _title(draw, title, W, font_px=10 * PT_PX * s)
    parts = [[g for g in getattr(pg, "geoms", [pg]) if not g.is_empty] for pg in polygons]
    pts_all = [np.array([c for g in geoms for c in g.exterior.coords]) for geoms in parts if geoms]
    if not pts_all:
        return _png(img, size_px)
    # the plotting box: 3 % margins, 11 % more on top for a title (the 3D pictures' layout)
    box = np.array([0.03 * W, max(0.03 * H, top_px + 0.02 * H), 0.97 * W, 0.97 * H])
    to_px = _frame(np.concatenate(pts_all), box, margin=0.06)
    lw_outline, lw_base, lw_arrow = (max(1, round(w * PT_PX * s)) for w in (0.6, 3.0, 1.6))
    for i, geoms in enumerate(parts):
        if not geoms:
            continue
        mask = Image.new("L", (W, H), 0)
        md = ImageDraw.Draw(mask)
        for g in geoms:
            md.polygon(_xy(to_px(np.asarray(g.exterior.coords))), fill=255)
            for hole in g.interiors:
                md.polygon(_xy(to_px(np.asarray(hole.coords))), fill=0)
        img.paste(colors[i], mask=mask)
    for geoms in parts:  # outlines over every fill
        for g in geoms:
            for ring in [g.exterior, *g.interiors]:
                draw.line(_xy(to_px(np.asarray(ring.coords))), fill="black", width=lw_outline, joint="curve")
    for i, (geoms, up) in enumerate(zip(parts, ups)):
        if not geoms:
            continue
        pts = np.array([c for g in geoms for c in g.exterior.coords])
        a, b, mid, length = _base(pts, up, i)
        draw.line(_xy(to_px(np.array([a, b]))), fill="black", width=lw_base)
        _arrow(draw, to_px(np.array([mid, mid + _unit(up) * length])), width=lw_arrow, head_px=9 * PT_PX * s)
    return _png(img, size_px)


def _unit(v: np.ndarray) -> np.ndarray:
    return v / (np.linalg.norm(v) or 1.0)


def _base(pts: np.ndarray, up: np.ndarray, i: int):
    """The base chord (a, b) of a part with exterior points ``pts`` (n, 2) along ``up``, the arrow's foot
    on it and the arrow's length (18 % of the part's height)."""
    up = _unit(up)
    h = pts @ up
    base = pts[h <= h.min() + 0.01 * (h.max() - h.min())]
    t = np.array([-up[1], up[0]])
    sb = (base - base[0]) @ t
    a, b = base[0] + t * sb.min(), base[0] + t * sb.max()
    if np.allclose(a, b):  # a pointed base: show its extent along the polygon instead
        sb = (pts - base[0]) @ t
        a, b = base[0] + t * sb.min(), base[0] + t * sb.max()
    if tuple(a) > tuple(b):  # the same chord gives the same (a, b) whichever way up points
        a, b = b, a
    mid = a + (b - a) * (0.4 + 0.2 * (i % 2))  # two parts on one chord: arrows side by side
    return a, b, mid, 0.18 * float(h.max() - h.min())


def _frame(points: np.ndarray, box: np.ndarray, *, margin: float):
    """Data (n, 2) -> pixel (n, 2) map: equal scales, ``points`` centred in ``box`` (x0, y0, x1, y1 px,
    y down) with ``margin`` of the larger span on every side."""
    lo, hi = points.min(axis=0), points.max(axis=0)
    span = np.maximum(hi - lo, 1e-12)
    span = span + 2 * margin * float(span.max())
    bw, bh = box[2] - box[0], box[3] - box[1]
    scale = min(bw / span[0], bh / span[1])
    c_data = (lo + hi) / 2
    c_px = np.array([(box[0] + box[2]) / 2, (box[1] + box[3]) / 2])

    def to_px(p: np.ndarray) -> np.ndarray:
        q = (np.asarray(p, dtype=np.float64) - c_data) * scale
        return np.column_stack([c_px[0] + q[:, 0], c_px[1] - q[:, 1]])

    return to_px


def _xy(p: np.ndarray) -> list[tuple[float, float]]:
    return [(float(x), float(y)) for x, y in p]


def _arrow(draw, p: np.ndarray, *, width: int, head_px: float) -> None:
    """An open-headed arrow from p[0] to p[1] (pixels), as matplotlib's ``"->"``."""
    a, b = p
    d = b - a
    n = float(np.linalg.norm(d))
    if n < 1e-9:
        return
    d /= n
    side = np.array([-d[1], d[0]])
    draw.line(_xy(np.array([a, b])), fill="black", width=width)
    for sgn in (1.0, -1.0):
        tip = b - d * head_px + side * sgn * 0.45 * head_px
        draw.line(_xy(np.array([tip, b])), fill="black", width=width, joint="curve")


def _title(draw, title: str, width_px: int, *, font_px: float) -> float:
    """Draw ``title`` centred on top, wrapped to the width; returns its bottom in pixels."""
    from PIL import ImageFont

    font = ImageFont.load_default(size=font_px)
    chars = max(20, int(width_px / (0.55 * font_px)))
    y = 0.015 * width_px
    for line in textwrap.wrap(title, chars):
        w = draw.textlength(line, font=font)
        draw.text(((width_px - w) / 2, y), line, fill="black", font=font)
        y += 1.25 * font_px
    return y


def _png(img, size_px: int) -> bytes:
    from PIL import Image

    buf = io.BytesIO()
    img.resize((size_px, size_px), Image.Resampling.LANCZOS).save(buf, format="PNG", optimize=False)
    return buf.getvalue()
