"""Feature-type and layer markers of the slicers, normalised.

PrusaSlicer / SuperSlicer write ``;TYPE:External perimeter``, Cura ``;TYPE:WALL-OUTER``,
OrcaSlicer / BambuStudio ``; FEATURE: Outer wall``. Layers: ``;LAYER_CHANGE`` (+ ``;Z:``),
Cura ``;LAYER:n``, Orca/Bambu ``; CHANGE_LAYER`` (+ ``; Z_HEIGHT:``).
"""
from __future__ import annotations

import numpy as np

FEATURES = ("perimeter", "external_perimeter", "overhang_perimeter", "infill", "solid_infill",
            "top_solid_infill", "bridge", "gap_fill", "skirt_brim", "support", "support_interface",
            "wipe_tower", "travel", "other")
"""Normalised feature names; the index of a name is its feature id."""
FEATURE_ID = {name: i for i, name in enumerate(FEATURES)}
TRAVEL = FEATURE_ID["travel"]
OTHER = FEATURE_ID["other"]
CUSTOM = len(FEATURES)
"""Internal id of the slicer's custom start/end G-code (``;TYPE:Custom``): its time counts as
``other``; its filament (purge lines) is reported apart, as the slicers' own totals leave it out."""
N_BUCKETS = len(FEATURES) + 1
SUPPORT_IDS = (FEATURE_ID["support"], FEATURE_ID["support_interface"])

_ALIASES = {
    # PrusaSlicer / SuperSlicer / Slic3r
    "perimeter": "perimeter", "internal perimeter": "perimeter", "inner perimeter": "perimeter",
    "external perimeter": "external_perimeter", "overhang perimeter": "overhang_perimeter",
    "internal infill": "infill", "infill": "infill", "solid infill": "solid_infill",
    "top solid infill": "top_solid_infill", "ironing": "top_solid_infill",
    "bridge infill": "bridge", "internal bridge infill": "bridge", "bridge": "bridge",
    "gap fill": "gap_fill", "thin wall": "perimeter", "skirt": "skirt_brim", "skirt/brim": "skirt_brim",
    "brim": "skirt_brim", "support material": "support", "support material interface": "support_interface",
    "wipe tower": "wipe_tower", "custom": "custom", "mixed": "other",
    # Cura
    "wall outer": "external_perimeter", "wall inner": "perimeter", "skin": "solid_infill", "fill": "infill",
    "support": "support", "support interface": "support_interface", "support infill": "support",
    "prime tower": "wipe_tower", "support roof": "support_interface", "support bottom": "support_interface",
    # OrcaSlicer / BambuStudio
    "outer wall": "external_perimeter", "inner wall": "perimeter", "overhang wall": "overhang_perimeter",
    "sparse infill": "infill", "internal solid infill": "solid_infill", "top surface": "top_solid_infill",
    "bottom surface": "solid_infill", "internal bridge": "bridge", "gap infill": "gap_fill",
    "support transition": "support_interface", "tree support": "support", "floating vertical shell": "solid_infill",
}



def feature_id(name: str | bytes) -> int:
    """Feature id of a slicer's feature name (``other`` when unknown)."""
    if isinstance(name, bytes):
        name = name.decode("utf-8", "replace")
    key = name.strip().lower().replace("-", " ").replace("_", " ")
    key = " ".join(key.split())
    alias = _ALIASES.get(key, "")
    if alias == "custom":
        return CUSTOM
    return FEATURE_ID.get(alias, OTHER)


def _key(text: bytes, n: int = 8) -> np.uint64:
    return np.uint64(int.from_bytes(text[:n].ljust(8, b"\0"), "little"))


def _mask(nbytes: int) -> np.uint64:
    return np.uint64((1 << (8 * nbytes)) - 1)


