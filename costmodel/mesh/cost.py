"""What printing a mesh costs: :func:`estimate` (one mesh, one or the best orientation) and
:func:`compare` (a whole model against its parts, the real support saving).

``up`` is always a direction in the mesh's own (input) frame that ends up printed as +z. The mesh is
rotated so, dropped onto the bed (min z = 0) and sliced by :mod:`costmodel.mesh.slicer`; support comes from
:mod:`costmodel.mesh.support`, model material and time from :mod:`costmodel.mesh.material`.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from costmodel.errors import MeshError
from costmodel.mesh.material import model_material, print_time
from costmodel.profiles.loader import load_profile
from costmodel.profiles.schema import PrinterProfile
from costmodel.mesh.slicer import contour_stats, layer_heights, rasterize_layers
from costmodel.mesh.support import estimate_support

PIXEL_MM = 0.25  # raster pitch (mm); grown for huge objects so the raster stays under VOXEL_BUDGET
VOXEL_BUDGET = 16_000_000
AXES = ((0.0, 0.0, 1.0), (0.0, 0.0, -1.0), (1.0, 0.0, 0.0), (-1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, -1.0, 0.0))


@dataclass(frozen=True)
class PrintCost:
    """Cost of printing one mesh in one orientation. Per-layer arrays are (n_layers,)."""

    up: tuple[float, float, float]
    profile: str
    height_mm: float
    layers: int
    support_volume_mm3: float
    support_filament_mm: float
    support_interface_volume_mm3: float
    support_footprint_mm2: float
    support_contact_area_mm2: float
    model_volume_mm3: float
    model_filament_mm: float
    filament_mm: float
    mass_g: float
    support_mass_g: float
    cost: float
    time_s: float
    layer_z_mm: np.ndarray = field(repr=False)
    layer_support_area_mm2: np.ndarray = field(repr=False)
    layer_support_volume_mm3: np.ndarray = field(repr=False)
    layer_model_volume_mm3: np.ndarray = field(repr=False)
    layer_time_s: np.ndarray = field(repr=False)
    candidates: tuple = ()  # ((up, support_volume_mm3, time_s), ...) when the orientation was chosen

    def to_dict(self, *, layers: bool = True) -> dict:
        d = {k: getattr(self, k) for k in (
            "profile", "height_mm", "layers", "support_volume_mm3", "support_filament_mm",
            "support_interface_volume_mm3", "support_footprint_mm2", "support_contact_area_mm2",
            "model_volume_mm3", "model_filament_mm", "filament_mm", "mass_g", "support_mass_g", "cost", "time_s")}
        d = {k: (float(v) if isinstance(v, (float, np.floating)) else v) for k, v in d.items()}
        d["up"] = [float(x) for x in self.up]
        if self.candidates:
            d["candidates"] = [{"up": [float(x) for x in u], "support_volume_mm3": float(s), "time_s": float(t)}
                               for u, s, t in self.candidates]
        if layers:
            d["layer_z_mm"] = self.layer_z_mm.round(4).tolist()
            d["layer_support_area_mm2"] = self.layer_support_area_mm2.round(3).tolist()
            d["layer_support_volume_mm3"] = self.layer_support_volume_mm3.round(4).tolist()
            d["layer_model_volume_mm3"] = self.layer_model_volume_mm3.round(4).tolist()
            d["layer_time_s"] = self.layer_time_s.round(3).tolist()
        return d


@dataclass(frozen=True)
class Comparison:
    """Whole model vs its parts (each printed in its own print frame)."""

    whole: PrintCost
    parts: tuple[PrintCost, ...]
    parts_support_volume_mm3: float
    parts_support_filament_mm: float
    parts_filament_mm: float
    parts_mass_g: float
    parts_cost: float
    parts_time_s: float
    saving: float  # 1 - support(parts) / support(whole); 0 when the whole needs no support

    def to_dict(self) -> dict:
        return {
            "whole": self.whole.to_dict(layers=False),
            "parts": [p.to_dict(layers=False) for p in self.parts],
            "totals": {"support_volume_mm3": self.parts_support_volume_mm3,
                       "support_filament_mm": self.parts_support_filament_mm,
                       "filament_mm": self.parts_filament_mm, "mass_g": self.parts_mass_g,
                       "cost": self.parts_cost, "time_s": self.parts_time_s},
            "saving": self.saving,
        }


def _as_profile(profile) -> PrinterProfile:
    return load_profile(profile)  # a PrinterProfile passes through unchanged


def _mesh_arrays(mesh):
    try:
        v = np.asarray(mesh.vertices, dtype=np.float64)
        f = np.asarray(mesh.faces, dtype=np.int64)
    except AttributeError:
        raise MeshError(f"expected a triangle mesh (trimesh.Trimesh), got {type(mesh).__name__}") from None
    if v.ndim != 2 or v.shape[1] != 3 or len(v) == 0 or f.ndim != 2 or f.shape[1] != 3 or len(f) == 0:
        raise MeshError("mesh is empty or not a triangle mesh")
    if not np.isfinite(v).all():
        raise MeshError("mesh has NaN or infinite vertex coordinates")
    return v, f


def rotation_to_z(up) -> np.ndarray:
    """(3, 3) rotation taking unit vector ``up`` to +z (the minimal rotation; a half turn about x for -z)."""
    u = np.asarray(up, dtype=np.float64).reshape(3)
    n = np.linalg.norm(u)
    if not np.isfinite(n) or n == 0:
        raise ValueError(f"up must be a non-zero 3-vector, got {up!r}")
    u = u / n
    z = np.array([0.0, 0.0, 1.0])
    c = float(u @ z)
    if c > 1 - 1e-12:
        return np.eye(3)
    if c < -1 + 1e-12:
        return np.diag([1.0, -1.0, -1.0])
    axis = np.cross(u, z)
    s = np.linalg.norm(axis)
    k = axis / s
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + s * kx + (1 - c) * (kx @ kx)


def candidate_orientations(mesh) -> list[tuple[float, float, float]]:
    """Up-vectors tried when ``estimate(..., up=None)``: the 6 axis directions, then the directions that
    rest the object on each of its (up to) 4 largest convex-hull faces, deduplicated within 5 degrees."""
    v, f = _mesh_arrays(mesh)
    out = [np.array(a) for a in AXES]
    try:
        from scipy.spatial import ConvexHull

        hull = ConvexHull(v)
        eq = hull.equations  # outward normals n, offset
        tri = v[hull.simplices]
        area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
        # merge coplanar hull triangles by normal
        keys = np.round(eq[:, :3], 3)
        uniq, inv = np.unique(keys, axis=0, return_inverse=True)
        tot = np.bincount(inv.ravel(), weights=area, minlength=len(uniq))
        for i in np.argsort(-tot)[:4]:
            n = uniq[i] / np.linalg.norm(uniq[i])
            out.append(-n)  # resting on this face: its outward normal points down
    except Exception:  # noqa: BLE001 - degenerate (flat) hulls: axes only
        pass
    kept: list[np.ndarray] = []
    for u in out:
        if all(float(u @ k) < np.cos(np.radians(5)) for k in kept):
            kept.append(u)
    return [tuple(float(x) for x in u) for u in kept]


def place(vertices: np.ndarray, up) -> np.ndarray:
    """Vertices rotated so ``up`` is +z and dropped on the bed (min z = 0), centred in x, y."""
    rv = vertices @ rotation_to_z(up).T
    lo, hi = rv.min(axis=0), rv.max(axis=0)
    shift = -0.5 * (lo + hi)
    shift[2] = -lo[2]
    return rv + shift


def estimate(mesh, profile=None, *, up=None) -> PrintCost:
    """Print cost of ``mesh`` (trimesh.Trimesh, mm) with ``profile`` (PrinterProfile, name or path).

    ``up`` : input-frame direction printed as +z; None = the best of :func:`candidate_orientations`
    (least support volume, then least time), reported in ``PrintCost.up`` and ``.candidates``.
    """
    v, f = _mesh_arrays(mesh)
    prof = _as_profile(profile)
    if up is not None:
        return _estimate_impl(v, f, prof, tuple(float(x) for x in np.asarray(up, dtype=float).reshape(3)))
    results = [_estimate_impl(v, f, prof, u) for u in candidate_orientations(mesh)]
    best = min(results, key=lambda r: (round(r.support_volume_mm3, 3), r.time_s))
    cands = tuple((r.up, r.support_volume_mm3, r.time_s) for r in results)
    return dataclasses.replace(best, candidates=cands)


def support_volume(mesh, profile=None, *, up, pixel_mm: float | None = None) -> float:
    """Support plastic (mm³) of ``mesh`` printed along ``up`` (input frame): exactly
    ``estimate(mesh, profile, up=up).support_volume_mm3``, without the model material and the time
    (about 30 % of an estimate), for searches that compare many orientations or cuts by support first.

    pixel_mm : a coarser raster pitch than :data:`PIXEL_MM` (never finer than the estimate's own) for a
        faster, rougher answer; None: the estimate's."""
    v, f = _mesh_arrays(mesh)
    prof = _as_profile(profile)
    if pixel_mm is not None and not (np.isfinite(pixel_mm) and pixel_mm > 0):
        raise ValueError(f"pixel_mm must be a positive number of mm, got {pixel_mm!r}")
    raster = _layers(v, f, prof, tuple(float(x) for x in np.asarray(up, dtype=float).reshape(3)),
                     pixel_mm=pixel_mm)[4]
    return float(estimate_support(raster, prof).total_volume_mm3)


def _layers(v, f, prof: PrinterProfile, up, *, pixel_mm: float | None = None):
    """(unit up, placed vertices, layer tops, layer mids, LayerRaster) of one orientation (``pixel_mm``: a
    coarser pitch, see :func:`support_volume`)."""
    norm = float(np.linalg.norm(up))
    if not np.isfinite(norm) or norm == 0:
        raise ValueError(f"up must be a non-zero 3-vector, got {up!r}")
    up = tuple(float(x) / norm for x in up)
    pv = place(v, up)
    height = float(pv[:, 2].max())
    if height <= 0:
        raise MeshError("mesh is flat (zero height in this orientation)")
    top, mid, th = layer_heights(height, layer_height_mm=prof.layer_height_mm,
                                 first_layer_height_mm=prof.first_layer_height_mm)
    ext = np.ptp(pv[:, :2], axis=0) + 4 * PIXEL_MM
    pixel = max(PIXEL_MM, float(np.sqrt(ext[0] * ext[1] * len(mid) / VOXEL_BUDGET)), pixel_mm or 0.0)
    raster = rasterize_layers(pv, f, mid, pixel_mm=pixel, threshold_deg=prof.effective_threshold_deg, thickness=th)
    return up, pv, top, mid, raster


def _estimate_impl(v, f, prof: PrinterProfile, up) -> PrintCost:
    up, pv, top, mid, raster = _layers(v, f, prof, up)
    height = float(pv[:, 2].max())
    contour, _area = contour_stats(pv, f, mid)
    sup = estimate_support(raster, prof)
    mat = model_material(raster, contour, prof)
    t_layer = print_time(mat, sup, raster, prof)
    fil_area = prof.filament_area_mm2
    model_vol = mat.total_volume_mm3
    sup_vol = sup.total_volume_mm3
    g_per_mm3 = prof.filament_density_g_cm3 / 1000.0
    mass = (model_vol + sup_vol) * g_per_mm3
    iface_vol = float(sup.interface_volume_mm3.sum())
    return PrintCost(
        up=up, profile=prof.name, height_mm=height, layers=len(mid),
        support_volume_mm3=sup_vol, support_filament_mm=sup_vol / fil_area,
        support_interface_volume_mm3=iface_vol, support_footprint_mm2=sup.footprint_mm2,
        support_contact_area_mm2=sup.contact_area_mm2,
        model_volume_mm3=model_vol, model_filament_mm=model_vol / fil_area,
        filament_mm=(model_vol + sup_vol) / fil_area, mass_g=mass, support_mass_g=sup_vol * g_per_mm3,
        cost=mass / 1000.0 * prof.filament_cost_per_kg, time_s=float(t_layer.sum()),
        layer_z_mm=top, layer_support_area_mm2=sup.area_mm2, layer_support_volume_mm3=sup.volume_mm3,
        layer_model_volume_mm3=mat.volume_mm3, layer_time_s=t_layer,
    )


def compare(whole, parts, profile=None, *, whole_up=None) -> Comparison:
    """Whole mesh (best orientation unless ``whole_up``) vs ``parts`` already in their print frames (+z up).

    saving = 1 - support(parts) / support(whole), on support plastic volume (0 if the whole needs none).
    """
    prof = _as_profile(profile)
    parts = list(parts)
    if not parts:
        raise ValueError("compare needs at least one part")
    w = estimate(whole, prof, up=whole_up)
    return combine(w, [estimate(p, prof, up=(0.0, 0.0, 1.0)) for p in parts])


def combine(whole: PrintCost, parts) -> Comparison:
    """The :class:`Comparison` of an already costed whole and already costed parts (sequence of
    :class:`PrintCost`): totals summed over the parts, saving on support plastic volume as in :func:`compare`."""
    pc = tuple(parts)
    if not pc:
        raise ValueError("combine needs at least one part")
    s_parts = float(sum(p.support_volume_mm3 for p in pc))
    saving = 1.0 - s_parts / whole.support_volume_mm3 if whole.support_volume_mm3 > 0 else 0.0
    return Comparison(
        whole=whole, parts=pc, parts_support_volume_mm3=s_parts,
        parts_support_filament_mm=float(sum(p.support_filament_mm for p in pc)),
        parts_filament_mm=float(sum(p.filament_mm for p in pc)), parts_mass_g=float(sum(p.mass_g for p in pc)),
        parts_cost=float(sum(p.cost for p in pc)), parts_time_s=float(sum(p.time_s for p in pc)), saving=saving)
