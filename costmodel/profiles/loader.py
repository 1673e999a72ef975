"""Loading printer profiles: shipped names, our strict TOML, and the foreign formats.

Shipped profiles live in the repository's ``profiles/`` folder (one ``NAME.toml`` each; an installed
wheel carries them as ``costmodel/shipped_profiles``). Our TOML is flat ``field = value`` pairs named
exactly like the :class:`~costmodel.profiles.schema.PrinterProfile` fields, plus an optional
``inherits = "other-shipped-name"``; tables (``[printer]``, ``[filament]``, ...) may group the keys and
are flattened. Unknown keys are errors in our TOML (they are ignored, and listed with ``verbose``,
for foreign formats: PrusaSlicer .ini and Cura JSON, read by :mod:`costmodel.profiles.importers`).
"""
from __future__ import annotations

import sys
from pathlib import Path

from costmodel.errors import ProfileError
from costmodel.profiles import importers
from costmodel.profiles.schema import PROFILE_FIELDS, PrinterProfile, from_mapping


# -- shipped profiles ---------------------------------------------------------------------------------
def profiles_dir() -> Path:
    """The folder of shipped ``NAME.toml`` profiles.

    In a checkout that is the repository's top-level ``profiles/``; an installed wheel carries the same
    files as package data in ``costmodel/shipped_profiles/`` (``setup.py`` maps the folder there).
    """
    package = Path(__file__).resolve().parents[1]  # costmodel/ (this module is costmodel/profiles/loader.py)
    installed = package / "shipped_profiles"
    return installed if installed.is_dir() else package.parent / "profiles"


def available_profiles() -> list[str]:
    """Names of the shipped profiles, sorted."""
    folder = profiles_dir()
    return sorted(p.stem for p in folder.glob("*.toml")) if folder.is_dir() else []


DEFAULT_PROFILE = "prusa-mk4-pla"


def _parse_overrides(overrides) -> dict[str, str]:
    if isinstance(overrides, dict):
        return {str(k).strip(): v for k, v in overrides.items()}
    out: dict[str, str] = {}
    for item in overrides:
        if "=" not in item:
            raise ProfileError(f"override {item!r}: expected KEY=VALUE")
        k, v = item.split("=", 1)
        out[k.strip()] = v.strip()
    return out


def load_toml(path: str | Path, *, _chain: tuple[str, ...] = ()) -> PrinterProfile:
    """Our TOML profile (strict: unknown keys and out-of-range values are errors naming the key)."""
    import tomllib  # here: reading G-code never needs it (7 ms of a command's start-up)

    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ProfileError(f"{path}: cannot read profile: {exc.strerror or exc}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ProfileError(f"{path}: malformed TOML: {exc}") from None
    flat: dict[str, object] = {}
    for key, value in data.items():
        if isinstance(value, dict):  # a table groups keys; flatten
            for k2, v2 in value.items():
                if isinstance(v2, dict):
                    raise ProfileError(f"{path}: key {key}.{k2!r}: nested tables are not allowed")
                flat[k2] = v2
        else:
            flat[key] = value
    base = PrinterProfile()
    parent = flat.pop("inherits", None)
    if parent is not None:
        parent = str(parent)
        if parent in _chain:
            raise ProfileError(f"{path}: key 'inherits': cycle through {parent!r}")
        ppath = profiles_dir() / f"{parent}.toml"
        if not ppath.is_file():
            raise ProfileError(f"{path}: key 'inherits': unknown profile {parent!r}; "
                               f"available: {', '.join(available_profiles())}")
        base = load_toml(ppath, _chain=_chain + (parent,))
    flat.setdefault("name", path.stem)
    profile, _ = from_mapping(flat, base=base, source=str(path), strict=True)
    return profile


def load_profile(spec: "str | Path | None" = None, *, overrides: "dict[str, str] | list[str]" = (),
                 verbose: bool = False) -> PrinterProfile:
    """A profile from a shipped name, our ``.toml``, a PrusaSlicer ``.ini`` or a Cura ``.def.json``.

    ``None`` is the default shipped profile (:data:`DEFAULT_PROFILE`). ``overrides`` are ``KEY=VALUE``
    strings or a dict: our field names (``layer_height_mm=0.1``) apply to any source; for a ``.ini`` or a
    Cura JSON, other keys are that slicer's own keys (``fill_density=30%``, ``support_angle=50``) applied
    before conversion. ``verbose`` lists ignored foreign keys on stderr.
    """
    over = _parse_overrides(overrides)
    ours = {k: v for k, v in over.items() if k in PROFILE_FIELDS}
    foreign = {k: v for k, v in over.items() if k not in PROFILE_FIELDS}
    if isinstance(spec, PrinterProfile):
        profile = spec
        if foreign:
            raise ProfileError(f"override: unknown key {sorted(foreign)[0]!r}")
    else:
        profile = _load_spec(spec, verbose=verbose, foreign=foreign)
    if ours:
        profile, _ = from_mapping(ours, base=profile, source="override", strict=True)
    return profile


def _load_spec(spec, *, verbose: bool, foreign: dict[str, str]) -> PrinterProfile:
    if spec is None:
        spec = DEFAULT_PROFILE
    text = str(spec)
    path = Path(text)
    lower = text.lower()
    if lower.endswith((".ini", ".json")):
        if lower.endswith(".ini"):
            profile, ignored = importers.load_prusaslicer_ini(path, overrides=foreign)
        else:
            profile, ignored = importers.load_cura_json(path, overrides=foreign)
        if verbose and ignored:
            print(f"{path}: ignored {len(ignored)} keys: {', '.join(sorted(ignored))}", file=sys.stderr)
        return profile
    if foreign:
        raise ProfileError(f"override: unknown key {sorted(foreign)[0]!r}")
    if lower.endswith(".toml") or path.is_file():
        return load_toml(path)
    shipped = profiles_dir() / f"{text}.toml"
    if shipped.is_file():
        return load_toml(shipped)
    raise ProfileError(f"unknown profile {text!r}; available: {', '.join(available_profiles()) or '(none)'}")
