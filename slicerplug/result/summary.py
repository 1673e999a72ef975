"""From a pipeline run to a :class:`~slicerplug.result.model.Result`: parts, label grids, 2D part polygons.

2D parts carry ``polygon_wkt`` in the input frame: the input polygon split along one straight line
per interface between parts (§4.2), each piece given to the part whose samples it holds.
3D alternatives carry their label grid (int16 (nx, ny, nz), -1 outside), written to ``labels.npz`` by
:mod:`slicerplug.result.files`; mesh part files are added by :mod:`slicerplug.parts.export`.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from ..decompose.blocks import interfaces
from ..decompose.pipeline import Decomposition, Solution
from ..parts.snapping import FaceSnapper
from .model import Alternative, Part, Result


def label_grid(decomp: Decomposition, solution: Solution) -> np.ndarray:
    """labels : (nx, ny[, nz]) int16 — the part index of each cell, -1 outside."""
    grid = decomp.grid
    out = np.full(grid.occ.shape, -1, dtype=np.int16)
    out[tuple(grid.sample_index.T)] = solution.labels.astype(np.int16)
    return out


def part_polygons(decomp: Decomposition, solution: Solution, *, pure: float = 0.97) -> list:
    """shapely polygons of the parts of a 2D solution, in the input frame.

    The polygon is cut along the interface lines; a piece whose samples are not at least ``pure``
    one part's (a line that does not separate the parts there) is split by nearest sample, and
    every line first snaps onto a parallel outline edge within a pixel.
    """
    import shapely

    poly = decomp.shape.polygon
    grid = decomp.grid
    labels = solution.labels
    if solution.part_count == 1:
        return [poly]
    planes = solution.planes or interfaces(labels, grid.samples, grid.sample_id)
    x0, y0, x1, y1 = poly.bounds
    big = 4.0 * max(x1 - x0, y1 - y0) + 1.0
    cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
    edges = np.concatenate([np.stack([np.asarray(r.coords)[:-1], np.asarray(r.coords)[1:]], axis=1)
                            for g in getattr(poly, "geoms", [poly]) for r in (g.exterior, *g.interiors)])
    snap = FaceSnapper(edges, None, reach_mm=grid.pitch, min_area_mm2=2.0 * grid.pitch)
    pieces = [poly]
    for p in planes:
        n = p.normal
        p = type(p)(a=p.a, b=p.b, normal=n, offset=snap.offset(n, p.offset), points=p.points)
        t = np.array([-n[1], n[0]])
        o = n * p.offset + t * (t @ np.array([cx, cy]))
        half = shapely.Polygon([o + t * big, o - t * big, o - t * big + n * big, o + t * big + n * big])
        nxt = []
        for piece in pieces:
            for part in (piece.intersection(half), piece.difference(half)):
                nxt.extend(g for g in getattr(part, "geoms", [part]) if g.area > 0 and g.geom_type == "Polygon")
        pieces = nxt
    k = solution.part_count
    owner_of_piece = []
    tree = cKDTree(grid.samples)
    split_pieces = []
    for piece in pieces:
        inside = shapely.contains_xy(piece, grid.samples[:, 0], grid.samples[:, 1])
        if not inside.any():
            rp = piece.representative_point()
            owner_of_piece.append(int(labels[tree.query([rp.x, rp.y])[1]]))
            split_pieces.append(piece)
            continue
        hist = np.bincount(labels[inside], minlength=k)
        if hist.max() >= pure * hist.sum():
            owner_of_piece.append(int(hist.argmax()))
            split_pieces.append(piece)
            continue
        # the lines do not separate the parts here: split this piece between its samples' parts by
        # nearest sample (Voronoi cells), which covers the piece exactly and follows the labels
        pts = grid.samples[inside]
        vor = shapely.voronoi_polygons(shapely.MultiPoint(pts), extend_to=piece.envelope.buffer(grid.pitch),
                                       ordered=True)
        cells = np.array(vor.geoms, dtype=object)
        # a regular grid's Voronoi diagram is degenerate (co-circular points): snap to a fine grid
        eps = grid.pitch * 1e-4
        try:
            # the cells tile the envelope edge to edge (a coverage): their union needs no overlay
            subs = [(int(lab), piece.intersection(shapely.coverage_union_all(cells[labels[inside] == lab]),
                                                  grid_size=eps)) for lab in np.flatnonzero(hist)]
        except shapely.errors.GEOSException:
            subs = [(int(hist.argmax()), piece)]  # give the piece to its majority part
        for lab, sub in subs:
            sub = _polygonal(sub)
            if not sub.is_empty:
                owner_of_piece.append(lab)
                split_pieces.append(sub)
    pieces = split_pieces
    out = []
    for i in range(k):
        mine = [pc for pc, o in zip(pieces, owner_of_piece) if o == i]
        # pieces cut along a line that runs on an outline edge can stay joined by a sliver of
        # rounding-error width along that edge; a tiny opening (mitred, so corners stay) removes it
        eps = 1e-7 * float(np.hypot(x1 - x0, y1 - y0))
        joined = shapely.union_all(mine) if mine else shapely.Polygon()
        out.append(_polygonal(joined.buffer(-eps, join_style="mitre").buffer(eps, join_style="mitre"))
                   if mine else joined)
    out = _absorb_slivers(out, min_area=2.0 * grid.pitch**2)
    for i in range(k):
        if out[i].is_empty:  # a part no piece went to: its raster cells, taken from the others
            h = grid.pitch / 2
            pts = grid.samples[labels == i]
            cells = shapely.union_all(shapely.box(pts[:, 0] - h, pts[:, 1] - h, pts[:, 0] + h, pts[:, 1] + h))
            out[i] = cells.intersection(poly)
            out = [o if j == i else o.difference(out[i]) for j, o in enumerate(out)]
    return out


def _polygonal(geom):
    """The polygonal part of a geometry (set operations can add stray lines and points)."""
    import shapely

    parts = [g for g in getattr(geom, "geoms", [geom]) if g.geom_type == "Polygon" and not g.is_empty]
    if len(parts) == 1:
        return parts[0]
    return shapely.MultiPolygon(parts) if parts else shapely.Polygon()


def _absorb_slivers(polys: list, *, min_area: float) -> list:
    """Move every fragment below ``min_area`` (other than a part's largest) to the part it shares the
    longest boundary with: staircase splits of impure pieces leave such slivers."""
    import shapely

    polys = [_polygonal(p) for p in polys]
    for i in range(len(polys)):
        geoms = [g for g in getattr(polys[i], "geoms", [polys[i]]) if not g.is_empty]
        if len(geoms) <= 1:
            continue
        geoms.sort(key=lambda g: -g.area)
        keep = [geoms[0]] + [g for g in geoms[1:] if g.area >= min_area]
        for g in geoms[1:]:
            if g.area >= min_area:
                continue
            shared = [(g.boundary.intersection(polys[j].boundary).length if j != i else -1.0)
                      for j in range(len(polys))]
            j = int(np.argmax(shared))
            if shared[j] > 0:
                polys[j] = _polygonal(shapely.union(polys[j], g))
            else:
                keep.append(g)
        polys[i] = _polygonal(shapely.union_all(keep))
    return polys


def _part(part, polygon=None) -> Part:
    p = Part(id=part.index + 1, up=[round(float(v), 6) for v in part.up], pyramidality=round(float(part.pyramidality), 4),
             size=round(float(part.size), 6), waste=round(float(part.waste), 6))
    if polygon is not None:
        p.polygon_wkt, p.size = polygon.wkt, round(float(polygon.area), 6)
    return p


def result_from_decomposition(decomp: Decomposition, *, params, polygons: dict[int, list] | None = None) -> Result:
    """The :class:`Result` of a pipeline run, alternatives in the engine's (eq. 6) order.

    polygons : alternative index -> part polygons (2D, :func:`part_polygons`); 3D alternatives carry their
        label grids (:func:`label_grid`) instead
    """
    dim = decomp.shape.dimension
    alts = []
    for ai, sol in enumerate(decomp.alternatives):
        pgs = (polygons or {}).get(ai) or [None] * len(sol.parts)
        alts.append(Alternative(part_count=sol.part_count, deficit_saving=round(sol.saving, 4),
                                pd_score=round(sol.pd_score, 4), k=sol.k, pym_threshold=sol.threshold,
                                status=sol.status, source=sol.source,
                                parts=[_part(p, pg) for p, pg in zip(sol.parts, pgs)],
                                labels=label_grid(decomp, sol) if dim == 3 else None))
    return Result(
        input=str(decomp.shape.path), dimension=dim, method=str(params.method), overlap=bool(params.overlap),
        alternatives=alts,
        whole={"pyramidality": round(decomp.whole_pyramidality, 4),
               "up": [round(float(v), 6) for v in decomp.whole_up] if decomp.whole_up is not None else None,
               "waste": round(decomp.whole_waste, 6)},
        counts=decomp.counts,
        params={"samples": decomp.counts.get("samples"), "directions": decomp.counts.get("directions"),
                "threshold": params.threshold, "max_parts": params.max_parts, "seed": params.seed,
                "slope_deg": params.slope_deg, "planar_cuts": params.planar_cuts,
                "time_limit_s": params.time_limit_s, "bsp": params.bsp, "part_cost_mm3": params.part_cost_mm3},
        notes=list(getattr(decomp.shape, "notes", [])), timing_s=decomp.timing_s,
        origin=np.asarray(decomp.grid.origin, dtype=np.float64) if dim == 3 else None,
        pitch=float(decomp.grid.pitch) if dim == 3 else None)
