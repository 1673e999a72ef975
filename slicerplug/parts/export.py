"""Export a 3D decomposition as printable parts: exact planar cuts, base-down STL files, a 3MF plate.

The input is the ``labels.npz`` contract (DESIGN.md): a voxel label grid over the input mesh plus one
up-vector per part. The steps, each in its own module:

1. :mod:`slicerplug.parts.cutting` cuts the *input mesh* (not the voxels) with manifold3d along one
   best-fit plane per boundary patch, so every interface is flat and the original surface is kept;
2. :mod:`slicerplug.parts.placement` snaps each up-vector to the part's base face and turns the part
   base-down (lowest point on z = 0), then packs all parts onto the profile's bed;
3. :mod:`slicerplug.parts.connectors` drills matching pin holes where both parts allow a straight,
   support-free hole, and makes the pins;
4. :mod:`slicerplug.parts.threemf` writes the plate(s).

Files: ``part_NN.stl`` (binary, print frame, footprint centred on the bed), ``pin_NN.stl``,
``plate.3mf`` (and ``plate_02.3mf`` ... when one bed is not enough). Every file is written atomically.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import trimesh

from costmodel.options import Choice
from costmodel.profiles import PrinterProfile

from .connectors import PinOptions, drill, pin_solid, plan_connectors
from .cutting import cut_along_labels, to_trimesh
from ..errors import ExportError
from ..fileio import atomic_write_bytes
from .placement import base_down_transform, pack, refine_up
from ..progress import Silent
from .threemf import PlateObject, plate_3mf_bytes

DEFAULT_CLEARANCE_MM = 0.15


_NO_VOLUME = "no volume left after the planar cuts (its voxels went to neighbouring parts)"


def _missing_reason(label: int, counts: np.ndarray, patches: list) -> str:
    """Why a label got no part: an island of the label grid (no voxel face shared with another part, so
    no cut plane can separate it; e.g. a 1-voxel part of a BSP cover on a thin feature), or swallowed."""
    if not any(label in (p.a, p.b) for p in patches):
        n = int(counts[label]) if label < len(counts) else 0
        return (f"no volume after the planar cuts: its {n} voxel{'s share' if n != 1 else ' shares'} no face with another "
                f"part's (an island of the label grid), so no cut plane separates it from the part around it")
    return _NO_VOLUME


class ConnectorKind(Choice):
    PINS = "pins"
    NONE = "none"


@dataclass
class ExportedPart:
    """One exported part. ``to_print_frame`` (4x4 nested list) maps input coordinates to ``file``'s."""

    index: int
    file: str
    to_print_frame: list
    volume_mm3: float
    interfaces: list
    mesh: trimesh.Trimesh = field(repr=False)
    up: list = field(default_factory=list)
    up_source: str = "input"
    connectors: list = field(default_factory=list)
    plate: str = ""
    fits_bed: bool = True

    def summary(self) -> dict:
        """The part's fields for ``summary.json`` (everything but the mesh)."""
        return {"file": self.file, "to_print_frame": self.to_print_frame, "volume_mm3": self.volume_mm3,
                "up": self.up, "up_source": self.up_source, "interfaces": self.interfaces,
                "connectors": self.connectors, "plate": self.plate, "fits_bed": self.fits_bed}


@dataclass
class ExportedPin:
    file: str
    between: list
    diameter_mm: float
    length_mm: float
    mesh: trimesh.Trimesh = field(repr=False)


@dataclass
class ExportResult:
    parts: list[ExportedPart]
    pins: list[ExportedPin]
    plates: list[str]
    skipped_connectors: list[dict]
    warnings: list[str]
    stats: dict
    n_labels: int = 0
    missing: dict = field(default_factory=dict)  # label -> why it got no part

    def summary(self) -> dict:
        """The export fields for summary.json; ``parts`` has one entry per label, in label order (a
        label that got no volume from the cuts has ``file: null`` and a ``missing`` reason)."""
        by_index = {p.index: p.summary() for p in self.parts}
        n = max(self.n_labels, max(by_index, default=-1) + 1)
        parts = [by_index.get(i, {"file": None, "volume_mm3": 0.0, "missing": self.missing.get(i, _NO_VOLUME)})
                 for i in range(n)]
        return {"parts": parts,
                "pins": [{"file": p.file, "between": p.between, "diameter_mm": p.diameter_mm,
                          "length_mm": p.length_mm} for p in self.pins],
                "plates": self.plates, "skipped_connectors": self.skipped_connectors,
                "warnings": self.warnings, "stats": self.stats}


