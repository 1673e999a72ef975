"""The one adapter to manifold3d: every call into it from the package goes through this module.

manifold3d changed how it reports failure between majors, and it fails quietly elsewhere:

- 3.x: ``Manifold(mesh)`` on a mesh that is not an oriented 2-manifold returns an *empty* manifold
  whose ``status()`` names the problem (``NotManifold``, ``NonFiniteVertex`` ...);
- 4.x: the same constructor raises ``manifold3d.ManifoldError``;
- both: booleans and ``decompose`` may return an empty result with a status, and ``Mesh64`` needs
  writable C-contiguous float64 / uint64 arrays (nanobind).

Here both majors look the same: :func:`solid` returns ``None`` for a mesh that is not a volume
(``reason`` says why), :func:`checked` raises :class:`ManifoldFailure` for a failed operation, and
meshes go in and out as numpy arrays ``vertices (v, 3) float64`` and ``faces (f, 3) int64``.
"""
from __future__ import annotations

import numpy as np

import manifold3d
from manifold3d import CrossSection, Manifold, OpType

from ..errors import ExportError

__all__ = ["CrossSection", "Manifold", "ManifoldFailure", "OpType", "arrays", "checked", "difference", "is_ok", "reason",
           "solid", "union", "version"]

_RAISED = tuple(e for e in (getattr(manifold3d, "ManifoldError", None),) if e is not None)


class ManifoldFailure(ExportError):
    """A manifold3d operation returned an error status (or raised) where a solid was expected."""


def version() -> str:
    """manifold3d's version string (for reports and the compatibility notes)."""
    v = getattr(manifold3d, "__version__", None) or getattr(manifold3d, "version", None)
    v = v() if callable(v) else v
    return ".".join(map(str, v)) if isinstance(v, tuple) else str(v or "unknown")


def _status_name(man: Manifold) -> str:
    status = man.status()
    return getattr(status, "name", str(status))


def is_ok(man: Manifold) -> bool:
    """True when ``man`` carries no error status."""
    return _status_name(man) == "NoError"


def solid(vertices: np.ndarray, faces: np.ndarray, *, merge: bool = False) -> tuple[Manifold | None, str]:
    """(manifold, "") from a closed triangle mesh, or (None, why) if manifold3d rejects it.

    vertices : (v, 3) float; faces : (f, 3) int
    merge : first merge vertices that coincide (``Mesh64.merge``), for meshes whose seams are split
    Never raises for a bad mesh on either manifold3d major; ``why`` is manifold3d's status name or
    exception text (``"NotManifold"``, ``"no triangles"`` ...).
    """
    verts = np.array(vertices, dtype=np.float64, order="C", copy=True).reshape(-1, 3)
    tris = np.array(faces, dtype=np.uint64, order="C", copy=True).reshape(-1, 3)
    if len(tris) == 0:
        return None, "no triangles"
    if not np.isfinite(verts).all():
        return None, "non-finite coordinates"
    m64 = manifold3d.Mesh64(vert_properties=verts, tri_verts=tris)
    if merge:
        m64.merge()
    try:
        man = Manifold(m64)
    except _RAISED as exc:  # manifold3d >= 4
        return None, str(exc) or type(exc).__name__
    if not is_ok(man):  # manifold3d 3.x
        return None, _status_name(man)
    if man.is_empty():
        return None, "empty"
    return man, ""


def reason(why: str) -> str:
    """A user-facing phrase for a :func:`solid` failure reason."""
    text = why.strip().rstrip(".")
    return {"NotManifold": "not manifold", "Not manifold": "not manifold"}.get(text, text)


def checked(result, step: str):
    """``result`` (a Manifold or a tuple of them) if none carries an error status, else raise
    :class:`ManifoldFailure` naming ``step``."""
    items = result if isinstance(result, tuple) else (result,)
    for item in items:
        if not is_ok(item):
            raise ManifoldFailure(f"manifold3d failed in {step}: {_status_name(item)}")
    return result


def _batch(manifolds: list[Manifold], op: OpType, step: str) -> Manifold:
    try:
        return checked(Manifold.batch_boolean(list(manifolds), op), step)
    except _RAISED as exc:
        raise ManifoldFailure(f"manifold3d failed in {step}: {exc}") from None


def union(manifolds: list[Manifold], *, step: str = "a union") -> Manifold:
    """Boolean union of one or more manifolds (the single one itself)."""
    if len(manifolds) == 1:
        return manifolds[0]
    return _batch(manifolds, OpType.Add, step)


def difference(base: Manifold, cutters: list[Manifold], *, step: str = "a difference") -> Manifold:
    """``base`` minus every cutter."""
    return _batch([base, *cutters], OpType.Subtract, step) if cutters else base


def arrays(man: Manifold) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (v, 3) float64, faces (f, 3) int64) of a manifold (positions only, no properties)."""
    m64 = man.to_mesh64()
    verts = np.asarray(m64.vert_properties, dtype=np.float64)[:, :3]
    faces = np.asarray(m64.tri_verts, dtype=np.int64).reshape(-1, 3)
    return np.ascontiguousarray(verts), faces
