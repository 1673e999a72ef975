"""Lazy attribute access for package ``__init__`` modules (PEP 562), so importing a package is cheap
and each name is loaded from its module on first use."""
from __future__ import annotations

import importlib


def lazy_getattr(package: str, names: dict[str, str]):
    """A module-level ``__getattr__`` for ``package`` that imports ``names[attr]`` (a module path) on use."""

    def __getattr__(name: str):
        if name in names:
            return getattr(importlib.import_module(names[name]), name)
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    return __getattr__
