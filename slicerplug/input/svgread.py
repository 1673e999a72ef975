"""A small SVG reader: filled regions of ``<path> <polygon> <polyline> <rect> <circle> <ellipse>``.

Supported: path commands M L H V Z C S Q T A (absolute and relative), nested ``transform``
attributes (matrix, translate, scale, rotate, skewX, skewY), ``fill-rule`` (nonzero, the SVG
default, and evenodd; as an attribute or in ``style``, inherited from groups). Every element is
filled as SVG would fill it (open subpaths are closed), whatever its colour; the regions of all
elements are united. Ignored: ``<defs> <clipPath> <mask> <symbol> <marker> <pattern> <text> <use>``
and strokes.

Units: when the root has a ``viewBox`` and a ``width`` in mm, cm, in, pt or pc, coordinates are
converted to millimetres; otherwise user units are kept (taken as mm). The y axis is flipped
(SVG's y points down) so the drawing is upright.
"""
from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET

import numpy as np
import shapely

__all__ = ["read_svg", "svg_to_polygon", "path_to_rings", "fill_rings"]

_SKIP = {"defs", "clipPath", "mask", "symbol", "marker", "pattern", "text", "style", "metadata",
         "title", "desc", "use", "image", "foreignObject"}
_UNIT_MM = {"mm": 1.0, "cm": 10.0, "in": 25.4, "pt": 25.4 / 72, "pc": 25.4 / 6, "q": 0.25}
_NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_TOKEN = re.compile(rf"([MmLlHhVvCcSsQqTtAaZz])|({_NUMBER})")
_CUBIC_SEGMENTS = 16
_QUAD_SEGMENTS = 10
_ARC_STEP_RAD = math.radians(6)
_CIRCLE_SEGMENTS = 72


def read_svg(path):
    """Read an SVG file into ``(shapely geometry, notes)``; raises ``ValueError`` if malformed."""
    with open(path, "rb") as fh:
        data = fh.read()
    return svg_to_polygon(data)


def svg_to_polygon(data: bytes | str):
    """Filled region of an SVG document as a shapely (Multi)Polygon, in mm (or user units), y up."""
    if isinstance(data, str):
        data = data.encode("utf-8")
    if b"<!ENTITY" in data:
        raise ValueError("SVG with XML entity declarations is not accepted")
    try:
        root = ET.fromstring(data)
    except ET.ParseError as exc:
        raise ValueError(f"not valid SVG/XML ({exc})") from None
    if _local(root.tag) != "svg":
        raise ValueError(f"the root element is <{_local(root.tag)}>, not <svg>")
    notes: list[str] = []
    scale, offset, height = _document_frame(root, notes)
    base = np.array([[scale, 0, -offset[0] * scale], [0, scale, -offset[1] * scale], [0, 0, 1.0]])
    regions = []
    for rings, rule in _walk(root, base, "nonzero"):
        flipped = [np.column_stack([r[:, 0], height - r[:, 1]]) for r in rings if len(r) >= 3]
        region = fill_rings(flipped, rule=rule)
        if not region.is_empty:
            regions.append(region)
    if not regions:
        return shapely.MultiPolygon(), notes
    return shapely.union_all(regions), notes


def _local(tag) -> str:
    return tag.rsplit("}", 1)[-1] if isinstance(tag, str) else ""


def _length(text):
    """'12.5mm' -> (12.5, 'mm'); None if absent or unparsable."""
    if text is None:
        return None
    m = re.fullmatch(rf"\s*({_NUMBER})\s*([a-zA-Z%]*)\s*", text)
    return (float(m.group(1)), m.group(2).lower()) if m else None


def _document_frame(root, notes):
    """(scale to mm, viewBox origin, document height in output units) of the root element."""
    box = root.get("viewBox")
    width = _length(root.get("width"))
    if box:
        vb = [float(v) for v in re.split(r"[\s,]+", box.strip())]
        if len(vb) == 4 and vb[2] > 0 and vb[3] > 0:
            if width and width[1] in _UNIT_MM:
                scale = width[0] * _UNIT_MM[width[1]] / vb[2]
                notes.append(f"SVG width {width[0]:g}{width[1]} over a viewBox {vb[2]:g} wide: converted to mm")
            else:
                scale = 1.0
                notes.append("SVG user units taken as mm")
            return scale, (vb[0], vb[1]), vb[3] * scale
    notes.append("SVG user units taken as mm")
    return 1.0, (0.0, 0.0), 0.0