def export_parts(mesh: trimesh.Trimesh, labels: np.ndarray, origin: np.ndarray, pitch: float, ups: np.ndarray,
                 out_dir: Path | None, *, connectors: str = "pins", profile: PrinterProfile | None = None,
                 plate: bool = True) -> list[ExportedPart]:
    """Cut ``mesh`` along ``labels`` and write the parts; see :func:`export_all` (this returns its parts)."""
    return export_all(mesh, labels, origin, pitch, ups, out_dir, connectors=connectors, profile=profile,
                      plate=plate).parts


def export_all(mesh: trimesh.Trimesh, labels: np.ndarray, origin: np.ndarray, pitch: float, ups: np.ndarray,
               out_dir: Path | None, *, connectors: str = "pins", profile: PrinterProfile | None = None,
               plate: bool = True, clearance_mm: float | None = None, as_written: bool = True,
               reporter=None) -> ExportResult:
    """Cut, orient, connect and write every part of a labelled mesh.

    mesh : closed input mesh (input frame, mm)
    labels : (nx, ny, nz) int, -1 outside else the part index; voxel (i, j, k) centred at
        ``origin + pitch * (i, j, k)``
    origin : (3,) float; pitch : float > 0
    ups : (k, 3) float, per part up-vector in the input frame (k > labels.max())
    out_dir : folder for ``part_NN.stl``, ``pin_NN.stl``, ``plate*.3mf``; ``None`` writes nothing
        (the parts are only returned, e.g. to cost an alternative)
    connectors : ``"pins"`` or ``"none"``
    clearance_mm : radial pin clearance; default the profile's ``connector_clearance_mm`` if it has
        one, else 0.15 mm
    as_written : each part as an STL will hold it (closed in single precision by :func:`_as_written`,
        edges collapsed within at most 10 µm where float32 would fold them). False keeps the cut's
        double-precision parts, for callers that cost them and write nothing (the ranking; on the
        cycloidal drive the closing attempts were 15 of its 45 s end to end); a written part differs from
        its costed one only where the closing collapsed edges.
    """
    if not isinstance(mesh, trimesh.Trimesh):
        raise TypeError(f"mesh must be a trimesh.Trimesh, got {type(mesh).__name__}")
    labels = np.asarray(labels)
    if labels.ndim != 3 or not np.issubdtype(labels.dtype, np.integer):
        raise ValueError(f"labels must be an integer (nx, ny, nz) grid, got {labels.dtype} {labels.shape}")
    origin = np.asarray(origin, dtype=np.float64).reshape(-1)
    if origin.shape != (3,) or not np.isfinite(origin).all():
        raise ValueError(f"origin must be 3 finite numbers, got {origin}")
    if not (np.isfinite(pitch) and pitch > 0):
        raise ValueError(f"pitch must be > 0, got {pitch}")
    k = int(labels.max()) + 1 if labels.size else 0
    if k <= 0:
        raise ExportError("the label grid has no labelled voxel")
    ups = np.asarray(ups, dtype=np.float64).reshape(-1, 3)
    if len(ups) < k:
        raise ValueError(f"ups has {len(ups)} rows but the labels use {k} parts")
    norms = np.linalg.norm(ups[:k], axis=1)
    if not np.all(norms > 1e-12):
        raise ValueError("every up-vector must be non-zero")
    kind = ConnectorKind.parse(connectors, what="connectors")
    profile = profile or PrinterProfile()
    if clearance_mm is None:
        clearance_mm = float(getattr(profile, "connector_clearance_mm", DEFAULT_CLEARANCE_MM))
    if clearance_mm < 0:
        raise ValueError(f"clearance_mm must be >= 0, got {clearance_mm}")
    return _export_impl(mesh, labels, origin, float(pitch), ups[:k] / norms[:, None],
                        None if out_dir is None else Path(out_dir), kind,
                        profile, plate, clearance_mm, as_written, reporter or Silent())


