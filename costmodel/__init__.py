"""costmodel: what printing a mesh or a G-code file costs (support, material, time, money).

Knows printers and G-code; knows nothing of decomposition (never imports :mod:`slicerplug`).

Public entry points (imported lazily so ``import costmodel`` stays cheap):

- :func:`costmodel.load_profile` — a shipped name, our TOML, a PrusaSlicer .ini or a Cura JSON.
- :func:`costmodel.estimate` — print cost of a mesh in an orientation (layer slicer + support).
- :func:`costmodel.support_volume` — its support plastic alone (faster, for searches).
- :func:`costmodel.compare` — whole model vs parts, the real saving.
- :func:`costmodel.evaluate_gcode` — per-feature filament, mass, cost and planner time of a G-code file.
- :func:`costmodel.format_duration` — the one way a duration is written (``1h 02m 03s``).

Packages: :mod:`costmodel.profiles` (the profile record and its loaders), :mod:`costmodel.mesh` (layer
slicer, support, material, mesh cost), :mod:`costmodel.gcode` (G-code reader, planner, tally); beside them
:mod:`costmodel.errors`, :mod:`costmodel.options` and :mod:`costmodel.units`.
"""
from __future__ import annotations

from costmodel._lazy import lazy_getattr

_LAZY = {
    "PrinterProfile": "costmodel.profiles.schema",
    "load_profile": "costmodel.profiles.loader",
    "available_profiles": "costmodel.profiles.loader",
    "estimate": "costmodel.mesh.cost",
    "support_volume": "costmodel.mesh.cost",
    "compare": "costmodel.mesh.cost",
    "PrintCost": "costmodel.mesh.cost",
    "evaluate_gcode": "costmodel.gcode.evaluate",
    "GcodeCost": "costmodel.gcode.evaluate",
    "format_duration": "costmodel.units",
}

__all__ = sorted(_LAZY)
__getattr__ = lazy_getattr(__name__, _LAZY)
