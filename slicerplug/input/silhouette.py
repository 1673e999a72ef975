"""Binary silhouettes (PNG / GIF / PGM / any Pillow image) traced into shapely polygons.

Foreground detection: pixels are split at mid-grey (< 128 is dark); the class that covers most of
the image border is the background (ties: the rarer class is the foreground). Images with real
transparency use opacity instead: opaque pixels (alpha >= 128) are the foreground.

Outlines are the 0.5 iso-contour of the binary mask (``contourpy``, filled, holes grouped with their
outer ring), so they pass midway between foreground and background pixel centres; they are then
simplified (Douglas-Peucker, 0.35 pixel) to turn pixel staircases into straight edges. Coordinates are pixels with
the y axis flipped so the shape is upright: pixel (row r, column c) of an image h pixels high has
its centre at ``(c + 0.5, h - r - 0.5)``.
"""
from __future__ import annotations

import numpy as np
import shapely

__all__ = ["trace_mask", "read_silhouette", "foreground_mask"]

THRESHOLD = 128


def foreground_mask(gray, *, alpha=None):
    """Foreground pixels of a grey image.

    Parameters
    ----------
    gray : (h, w) uint8
        Grey levels.
    alpha : (h, w) uint8 or None
        Opacity; when given and not fully opaque, opaque pixels are the foreground.

    Returns
    -------
    mask : (h, w) bool
    note : str
        Which pixels were taken as the foreground.
    """
    gray = np.asarray(gray)
    if gray.ndim != 2 or gray.size == 0:
        raise ValueError(f"expected a non-empty (h, w) image, got shape {gray.shape}")
    if alpha is not None and (np.asarray(alpha) < THRESHOLD).any():
        return np.asarray(alpha) >= THRESHOLD, "foreground: opaque pixels (alpha >= 128)"
    dark = gray < THRESHOLD
    border = np.concatenate([dark[0], dark[-1], dark[1:-1, 0], dark[1:-1, -1]])
    dark_border = border.mean()
    if dark_border > 0.5:
        light = True
    elif dark_border < 0.5:
        light = False
    else:  # as much dark as light on the border: the rarer class is the shape
        light = dark.mean() > 0.5
    if light:
        return ~dark, "foreground: light pixels (>= 128) on a dark border"
    return dark, "foreground: dark pixels (< 128) on a light border"


def trace_mask(mask, *, simplify_px: float = 0.35, min_area_px: float = 4.0):
    """Polygons (with holes) outlining the True pixels of a mask.

    Parameters
    ----------
    mask : (h, w) bool
    simplify_px : float
        Douglas-Peucker tolerance in pixels applied to the traced outlines (0 keeps them raw).
    min_area_px : float
        Pieces and holes smaller than ``max(min_area_px, 1e-3 * total area)`` are dropped / filled
        (isolated noise pixels).

    Returns
    -------
    polygon : shapely.MultiPolygon
        In pixel units, y up (see the module docstring); empty if nothing is traced.
    notes : list of str
    """
    mask = np.asarray(mask, dtype=bool)
    if mask.ndim != 2:
        raise ValueError(f"expected a (h, w) mask, got shape {mask.shape}")
    return _trace_impl(mask, simplify_px=float(simplify_px), min_area_px=float(min_area_px))


def _trace_impl(mask, *, simplify_px, min_area_px):
    import contourpy

    h = mask.shape[0]
    notes: list[str] = []
    if not mask.any():
        return shapely.MultiPolygon(), notes
    z = np.pad(mask, 1).astype(np.float64)  # background frame so every outline closes
    gen = contourpy.contour_generator(z=z, fill_type=contourpy.FillType.OuterOffset)
    points_list, offsets_list = gen.filled(0.5, 1.5)
    polygons = []
    for points, offsets in zip(points_list, offsets_list):
        xy = np.empty_like(points)
        xy[:, 0] = points[:, 0] - 0.5          # padded column -> pixel-centre x
        xy[:, 1] = h + 0.5 - points[:, 1]      # padded row -> y up
        rings = np.split(xy, offsets[1:-1])
        polygons.append(shapely.Polygon(rings[0], rings[1:]))
    geom = shapely.union_all(shapely.make_valid(np.asarray(polygons, dtype=object)))
    if simplify_px > 0:
        geom = shapely.simplify(geom, simplify_px, preserve_topology=True)
    pieces = [g for g in getattr(geom, "geoms", [geom]) if isinstance(g, shapely.Polygon) and not g.is_empty]
    total = float(sum(p.area for p in pieces))
    floor = max(min_area_px, 1e-3 * total)
    kept, dropped, filled = [], 0, 0
    for poly in pieces:
        if poly.area < floor:
            dropped += 1
            continue
        holes = [r for r in poly.interiors if shapely.Polygon(r).area >= floor]
        filled += len(poly.interiors) - len(holes)
        kept.append(shapely.Polygon(poly.exterior, holes))
    if dropped:
        notes.append(f"dropped {dropped} specks smaller than {floor:.0f} px^2")
    if filled:
        notes.append(f"filled {filled} pinholes smaller than {floor:.0f} px^2")
    n_holes = sum(len(p.interiors) for p in kept)
    notes.append(f"traced {len(kept)} outline{'s' if len(kept) != 1 else ''} and {n_holes} hole"
                 f"{'s' if n_holes != 1 else ''} at grey level 128 (pixel units, y up)")
    return shapely.MultiPolygon(kept), notes


def read_silhouette(path):
    """Read an image file with Pillow and trace its foreground.

    Returns ``(polygon, notes)`` as :func:`trace_mask`; raises ``OSError`` / ``ValueError`` from
    Pillow for unreadable files.
    """
    from PIL import Image

    with Image.open(path) as img:
        img.seek(0)  # first frame of an animated GIF
        frames = getattr(img, "n_frames", 1)
        alpha = None
        if img.mode in ("RGBA", "LA", "PA") or (img.mode == "P" and "transparency" in img.info):
            rgba = np.asarray(img.convert("RGBA"))
            alpha = rgba[..., 3]
            gray = np.asarray(Image.fromarray(rgba[..., :3]).convert("L"))
        elif img.mode in ("I", "I;16", "I;16B", "F"):
            arr = np.asarray(img, dtype=np.float64)
            top = 255.0 if arr.max() <= 255 else 65535.0  # 16-bit PGM: mid-grey of the bit depth
            gray = np.clip(arr * (255.0 / top), 0, 255).astype(np.uint8)
        else:
            gray = np.asarray(img.convert("L"))
        size = img.size
    mask, note = foreground_mask(gray, alpha=alpha)
    notes = [f"{size[0]}x{size[1]} image; {note}"]
    if frames > 1:
        notes.append(f"used the first of {frames} frames")
    if mask.all() or not mask.any():
        raise ValueError("the image is a single colour: no shape to trace")
    polygon, more = trace_mask(mask)
    return polygon, notes + more
