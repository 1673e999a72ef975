"""Base-down orientation of parts and their layout on the printer bed.

A part is rotated so its up-vector becomes +z and translated so its lowest point is on z = 0. When
one of the part's flat faces (a cut interface or a flat face of the original surface) is within a
few degrees of facing straight down, the up-vector is snapped to that face's exact normal so the face
lies flat on the bed. Parts are then turned about z to their minimum-area footprint and packed onto
one or more beds with a shelf packer.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh
from costmodel.mesh.cost import rotation_to_z  # the one rotation helper (costmodel is the lower layer)


@dataclass(frozen=True)
class Slot:
    """Where a part goes: ``plate`` index, footprint centre ``(x, y)`` on that bed, ``fits`` the bed."""

    plate: int
    x_mm: float
    y_mm: float
    fits: bool


def refine_up(mesh: trimesh.Trimesh, up: np.ndarray, interfaces: list[dict], *, max_angle_deg: float = 10.0,
              min_area_share: float = 0.02) -> tuple[np.ndarray, str]:
    """Snap ``up`` to the exact normal of the part's base face when one is within ``max_angle_deg``.

    A face qualifies when, with the snapped up-vector, no vertex of the part lies below it (so it
    rests flat on the bed). Cut interfaces are tried first (largest first), then the flattest
    bottom region of the original surface.

    mesh : the part in the input frame
    up : (3,) the decomposition's up-vector (input frame)
    interfaces : the part's interfaces (``normal`` points out of the part; ``faces`` index ``mesh``)
    returns : (refined up (3,), source) with source ``"interface:<other>"``, ``"surface"`` or ``"input"``
    """
    u = np.asarray(up, dtype=np.float64)
    u = u / np.linalg.norm(u)
    cos_max = np.cos(np.radians(max_angle_deg))
    size = float(np.linalg.norm(np.ptp(mesh.vertices, axis=0))) or 1.0
    tol = 1e-5 * size

    def rests_flat(n: np.ndarray, point: np.ndarray) -> bool:
        # with up = -n the face's plane must be the lowest level of the part
        return float((mesh.vertices @ -n).min()) >= float(point @ -n) - tol

    for face in sorted(interfaces, key=lambda f: -f["area_mm2"]):
        n = np.asarray(face["normal"], dtype=np.float64)
        n = n / np.linalg.norm(n)
        if -(n @ u) >= cos_max and rests_flat(n, np.asarray(face["point"])):
            return -n, f"interface:{face['other']}"
    fn = mesh.face_normals
    cand = np.flatnonzero(-(fn @ u) >= cos_max)
    if len(cand):
        # the candidate face reaching lowest along u defines the plane; gather its coplanar faces
        low = cand[np.argmin((mesh.vertices[mesh.faces[cand]] @ u).min(axis=1))]
        n0, p0 = fn[low], mesh.triangles_center[low]
        tri = mesh.vertices[mesh.faces[cand]]
        flat = cand[(np.abs((tri - p0) @ n0).max(axis=1) <= tol) & (fn[cand] @ n0 > 1 - 1e-9)]
        area = mesh.area_faces[flat]
        if area.sum() >= min_area_share * mesh.area:
            n = (fn[flat] * area[:, None]).sum(axis=0)
            n /= np.linalg.norm(n)
            if rests_flat(n, p0):
                return -n, "surface"
    return u, "input"


def base_down_transform(mesh: trimesh.Trimesh, up: np.ndarray, *, centre_xy: tuple[float, float] = (0.0, 0.0)) -> np.ndarray:
    """The 4x4 rigid transform putting ``mesh`` base-down: ``up`` -> +z, min z = 0, footprint turned
    to its minimum-area rectangle and centred at ``centre_xy``.
    """
    rot = rotation_to_z(up)
    verts = mesh.vertices @ rot.T
    hull_xy = verts[:, :2]
    try:
        t2d, _ = trimesh.bounds.oriented_bounds_2D(hull_xy)
        spin = np.asarray(t2d)[:2, :2]
        if np.linalg.det(spin) < 0:
            spin = spin @ np.diag([1.0, -1.0])
    except (ValueError, IndexError, np.linalg.LinAlgError):  # degenerate footprint
        spin = np.eye(2)
    rz = np.eye(3)
    rz[:2, :2] = spin
    full = rz @ rot
    verts = mesh.vertices @ full.T
    ext = verts.max(axis=0) - verts.min(axis=0)
    if ext[1] > ext[0]:  # long side along x
        quarter = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
        full = quarter @ full
        verts = mesh.vertices @ full.T
    lo, hi = verts.min(axis=0), verts.max(axis=0)
    shift = np.array([centre_xy[0] - 0.5 * (lo[0] + hi[0]), centre_xy[1] - 0.5 * (lo[1] + hi[1]), -lo[2]])
    out = np.eye(4)
    out[:3, :3] = full
    out[:3, 3] = shift
    return out


def pack(sizes_xy: np.ndarray, *, bed_x_mm: float, bed_y_mm: float, gap_mm: float = 5.0) -> list[Slot]:
    """Shelf-pack rectangles onto as many beds as needed, biggest first.

    sizes_xy : (n, 2) footprint extents (x, y) in mm
    returns : one :class:`Slot` per rectangle (in input order); a rectangle larger than the bed gets
        a bed of its own, centred, with ``fits=False``
    """
    sizes = np.asarray(sizes_xy, dtype=np.float64).reshape(-1, 2)
    order = np.argsort(-sizes[:, 1], kind="stable")
    slots: list[Slot | None] = [None] * len(sizes)
    plates: list[dict] = []  # each: {"y": shelf base, "x": cursor, "h": shelf height}
    for i in order:
        w, h = sizes[i]
        if w > bed_x_mm - 2 * gap_mm + 1e-9 or h > bed_y_mm - 2 * gap_mm + 1e-9:
            fits = w <= bed_x_mm and h <= bed_y_mm
            plates.append({"y": bed_y_mm, "x": bed_x_mm, "h": 0.0, "full": True})
            slots[i] = Slot(len(plates) - 1, bed_x_mm / 2, bed_y_mm / 2, fits)
            continue
        placed = False
        for pi, pl in enumerate(plates):
            if pl.get("full"):
                continue
            if pl["x"] + w <= bed_x_mm - gap_mm + 1e-9 and pl["y"] + h <= bed_y_mm - gap_mm + 1e-9:
                slots[i] = Slot(pi, pl["x"] + w / 2, pl["y"] + h / 2, True)
                pl["x"] += w + gap_mm
                pl["h"] = max(pl["h"], h)
                placed = True
                break
            # new shelf on this plate
            ny = pl["y"] + pl["h"] + gap_mm
            if pl["h"] > 0 and gap_mm + w <= bed_x_mm - gap_mm + 1e-9 and ny + h <= bed_y_mm - gap_mm + 1e-9:
                pl["y"], pl["x"], pl["h"] = ny, gap_mm + w + gap_mm, h
                slots[i] = Slot(pi, gap_mm + w / 2, ny + h / 2, True)
                placed = True
                break
        if not placed:
            plates.append({"y": gap_mm, "x": gap_mm + w + gap_mm, "h": h})
            slots[i] = Slot(len(plates) - 1, gap_mm + w / 2, gap_mm + h / 2, True)
    return [s for s in slots if s is not None]
