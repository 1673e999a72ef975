"""Alignment pins between glued parts: matching blind holes in both faces and separate pins.

A hole is drilled perpendicular to the interface, so it is only used where, in *each* part's print
orientation, the interface is horizontal: either the part's top (the hole opens upward and has a flat
floor) or the part's base on the bed (the hole opens at the bed; its ceiling is a cone steep enough to
print without support). Slanted and vertical interfaces get no pin. Pins are plain cylinders
printed standing up (no support), with a chamfered top end for easy insertion.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely
import trimesh

from ..geometry import manifold as mf
from ..geometry.manifold import Manifold, checked
from .placement import rotation_to_z


@dataclass(frozen=True)
class PinOptions:
    """Pin sizing. ``clearance_mm`` is radial play between pin and hole."""

    clearance_mm: float = 0.15
    wall_mm: float = 1.8
    min_diameter_mm: float = 3.0
    max_diameter_mm: float = 8.0
    max_depth_mm: float = 8.0
    axial_gap_mm: float = 0.3
    ceiling_angle_deg: float = 55.0  # cone of a hole opening at the bed, from the horizontal
    vertical_tol_deg: float = 2.0  # a hole opening at the bed must be this close to vertical
    open_up_tilt_deg: float = 20.0  # an upward-opening hole may lean this much (walls >= 70 deg)
    segments: int = 32


@dataclass(frozen=True)
class Connector:
    """One pin between parts ``a`` and ``b`` (input frame; ``axis`` points from ``a`` into ``b``)."""

    a: int
    b: int
    point: np.ndarray
    axis: np.ndarray
    diameter_mm: float
    hole_diameter_mm: float
    depth_a_mm: float
    depth_b_mm: float
    tip_a: bool
    tip_b: bool
    pin_length_mm: float

    def summary(self) -> dict:
        return {"between": [self.a, self.b], "point": self.point.tolist(), "axis": self.axis.tolist(),
                "diameter_mm": self.diameter_mm, "hole_diameter_mm": self.hole_diameter_mm,
                "depth_mm": [self.depth_a_mm, self.depth_b_mm], "pin_length_mm": self.pin_length_mm}


def plan_connectors(solids: list[Manifold], interfaces: list[list[dict]], meshes: list[trimesh.Trimesh],
                    transforms: list[np.ndarray], *, options: PinOptions) -> tuple[list[Connector], list[dict]]:
    """Choose pin positions for every interface (each pair once).

    solids / meshes : the parts in the input frame (manifold and trimesh of the same solid)
    interfaces : per part, ``{other, normal, point, faces, ...}`` from :func:`cutting.measure_interfaces`
    transforms : per part (4, 4) input -> print frame
    returns : (connectors, skipped) where skipped lists ``{between, reason}``
    """
    conns: list[Connector] = []
    skipped: list[dict] = []
    for a, faces_a in enumerate(interfaces):
        for face in faces_a:
            b = int(face["other"])
            if b <= a:
                continue
            n = np.asarray(face["normal"], dtype=np.float64)
            why, tips = _orientation_ok(a, b, n, np.asarray(face["point"]), meshes, transforms, options)
            if why:
                skipped.append({"between": [a, b], "reason": why})
                continue
            spots, diameter = _pin_spots(face["contact"], face["frame"], options)
            if not spots:
                skipped.append({"between": [a, b], "reason": "interface too small for a pin"})
                continue
            hole_r = diameter / 2 + options.clearance_mm
            tip_h = [hole_r * np.tan(np.radians(options.ceiling_angle_deg)) if t else 0.0 for t in tips]
            for p in spots:
                da = _depth(solids[a], meshes[a], p, -n, hole_r + options.wall_mm) - options.wall_mm - tip_h[0]
                db = _depth(solids[b], meshes[b], p, n, hole_r + options.wall_mm) - options.wall_mm - tip_h[1]
                da, db = min(da, options.max_depth_mm), min(db, options.max_depth_mm)
                if min(da, db) < max(2.0, 0.75 * diameter):
                    skipped.append({"between": [a, b], "reason": "parts too thin behind the interface for a pin"})
                    continue
                conns.append(Connector(a, b, p, n, diameter, 2 * hole_r, float(da), float(db), tips[0], tips[1],
                                       float(da + db - 2 * options.axial_gap_mm)))
    return conns, skipped


def _orientation_ok(a, b, n, point, meshes, transforms, options):
    """'' and (tip_a, tip_b) when a straight hole works in both parts' print orientation."""
    cos_tol = np.cos(np.radians(options.vertical_tol_deg))
    cos_up = np.cos(np.radians(options.open_up_tilt_deg))
    tips = []
    for part, outward in ((a, n), (b, -n)):
        t = transforms[part]
        axis_z = float((t[:3, :3] @ outward)[2])
        if axis_z >= cos_up:
            tips.append(False)  # the part's top: hole opens upward
            continue
        if axis_z <= -cos_tol:
            z = float((t[:3, :3] @ point + t[:3, 3])[2])
            size = float(np.ptp(meshes[part].vertices @ t[:3, :3].T, axis=0).max())
            if z <= 1e-3 * size + 0.05:
                tips.append(True)  # the part's base on the bed: hole opens at the bed
                continue
            return f"interface faces down above the bed in part {part + 1}", None
        return f"interface not horizontal in part {part + 1}'s print orientation", None
    return "", tuple(tips)