def _export_impl(mesh, labels, origin, pitch, ups, out_dir, kind, profile, plate, clearance_mm, as_written,
                 rep) -> ExportResult:
    import time

    t0 = time.perf_counter()
    warnings: list[str] = []
    rep.stage("cutting")
    cut = cut_along_labels(mesh, labels, origin, pitch, ups=ups)
    total = float(abs(mesh.volume))
    solids = cut.manifolds
    keep = [i for i, m in enumerate(cut.meshes) if len(m.faces)]
    counts = np.bincount(labels[labels >= 0].ravel(), minlength=len(cut.meshes))
    missing = {i: _missing_reason(i, counts, cut.patches) for i in range(len(cut.meshes)) if i not in keep}
    for i, why in missing.items():
        if why is _NO_VOLUME:
            warnings.append(f"part {i + 1} got no volume from the cuts (its voxels went to neighbours)")
        else:
            warnings.append(f"part {i + 1} got {why}")
    t_cut = time.perf_counter()
    kept_meshes = [cut.meshes[i] for i in keep]
    # interfaces measured on the final parts (indices into all labels)
    interfaces = [[f for f in cut.interfaces[i]] for i in keep]
    rep.stage("placing")
    centre = (profile.bed_x_mm / 2, profile.bed_y_mm / 2)
    refined, transforms = [], []
    for j, i in enumerate(keep):
        up, source = refine_up(kept_meshes[j], ups[i], interfaces[j])
        refined.append((up, source))
        transforms.append(base_down_transform(kept_meshes[j], up, centre_xy=centre))
    conns, skipped = [], []
    if kind is ConnectorKind.PINS and len(keep) > 1:
        rep.stage("connectors")
        local = [[{**f, "other": keep.index(f["other"])} for f in fl] for fl in interfaces]
        opts = PinOptions(clearance_mm=clearance_mm)
        conns, skipped = plan_connectors([solids[i] for i in keep], local, kept_meshes, transforms, options=opts)
        for j in range(len(keep)):
            if any(j in (c.a, c.b) for c in conns):
                drilled = drill(solids[keep[j]], conns, j, options=opts)
                kept_meshes[j] = to_trimesh(drilled, drop_below_mm3=1e-9 * total)
        for s in skipped:
            s["between"] = [keep[x] for x in s["between"]]
    rep.stage("writing")
    parts: list[ExportedPart] = []
    for j, i in enumerate(keep):
        pm = kept_meshes[j].copy()
        pm.apply_transform(transforms[j])
        dz = float(pm.vertices[:, 2].min())  # rounding: make the lowest point exactly z = 0
        transforms[j][2, 3] -= dz
        pm.apply_translation((0.0, 0.0, -dz))
        if not pm.is_watertight:
            raise ExportError(f"part {i + 1} is not watertight after cutting")
        pm, open_in_single = _as_written(pm, what=f"part {i + 1}") if as_written else (pm, False)
        if open_in_single:
            warnings.append(f"part {i + 1} is open once written in the STL's single precision (vertices coincide "
                            "there: bodies touching, or edges under a micrometre); slicers repair such files")
        name = f"part_{i + 1:02d}.stl"
        if out_dir is not None:
            atomic_write_bytes(out_dir / name, pm.export(file_type="stl"))
        own = [{**c.summary(), "between": [keep[c.a], keep[c.b]]} for c in conns if j in (c.a, c.b)]
        clean = [{k_: v for k_, v in f.items() if k_ not in ("faces", "plane", "contact", "frame")} for f in interfaces[j]]
        up, source = refined[j]
        parts.append(ExportedPart(i, name, transforms[j].tolist(), float(pm.volume), clean, pm, up.tolist(), source, own))
        if pm.vertices[:, 2].max() > profile.max_height_mm:
            warnings.append(f"{name} is {pm.vertices[:, 2].max():.1f} mm tall, over the printer's {profile.max_height_mm:g} mm")
    pins: list[ExportedPin] = []
    for n, c in enumerate(conns, start=1):
        pin = to_trimesh(pin_solid(c, options=PinOptions(clearance_mm=clearance_mm)))
        pin.apply_translation((centre[0], centre[1], 0.0))
        name = f"pin_{n:02d}.stl"
        if out_dir is not None:
            atomic_write_bytes(out_dir / name, pin.export(file_type="stl"))
        pins.append(ExportedPin(name, [keep[c.a], keep[c.b]], c.diameter_mm, c.pin_length_mm, pin))
    plates: list[str] = []
    if plate and out_dir is not None:
        plates = _write_plates(parts, pins, profile, centre, out_dir, warnings)
    stats = {"fragments": cut.fragments, "cut_planes": len(cut.planes), "patches": len(cut.patches),
             "input_volume_mm3": total, "timing_s": {"cut": t_cut - t0, "total": time.perf_counter() - t0}}
    return ExportResult(parts, pins, plates, skipped, warnings, stats, len(cut.meshes), missing)


