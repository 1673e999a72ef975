"""Finding and running the real slicers: PrusaSlicer (``--export-gcode --load our.ini``) and CuraEngine
(``slice -j fdmprinter.def.json -s key=value ...``).

``find_slicer("auto"|"prusaslicer"|"curaengine", path=None)`` returns a :class:`SlicerTool` or raises
:class:`~slicerplug.errors.SlicerNotFound` with a one-line install hint. ``slice_stl(tool, stl, gcode,
profile)`` runs it on one mesh with supports on and the profile translated by
:mod:`costmodel.slicer_settings`; it never raises for a slicer failure, it returns a :class:`SliceRun`
whose ``error`` says what went wrong (crash, timeout, no output), so a batch keeps its other results.
"""
from __future__ import annotations

import dataclasses
import os
import shutil
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path

from costmodel.options import Choice
from costmodel.profiles import PrinterProfile

from ..errors import SlicerNotFound


class SlicerKind(Choice):
    AUTO = "auto"
    PRUSASLICER = "prusaslicer"
    CURAENGINE = "curaengine"


_NAMES = {SlicerKind.PRUSASLICER: ("prusa-slicer", "PrusaSlicer", "prusaslicer", "PrusaSlicer-console"),
          SlicerKind.CURAENGINE: ("CuraEngine", "curaengine")}
_HINTS = {
    SlicerKind.PRUSASLICER: "PrusaSlicer not found on PATH (looked for prusa-slicer, PrusaSlicer): install it "
                            "(Debian/Ubuntu: `apt install prusa-slicer`; others: https://www.prusa3d.com/prusaslicer/) "
                            "or pass --slicer-path",
    SlicerKind.CURAENGINE: "CuraEngine not found on PATH: install it (Debian/Ubuntu: `apt install cura-engine`; "
                           "others: https://github.com/Ultimaker/CuraEngine) or pass --slicer-path",
}
_CURA_DEFS_HINT = ("CuraEngine found but not Cura's printer definitions (fdmprinter.def.json): install Cura's "
                   "resources (Debian/Ubuntu: `apt install cura`, or run `bash .ci/setup`) or set "
                   "CURA_ENGINE_SEARCH_PATH to the folders holding definitions/ and extruders/")
_OUTPUT_TAIL = 400


@dataclass(frozen=True)
class SlicerTool:
    """A slicer ready to run. ``definitions`` / ``extruders``: Cura's resource folders (CuraEngine only)."""

    kind: SlicerKind
    executable: str
    definitions: str | None = None
    extruders: str | None = None

    @property
    def name(self) -> str:
        return "PrusaSlicer" if self.kind is SlicerKind.PRUSASLICER else "CuraEngine"


@dataclass(frozen=True)
class SliceRun:
    """Outcome of one slicer run; ``error`` is None when ``gcode`` was written."""

    gcode: str
    returncode: int | None
    wall_s: float
    error: str | None = None
    stderr_tail: str = ""

    @property
    def ok(self) -> bool:
        return self.error is None


def _kind_from_path(path: str) -> SlicerKind:
    return SlicerKind.CURAENGINE if "cura" in Path(path).name.lower() else SlicerKind.PRUSASLICER


def _which(names) -> str | None:
    for n in names:
        found = shutil.which(n)
        if found:
            return found
    return None


def cura_resource_dirs() -> tuple[str, str] | None:
    """(definitions, extruders) folders holding ``fdmprinter.def.json`` / ``fdmextruder.def.json``, or None.

    Looks in ``CURA_ENGINE_SEARCH_PATH`` and the usual system locations (Debian's ``cura`` package,
    which ``.ci/setup`` installs, puts them in ``/usr/share/cura/resources``).
    """
    cands: list[Path] = []
    for entry in os.environ.get("CURA_ENGINE_SEARCH_PATH", "").replace(";", os.pathsep).split(os.pathsep):
        if entry:
            cands += [Path(entry), Path(entry) / "definitions"]
    for root in (Path("/usr/share/cura/resources"),
                 Path("/usr/local/share/cura/resources"), Path("/opt/cura/resources")):
        cands.append(root / "definitions")
    for d in cands:
        if (d / "fdmprinter.def.json").is_file():
            ext = d.parent / "extruders"
            if not (ext / "fdmextruder.def.json").is_file():
                ext = d  # some installs keep both in one folder
            return str(d), str(ext)
    return None


def find_slicer(kind: SlicerKind | str = "auto", *, path: str | os.PathLike | None = None) -> SlicerTool:
    """The slicer to use: ``path`` if given (its kind from ``kind`` or its name), else a PATH lookup.

    ``auto`` prefers PrusaSlicer, then CuraEngine. Raises :class:`SlicerNotFound` (one-line install hint).
    """
    kind = SlicerKind.parse(kind, what="slicer")
    if path is not None:
        p = Path(path)
        exe = str(p) if p.is_file() else shutil.which(str(path))
        if exe is None or not os.access(exe, os.X_OK):
            raise SlicerNotFound(f"{path}: --slicer-path is not an executable file")
        if kind is SlicerKind.AUTO:
            kind = _kind_from_path(exe)
        return _finish(kind, exe)
    order = (SlicerKind.PRUSASLICER, SlicerKind.CURAENGINE) if kind is SlicerKind.AUTO else (kind,)
    for k in order:
        exe = _which(_NAMES[k])
        if exe is not None:
            return _finish(k, exe)
    if kind is SlicerKind.AUTO:
        raise SlicerNotFound("no slicer found on PATH (looked for prusa-slicer, PrusaSlicer, CuraEngine): install "
                             "PrusaSlicer (`apt install prusa-slicer`) or CuraEngine (`apt install cura-engine`), "
                             "or pass --slicer-path")
    raise SlicerNotFound(_HINTS[kind])