_K_TYPE, _K_FEATURE, _K_LAYER_CH, _K_ANGE = _key(b"TYPE:", 5), _key(b"FEATURE:"), _key(b"LAYER_CH"), _key(b"ANGE", 4)
_K_LAYER, _K_CHANGE_L, _K_AYER, _K_TIME_ELA = _key(b"LAYER:", 6), _key(b"CHANGE_L"), _key(b"AYER", 4), _key(b"TIME_ELA")
_BYTEMASKS = np.array([(1 << (8 * k)) - 1 for k in range(8)] + [(1 << 64) - 1], np.uint64)
_EOL = np.zeros(256, bool)
_EOL[[0, 9, 10, 13, 32]] = True


def find_markers(buf: bytes, line_starts: np.ndarray, *, cura: bool = False, tokens=None):
    """Markers of a chunk, found with numpy (8-byte word compares after every ``;``).

    ``cura``: the file is Cura's, whose end G-code follows its last ``;TIME_ELAPSED:`` (a
    ``;TIME_ELAPSED:`` switches to the custom bucket, the next ``;LAYER:`` back to ``other``).

    Returns ``(feat_lines, feat_ids, layer_lines)``: line index and feature id of each feature
    marker and line index of each layer-change marker, (k,) arrays in file order. Feature names
    are keyed by their first 24 bytes and length, so only distinct names reach Python.
    ``tokens``: the chunk's :class:`~costmodel.gcode.lex.Tokens`, whose padded bytes and ``;``
    positions are then reused.
    """
    n = len(buf)
    if tokens is not None and tokens.padded is not None:
        a, sc, sc_line = tokens.padded, tokens.semicolons, tokens.semicolon_lines
    else:
        a = np.frombuffer(buf + b"\0" * 48, np.uint8)
        sc = np.flatnonzero(a[:n] == 59)
        sc_line = None
    u = np.ndarray((a.size - 8,), dtype="<u8", buffer=a, offset=0, strides=(1,))
    empty = np.zeros(0, np.int64)
    if sc.size == 0:
        return empty, empty, empty
    c1 = a[sc + 1]
    p = sc + 1 + ((c1 == 32) | (c1 == 9))
    w = u[p]
    is_type = (w & _mask(5)) == _K_TYPE
    is_feat = w == _K_FEATURE
    is_lc = (w == _K_LAYER_CH) & ((u[p + 8] & _mask(4)) == _K_ANGE) & _EOL[a[p + 12]]
    is_cl = (w == _K_CHANGE_L) & ((u[p + 8] & _mask(4)) == _K_AYER) & _EOL[a[p + 12]]
    is_layer = (w & _mask(6)) == _K_LAYER
    is_te = w == _K_TIME_ELA
    line = np.searchsorted(line_starts, sc, side="right") - 1 if sc_line is None else sc_line
    layer_lines = line[is_lc | is_cl | is_layer]
    named = is_type | is_feat
    fmask = named | (cura & (is_layer | is_te))
    if not fmask.any():
        return empty, empty, layer_lines
    fpos = np.flatnonzero(fmask)
    ids = np.where(is_te[fpos], CUSTOM, OTHER).astype(np.int64)
    sel = np.flatnonzero(named[fpos])
    if sel.size:
        k = fpos[sel]
        start = p[k] + np.where(is_type[k], 5, 8)
        start = start + ((a[start] == 32) | (a[start] == 9))
        ln = line[k]
        stop = np.where(ln + 1 < line_starts.size, line_starts[np.minimum(ln + 1, line_starts.size - 1)] - 1, n)
        length = np.maximum(stop - start, 0)
        keys = np.stack([u[start + 8 * j] & _BYTEMASKS[np.clip(length - 8 * j, 0, 8)] for j in range(3)]
                        + [length.astype(np.uint64)], axis=1)
        # the distinct names (a few per chunk) reach feature_id; each marker takes its name's id
        order = np.lexsort(keys.T)
        ks = keys.take(order, axis=0)
        new = np.ones(sel.size, bool)
        new[1:] = (ks[1:] != ks[:-1]).any(axis=1)
        heads = order.compress(new)
        names = [feature_id(buf[int(start[i]):int(stop[i])].strip()) for i in heads.tolist()]
        out = np.empty(sel.size, np.int64)
        out[order] = np.asarray(names, np.int64).take(np.cumsum(new) - 1)
        ids[sel] = out
    return line[fpos], ids, layer_lines