def _style(el, key):
    value = el.get(key)
    style = el.get("style")
    if style:
        for item in style.split(";"):
            if ":" in item:
                k, v = item.split(":", 1)
                if k.strip() == key:
                    value = v.strip()
    return value


def _walk(el, matrix, rule):
    """Yield (rings, fill_rule) for every drawable element below ``el`` (depth first)."""
    tag = _local(el.tag)
    if tag in _SKIP:
        return
    matrix = matrix @ _parse_transform(el.get("transform", ""))
    rule = (_style(el, "fill-rule") or rule).strip().lower()
    if _style(el, "display") == "none":
        return
    rings = _element_rings(tag, el)
    if rings:
        yield [_apply(matrix, r) for r in rings], rule
    for child in el:
        yield from _walk(child, matrix, rule)


def _apply(matrix, pts):
    return pts @ matrix[:2, :2].T + matrix[:2, 2]


def _num(el, key, default=0.0):
    v = _length(el.get(key))
    return v[0] if v else default


def _element_rings(tag, el):
    if tag == "path":
        return path_to_rings(el.get("d", ""))
    if tag in ("polygon", "polyline"):
        vals = [float(v) for v in re.findall(_NUMBER, el.get("points", ""))]
        pts = np.asarray(vals[: len(vals) // 2 * 2], dtype=float).reshape(-1, 2)
        return [pts] if len(pts) >= 3 else []
    if tag == "rect":
        x, y, w, h = (_num(el, k) for k in ("x", "y", "width", "height"))
        if w <= 0 or h <= 0:
            return []
        rx, ry = _num(el, "rx", -1), _num(el, "ry", -1)
        rx, ry = (ry if rx < 0 else rx), (rx if ry < 0 else ry)
        rx, ry = min(max(rx, 0), w / 2), min(max(ry, 0), h / 2)
        if rx == 0 or ry == 0:
            return [np.array([[x, y], [x + w, y], [x + w, y + h], [x, y + h]], dtype=float)]
        t = np.linspace(0, np.pi / 2, 9)
        corners = []
        for cx, cy, a0 in ((x + w - rx, y + ry, -np.pi / 2), (x + w - rx, y + h - ry, 0.0),
                           (x + rx, y + h - ry, np.pi / 2), (x + rx, y + ry, np.pi)):
            corners.append(np.column_stack([cx + rx * np.cos(a0 + t), cy + ry * np.sin(a0 + t)]))
        return [np.vstack(corners)]
    if tag in ("circle", "ellipse"):
        cx, cy = _num(el, "cx"), _num(el, "cy")
        rx = _num(el, "r") if tag == "circle" else _num(el, "rx")
        ry = _num(el, "r") if tag == "circle" else _num(el, "ry")
        if rx <= 0 or ry <= 0:
            return []
        t = np.linspace(0, 2 * np.pi, _CIRCLE_SEGMENTS, endpoint=False)
        return [np.column_stack([cx + rx * np.cos(t), cy + ry * np.sin(t)])]
    return []


def _parse_transform(text):
    m = np.eye(3)
    for name, args in re.findall(r"(\w+)\s*\(([^)]*)\)", text or ""):
        a = [float(v) for v in re.findall(_NUMBER, args)]
        t = np.eye(3)
        if name == "matrix" and len(a) == 6:
            t[:2] = [[a[0], a[2], a[4]], [a[1], a[3], a[5]]]
        elif name == "translate" and a:
            t[:2, 2] = [a[0], a[1] if len(a) > 1 else 0.0]
        elif name == "scale" and a:
            t[0, 0], t[1, 1] = a[0], a[1] if len(a) > 1 else a[0]
        elif name == "rotate" and a:
            c, s = math.cos(math.radians(a[0])), math.sin(math.radians(a[0]))
            r = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
            if len(a) == 3:
                shift = np.array([[1, 0, a[1]], [0, 1, a[2]], [0, 0, 1.0]])
                back = np.array([[1, 0, -a[1]], [0, 1, -a[2]], [0, 0, 1.0]])
                r = shift @ r @ back
            t = r
        elif name == "skewX" and a:
            t[0, 1] = math.tan(math.radians(a[0]))
        elif name == "skewY" and a:
            t[1, 0] = math.tan(math.radians(a[0]))
        m = m @ t
    return m


def _tokens(d):
    out = []
    for cmd, num in _TOKEN.findall(d):
        out.append(cmd if cmd else num)
    return out


def path_to_rings(d: str):
    """Flatten an SVG path string into a list of (k, 2) float rings (one per subpath)."""
    toks = _tokens(d)
    rings, ring = [], []
    cur = np.zeros(2)
    start = np.zeros(2)
    last_ctrl = None  # for S / T reflection
    cmd = None
    i = 0

    def take(n):
        nonlocal i
        vals = []
        while len(vals) < n:
            if i >= len(toks) or toks[i].isalpha():
                raise ValueError(f"path data ends early near command {cmd!r}")
            vals.append(float(toks[i]))
            i += 1
        return vals

    def flags():  # arc flags may be written without separators ("a1 1 0 01 5 5")
        nonlocal i
        if i >= len(toks) or toks[i].isalpha():
            raise ValueError("path data ends early in an arc command")
        tok = toks[i]
        if len(tok) > 1 and tok[0] in "01":  # a flag is one character: "01" is two flags
            toks[i] = tok[1:]
            return float(tok[0])
        i += 1
        return float(tok)

    while i < len(toks):
        if toks[i].isalpha():
            cmd = toks[i]
            i += 1
            if cmd in "Zz":
                if ring:
                    rings.append(np.array(ring))
                ring, cur = [], start.copy()
                last_ctrl = None
                continue
        elif cmd is None:
            raise ValueError("path data must start with a move-to command")
        rel = cmd.islower()
        base = cur if rel else np.zeros(2)
        c = cmd.upper()
        if c == "M":
            if ring:
                rings.append(np.array(ring))
            cur = base + take(2)
            start = cur.copy()
            ring = [cur.copy()]
            cmd = "l" if rel else "L"  # further pairs are line-tos
            last_ctrl = None
            continue
        if not ring:
            ring = [cur.copy()]
        if c == "L":
            cur = base + take(2)
            ring.append(cur.copy())
            last_ctrl = None
        elif c == "H":
            x = take(1)[0]
            cur = np.array([cur[0] + x if rel else x, cur[1]])
            ring.append(cur.copy())
            last_ctrl = None
        elif c == "V":
            y = take(1)[0]
            cur = np.array([cur[0], cur[1] + y if rel else y])
            ring.append(cur.copy())
            last_ctrl = None
        elif c in "CS":
            if c == "C":
                v = take(6)
                p1, p2, p3 = base + v[0:2], base + v[2:4], base + v[4:6]
            else:
                v = take(4)
                p1 = (2 * cur - last_ctrl[0]) if (last_ctrl is not None and last_ctrl[1] == "C") else cur.copy()
                p2, p3 = base + v[0:2], base + v[2:4]
            t = np.linspace(0, 1, _CUBIC_SEGMENTS + 1)[1:, None]
            pts = ((1 - t) ** 3) * cur + 3 * ((1 - t) ** 2) * t * p1 + 3 * (1 - t) * t**2 * p2 + t**3 * p3
            ring.extend(pts)
            cur, last_ctrl = p3, (p2, "C")
        elif c in "QT":
            if c == "Q":
                v = take(4)
                p1, p2 = base + v[0:2], base + v[2:4]
            else:
                v = take(2)
                p1 = (2 * cur - last_ctrl[0]) if (last_ctrl is not None and last_ctrl[1] == "Q") else cur.copy()
                p2 = base + v[0:2]
            t = np.linspace(0, 1, _QUAD_SEGMENTS + 1)[1:, None]
            pts = ((1 - t) ** 2) * cur + 2 * (1 - t) * t * p1 + t**2 * p2
            ring.extend(pts)
            cur, last_ctrl = p2, (p1, "Q")
        elif c == "A":
            rx, ry, phi = take(3)
            large, sweep = flags(), flags()
            end = base + take(2)
            ring.extend(_arc(cur, end, abs(rx), abs(ry), math.radians(phi), bool(large), bool(sweep)))
            cur, last_ctrl = end, None
        else:
            raise ValueError(f"unsupported path command {cmd!r}")
    if ring:
        rings.append(np.array(ring))
    return [r for r in rings if len(r) >= 3]


def _arc(p0, p1, rx, ry, phi, large, sweep):
    """Points (excluding p0) along an SVG elliptical arc (endpoint parameterisation, F.6.5)."""
    if rx == 0 or ry == 0 or np.allclose(p0, p1):
        return [p1.copy()]
    c, s = math.cos(phi), math.sin(phi)
    dx, dy = (p0 - p1) / 2
    x1, y1 = c * dx + s * dy, -s * dx + c * dy
    lam = (x1 / rx) ** 2 + (y1 / ry) ** 2
    if lam > 1:
        rx, ry = rx * math.sqrt(lam), ry * math.sqrt(lam)
    num = rx**2 * ry**2 - rx**2 * y1**2 - ry**2 * x1**2
    den = rx**2 * y1**2 + ry**2 * x1**2
    k = math.sqrt(max(num, 0.0) / den) if den else 0.0
    if large == sweep:
        k = -k
    cx1, cy1 = k * rx * y1 / ry, -k * ry * x1 / rx
    center = np.array([c * cx1 - s * cy1, s * cx1 + c * cy1]) + (p0 + p1) / 2
    t0 = math.atan2((y1 - cy1) / ry, (x1 - cx1) / rx)
    t1 = math.atan2((-y1 - cy1) / ry, (-x1 - cx1) / rx)
    dt = t1 - t0
    if sweep and dt < 0:
        dt += 2 * math.pi
    elif not sweep and dt > 0:
        dt -= 2 * math.pi
    n = max(2, int(math.ceil(abs(dt) / _ARC_STEP_RAD)))
    t = t0 + dt * np.linspace(0, 1, n + 1)[1:]
    x, y = rx * np.cos(t), ry * np.sin(t)
    pts = np.column_stack([c * x - s * y, s * x + c * y]) + center
    pts[-1] = p1
    return list(pts)


def fill_rings(rings, *, rule: str = "nonzero"):
    """Region filled by closed rings under an SVG fill rule ("nonzero" or "evenodd").

    The rings' linework is noded into faces; a face is filled when the winding number of an
    interior point is non-zero (nonzero) or odd (evenodd).

    rings : list of (k, 2) float
    """
    rings = [np.asarray(r, dtype=float) for r in rings if len(r) >= 3]
    if not rings:
        return shapely.MultiPolygon()
    lines = [shapely.LineString(np.vstack([r, r[:1]])) for r in rings]
    noded = shapely.union_all(lines)
    faces = list(shapely.get_parts(shapely.polygonize(list(shapely.get_parts(noded)))))
    faces = [f for f in faces if f.area > 0]
    if not faces:
        return shapely.MultiPolygon()
    probes = shapely.get_coordinates(shapely.point_on_surface(faces))
    a = np.vstack([r for r in rings])
    b = np.vstack([np.roll(r, -1, axis=0) for r in rings])
    winding = _winding_numbers(probes, a, b)
    keep = (winding % 2 != 0) if rule == "evenodd" else (winding != 0)
    chosen = [f for f, k in zip(faces, keep) if k]
    return shapely.union_all(chosen) if chosen else shapely.MultiPolygon()


def _winding_numbers(p, a, b):
    """Winding numbers of points p (k, 2) around the closed polyline(s) of segments a->b (s, 2)."""
    px, py = p[:, 0:1], p[:, 1:2]
    ax, ay, bx, by = a[None, :, 0], a[None, :, 1], b[None, :, 0], b[None, :, 1]
    cross = (bx - ax) * (py - ay) - (px - ax) * (by - ay)
    up = (ay <= py) & (by > py) & (cross > 0)
    down = (ay > py) & (by <= py) & (cross < 0)
    return up.sum(axis=1) - down.sum(axis=1)