SIMPLIFY_MM = (1e-3, 1e-2)  # tolerances tried, in turn, to collapse edges single precision would fold


def _as_written(pm: trimesh.Trimesh, *, what: str) -> tuple[trimesh.Trimesh, bool]:
    """``pm`` (watertight, float64) as a file will hold it: ``(mesh, still_open)``.

    An STL stores float32 vertices, and a reader merges the ones that coincide there: two cut vertices a
    fraction of a micrometre apart (a cut through the end of a sliver) become one, and the part read back has
    edges of zero length. Such a part is simplified by manifold3d (edges collapsed within the first of
    :data:`SIMPLIFY_MM` that closes it: the shape moves by at most 10 µm, and flat faces lose triangles); if
    none does, or if the part was open at coincident vertices already (two bodies touching along an edge),
    it is returned unchanged with ``still_open`` True.

    No 50 µm step: on the cycloidal drive's 2-part cover, the one part that only 50 µm closed (33560 -> 7958
    triangles) printed with 900 mm³ of support in PrusaSlicer 2.5 where the part left open (PrusaSlicer
    repairs it) printed with 653; the cuts of spice_bracket, which this closing is for, all close at 1 µm."""
    if _closed_in_single(pm):
        return pm, False
    v = np.asarray(pm.vertices)
    if len(np.unique(v.astype(np.float32), axis=0)) == len(np.unique(v, axis=0)):
        return pm, True  # vertices already shared in double precision (bodies touching): nothing to collapse
    from .cutting import to_manifold

    solid = to_manifold(pm, what=what)
    for tol in SIMPLIFY_MM:
        out = to_trimesh(solid.simplify(tol))
        if out.is_watertight and _closed_in_single(out):
            return out, False
    return pm, True


def _closed_in_single(pm: trimesh.Trimesh) -> bool:
    read = trimesh.Trimesh(np.asarray(pm.vertices, dtype=np.float32).astype(np.float64), pm.faces, process=True)
    return bool(read.is_watertight)


def _write_plates(parts, pins, profile, centre, out_dir, warnings) -> list[str]:
    items = [(p.file[:-4], p.mesh) for p in parts] + [(p.file[:-4], p.mesh) for p in pins]
    ext = np.array([np.ptp(m.vertices[:, :2], axis=0) for _, m in items])
    slots = pack(ext, bed_x_mm=profile.bed_x_mm, bed_y_mm=profile.bed_y_mm)
    nplates = max(s.plate for s in slots) + 1
    names = ["plate.3mf"] + [f"plate_{n + 1:02d}.3mf" for n in range(1, nplates)]
    for j, s in enumerate(slots):
        if not s.fits:
            warnings.append(f"{items[j][0]} does not fit on the {profile.bed_x_mm:g} x {profile.bed_y_mm:g} mm bed")
    for j, p in enumerate(parts):
        p.plate, p.fits_bed = names[slots[j].plate], slots[j].fits
    for n in range(nplates):
        objs = []
        for j, (name, m) in enumerate(items):
            if slots[j].plate != n:
                continue
            lo, hi = m.vertices.min(axis=0), m.vertices.max(axis=0)
            t = np.eye(4)
            t[:2, 3] = (slots[j].x_mm - 0.5 * (lo[0] + hi[0]), slots[j].y_mm - 0.5 * (lo[1] + hi[1]))
            objs.append(PlateObject(name, m.vertices, m.faces, t))
        atomic_write_bytes(out_dir / names[n], plate_3mf_bytes(objs))
    return names