def _finish(kind: SlicerKind, exe: str) -> SlicerTool:
    if kind is SlicerKind.CURAENGINE:
        dirs = cura_resource_dirs()
        if dirs is None:
            raise SlicerNotFound(_CURA_DEFS_HINT)
        return SlicerTool(kind, exe, *dirs)
    return SlicerTool(kind, exe)


def slicer_command(tool: SlicerTool, stl: str, gcode: str, settings_file: str | None,
                   profile: PrinterProfile) -> list[str]:
    """The argv that slices ``stl`` into ``gcode`` (supports forced on)."""
    if tool.kind is SlicerKind.PRUSASLICER:
        return [tool.executable, "--export-gcode", "--load", str(settings_file), "--support-material",
                "-o", str(gcode), str(stl)]
    settings = cura_settings(tool, profile)
    pairs: list[str] = []
    for k, v in settings.items():
        pairs += ["-s", f"{k}={v}"]
    # global settings, then the same on extruder 0 (its definition would otherwise override e.g.
    # material_diameter 2.85), then the mesh: centred and dropped on the bed like PrusaSlicer does.
    return [tool.executable, "slice", "-j", str(Path(tool.definitions) / "fdmprinter.def.json"), *pairs,
            "-e0", *pairs, "-l", str(stl), "-s", "center_object=true", "-o", str(gcode)]


def cura_settings(tool: SlicerTool, profile: PrinterProfile) -> dict[str, str]:
    """Every ``-s`` setting CuraEngine gets for ``profile`` (supports on): our leaf settings plus each
    formula of Cura's definitions evaluated on them (:func:`costmodel.slicer_settings.resolve_cura_settings`)."""
    from costmodel.profiles.slicer_settings import resolve_cura_settings, to_curaengine_settings

    leaf = to_curaengine_settings(profile)
    leaf["support_enable"] = "true"
    files = [Path(tool.definitions) / "fdmprinter.def.json"]
    if tool.extruders and (Path(tool.extruders) / "fdmextruder.def.json").is_file():
        files.append(Path(tool.extruders) / "fdmextruder.def.json")
    return resolve_cura_settings(leaf, files)


def write_settings(tool: SlicerTool, profile: PrinterProfile, folder: str | os.PathLike) -> str | None:
    """Write the PrusaSlicer .ini for ``profile`` into ``folder`` (CuraEngine needs no file)."""
    if tool.kind is not SlicerKind.PRUSASLICER:
        return None
    from costmodel.profiles.slicer_settings import to_prusaslicer_ini

    path = Path(folder) / "slicerplug-profile.ini"
    path.write_text(to_prusaslicer_ini(dataclasses.replace(profile, support_enabled=True)), encoding="utf-8")
    return str(path)


def _env(tool: SlicerTool) -> dict[str, str]:
    env = dict(os.environ)
    if tool.kind is SlicerKind.CURAENGINE:
        env["CURA_ENGINE_SEARCH_PATH"] = os.pathsep.join(x for x in (tool.definitions, tool.extruders) if x)
    return env


def _tail(text: str) -> str:
    lines = [ln for ln in (text or "").strip().splitlines()
             if ln.strip() and " -s " not in ln and not ln.startswith("[WARNING] Unrecognized data type")]
    return "\n".join(lines[-3:])[-_OUTPUT_TAIL:]


def slice_stl(tool: SlicerTool, stl: str | os.PathLike, gcode: str | os.PathLike, profile: PrinterProfile, *,
              settings_file: str | None = None, timeout_s: float = 600.0) -> SliceRun:
    """Slice ``stl`` into ``gcode``; failures (exit status, timeout, empty output) come back in ``.error``."""
    if not isinstance(profile, PrinterProfile):
        raise TypeError(f"expected a PrinterProfile, got {type(profile).__name__}")
    if timeout_s <= 0:
        raise ValueError(f"timeout_s must be > 0, got {timeout_s}")
    gcode = str(gcode)
    if os.path.exists(gcode):
        os.unlink(gcode)
    argv = slicer_command(tool, str(stl), gcode, settings_file, profile)
    t0 = time.perf_counter()
    try:
        proc = subprocess.run(argv, capture_output=True, text=True, errors="replace", timeout=timeout_s,
                              env=_env(tool), stdin=subprocess.DEVNULL)
    except subprocess.TimeoutExpired:
        return SliceRun(gcode, None, time.perf_counter() - t0, f"{tool.name} timed out after {timeout_s:g} s")
    except OSError as exc:
        return SliceRun(gcode, None, time.perf_counter() - t0, f"{tool.name} could not be started: {exc}")
    wall = time.perf_counter() - t0
    tail = _tail(proc.stderr or proc.stdout)
    if proc.returncode != 0:
        last = tail.splitlines()[-1] if tail else "no message"
        how = f"crashed (signal {-proc.returncode})" if proc.returncode < 0 else f"exited with status {proc.returncode}"
        return SliceRun(gcode, proc.returncode, wall, f"{tool.name} {how}: {last}", tail)
    if not os.path.exists(gcode) or os.path.getsize(gcode) == 0:
        last = tail.splitlines()[-1] if tail else "no message"
        return SliceRun(gcode, proc.returncode, wall, f"{tool.name} wrote no G-code: {last}", tail)
    return SliceRun(gcode, proc.returncode, wall, None, tail)
