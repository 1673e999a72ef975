"""Meshes: what printing a mesh in an orientation costs, from our own layer slicer.

- :mod:`.cost` — :func:`estimate` (one mesh, one orientation or the best of the candidates),
  :func:`compare` (whole vs parts), :func:`combine` (the same from costed parts), :func:`place`, :func:`rotation_to_z`, :func:`candidate_orientations`.
- :mod:`.slicer` — layer heights, the layer raster (:class:`~.slicer.LayerRaster`), contours, polygons.
- :mod:`.support` — support per layer from the profile's slope threshold (:func:`~.support.estimate_support`).
- :mod:`.material` — model material (perimeters, solid and sparse infill) and print time.
"""
from __future__ import annotations

from costmodel._lazy import lazy_getattr

_LAZY = {
    "estimate": "costmodel.mesh.cost",
    "compare": "costmodel.mesh.cost",
    "combine": "costmodel.mesh.cost",
    "place": "costmodel.mesh.cost",
    "rotation_to_z": "costmodel.mesh.cost",
    "candidate_orientations": "costmodel.mesh.cost",
    "PrintCost": "costmodel.mesh.cost",
    "Comparison": "costmodel.mesh.cost",
    "estimate_support": "costmodel.mesh.support",
    "SupportResult": "costmodel.mesh.support",
    "LayerRaster": "costmodel.mesh.slicer",
    "rasterize_layers": "costmodel.mesh.slicer",
    "model_material": "costmodel.mesh.material",
}
__all__ = sorted(_LAZY)
__getattr__ = lazy_getattr(__name__, _LAZY)