def _pin_spots(contact, frame: np.ndarray, options: PinOptions):
    """Pin centres (input frame) on an interface's contact region and the pin diameter; ([], 0) if none fits.

    contact : shapely geometry in the plane coordinates of ``frame`` (rows e1, e2, origin; see
        :func:`slicerplug.parts.interfaces.plane_frame`)
    """
    e1, e2, origin = frame
    region = contact.buffer(0)
    if region.is_empty:
        return [], 0.0
    if region.geom_type != "Polygon":
        region = max(getattr(region, "geoms", [region]), key=lambda g: g.area)
    circle = shapely.maximum_inscribed_circle(region, 0.05)
    centre = np.asarray(circle.coords[0])
    rho = float(circle.length)
    room = rho - options.wall_mm - options.clearance_mm
    diameter = float(np.floor(np.clip(room, 0, options.max_diameter_mm) * 2) / 2)
    if diameter < options.min_diameter_mm:
        return [], 0.0
    spots = [centre]
    allowed = region.buffer(-(diameter / 2 + options.clearance_mm + options.wall_mm + 0.5))
    if not allowed.is_empty:
        pts = np.asarray(shapely.get_coordinates(allowed.boundary))
        if len(pts):
            far = pts[np.argmax(np.linalg.norm(pts - centre, axis=1))]
            if np.linalg.norm(far - centre) >= 3 * diameter:
                spots.append(far)
    return [origin + s[0] * e1 + s[1] * e2 for s in spots], diameter


def _depth(solid: Manifold, mesh: trimesh.Trimesh, p: np.ndarray, direction: np.ndarray, rim_mm: float) -> float:
    """Material thickness behind point ``p`` along ``direction`` (min over the centre and a rim)."""
    d = direction / np.linalg.norm(direction)
    e1 = np.cross(d, [1.0, 0.0, 0.0] if abs(d[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(d, e1)
    length = float(np.ptp(mesh.vertices, axis=0).max()) * 2 + 1.0
    best = np.inf
    for ang in (None, 0.0, 0.5 * np.pi, np.pi, 1.5 * np.pi):
        q = p if ang is None else p + rim_mm * (np.cos(ang) * e1 + np.sin(ang) * e2)
        start = q + 1e-4 * length * d
        hits = solid.ray_cast(tuple(start), tuple(start + length * d))
        if not hits:
            return 0.0  # the rim pokes out of the part
        best = min(best, hits[0].distance * length)
    return float(best)


def _oriented(m: Manifold, point: np.ndarray, direction: np.ndarray) -> Manifold:
    rot = rotation_to_z(direction).T  # maps +z onto direction
    mat = np.concatenate([rot, np.asarray(point, float).reshape(3, 1)], axis=1)
    return m.transform(mat)


def hole_solid(conn: Connector, part: int, *, options: PinOptions) -> Manifold:
    """The cutter for ``conn``'s hole in ``part`` (input frame)."""
    if part == conn.a:
        direction, depth, tip = -conn.axis, conn.depth_a_mm, conn.tip_a
    else:
        direction, depth, tip = conn.axis, conn.depth_b_mm, conn.tip_b
    r = conn.hole_diameter_mm / 2
    over = 0.5
    body = Manifold.cylinder(depth + over, r, r, options.segments).translate((0, 0, -over))
    if tip:
        cone_h = r * np.tan(np.radians(options.ceiling_angle_deg))
        cone = Manifold.cylinder(cone_h, r, 0.0, options.segments).translate((0, 0, depth))
        body = checked(body + cone, "pin hole shape")
    return checked(_oriented(body, conn.point, direction), "pin hole placement")


def drill(solid: Manifold, conns: list[Connector], part: int, *, options: PinOptions) -> Manifold:
    """``solid`` minus the holes of every connector touching ``part``."""
    cutters = [hole_solid(c, part, options=options) for c in conns if part in (c.a, c.b)]
    return mf.difference(solid, cutters, step=f"drilling pin holes in part {part + 1}")


def pin_solid(conn: Connector, *, options: PinOptions) -> Manifold:
    """The pin, standing on z = 0 with a chamfered top."""
    r = conn.diameter_mm / 2
    length = conn.pin_length_mm
    c = min(0.5, 0.25 * r)
    body = Manifold.cylinder(length - c, r, r, options.segments)
    top = Manifold.cylinder(c, r, r - c, options.segments).translate((0, 0, length - c))
    return checked(body + top, "pin shape")
