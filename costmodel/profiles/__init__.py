"""Printer profiles: the :class:`PrinterProfile` record and every way to get one.

- :mod:`.schema` — :class:`PrinterProfile` (units in every name), :func:`from_mapping`, :func:`validate`.
- :mod:`.loader` — :func:`load_profile` (a shipped name, our strict TOML, a PrusaSlicer .ini or a Cura
  JSON), :func:`available_profiles`, :func:`profiles_dir`, :data:`DEFAULT_PROFILE`.
- :mod:`.importers` — PrusaSlicer ``.ini`` / config bundles and Cura definition JSON to a profile.
- :mod:`.slicer_settings` — the other way: a profile as a PrusaSlicer ``.ini`` or CuraEngine settings.

Imports go one way: ``schema`` <- ``importers`` <- ``loader``; ``slicer_settings`` reads ``schema``.
"""
from __future__ import annotations

from costmodel._lazy import lazy_getattr

_LAZY = {
    "PrinterProfile": "costmodel.profiles.schema",
    "PROFILE_FIELDS": "costmodel.profiles.schema",
    "from_mapping": "costmodel.profiles.schema",
    "validate": "costmodel.profiles.schema",
    "load_profile": "costmodel.profiles.loader",
    "load_toml": "costmodel.profiles.loader",
    "available_profiles": "costmodel.profiles.loader",
    "profiles_dir": "costmodel.profiles.loader",
    "DEFAULT_PROFILE": "costmodel.profiles.loader",
    "load_prusaslicer_ini": "costmodel.profiles.importers",
    "load_cura_json": "costmodel.profiles.importers",
    "to_prusaslicer_ini": "costmodel.profiles.slicer_settings",
    "to_curaengine_settings": "costmodel.profiles.slicer_settings",
    "resolve_cura_settings": "costmodel.profiles.slicer_settings",
}
__all__ = sorted(_LAZY)
__getattr__ = lazy_getattr(__name__, _LAZY)
