# SlicerplugCost: a Cura PostProcessingPlugin script that adds slicerplug's cost block to the G-code.
#
# Install with `slicerplug install-cura-script` (copies this file into Cura's "scripts" folder and
# records which Python runs slicerplug), restart Cura, then Extensions > Post Processing > Modify G-Code
# > Add a script > "slicerplug cost estimate".
#
# Cura's bundled Python cannot import slicerplug's dependencies (numpy, trimesh...), so this script
# only uses the standard library: it writes the G-code to a temporary file, runs the installed
# `slicerplug postprocess` on it, reads the result back and returns Cura's layer list with our comment
# block ("; slicerplug begin" ... "; slicerplug end") added. The block is checked to be the only
# change; on any failure the G-code is returned unchanged and the reason goes to Cura's log.
# Mass and cost use the filament of Cura's active printer (diameter, density, spool cost), which
# Cura's G-code does not carry.
# Compatible with the Python of Cura 4.x and 5.x (no f-strings, no annotations).
import json
import os
import shlex
import shutil
import subprocess
import sys
import tempfile

from ..Script import Script

_SLICERPLUG_COMMAND = None  # set by `slicerplug install-cura-script`: the command that runs slicerplug

BEGIN = "; slicerplug begin"
END = "; slicerplug end"
_EXTRA_PATH = ("~/.local/bin", "/usr/local/bin", "/opt/homebrew/bin", "~/Library/Python/3.11/bin",
               "~/Library/Python/3.12/bin", "~/AppData/Roaming/Python/Scripts")


def _log(level, message):
    try:
        from UM.Logger import Logger
        Logger.log(level, "[SlicerplugCost] " + message)
    except Exception:  # not inside Cura
        sys.stderr.write("[SlicerplugCost] " + message + "\n")


def strip_block(text):
    """``text`` without our old block (the lines from BEGIN to END), if it has one."""
    start = text.find(BEGIN)
    if start < 0 or (start > 0 and text[start - 1] != "\n"):
        return text
    end = text.find(END, start)
    if end < 0:
        return text
    stop = text.find("\n", end)
    stop = len(text) if stop < 0 else stop + 1
    return text[:start] + text[stop:]


def find_block(text):
    """``(start, stop)`` of our block in ``text`` (start of the BEGIN line, past the END line)."""
    start = 0
    while True:
        start = text.find(BEGIN, start)
        if start < 0:
            return None
        if start == 0 or text[start - 1] == "\n":
            break
        start += 1
    end = text.find(END, start)
    if end < 0:
        return None
    stop = text.find("\n", end)
    return start, (len(text) if stop < 0 else stop + 1)


def insert_block(data, text, out):
    """Cura's layer list ``data`` (whose concatenation is ``text``) with the block of ``out`` added.

    ``out`` must equal ``text`` plus one block; the block goes into the layer string holding its
    offset (at a boundary: the end of the earlier string). Raises ValueError otherwise.
    """
    span = find_block(out)
    if span is None:
        raise ValueError("slicerplug wrote no block")
    start, stop = span
    if out[:start] + out[stop:] != text:
        raise ValueError("slicerplug changed more than its comment block; keeping Cura's G-code")
    block = out[start:stop]
    new = list(data)
    pos = 0
    for i, chunk in enumerate(new):
        end = pos + len(chunk)
        if start <= end:  # at a boundary: the end of the earlier string
            k = start - pos
            new[i] = chunk[:k] + block + chunk[k:]
            return new
        pos = end
    new.append(block)  # only for an empty list
    return new


def _clean_env():
    """The environment for the slicerplug process, without what Cura's bundle sets for its own Python."""
    env = dict(os.environ)
    for key in ("PYTHONHOME", "PYTHONPATH", "PYTHONSTARTUP", "PYTHONEXECUTABLE", "DYLD_LIBRARY_PATH",
                "DYLD_FRAMEWORK_PATH", "QT_PLUGIN_PATH", "QML2_IMPORT_PATH"):
        env.pop(key, None)
    if "APPDIR" in env or "APPIMAGE" in env:  # Linux AppImage: its libraries break a system Python
        env.pop("LD_LIBRARY_PATH", None)
        env.pop("LD_PRELOAD", None)
    extra = [os.path.expanduser(p) for p in _EXTRA_PATH]
    env["PATH"] = os.pathsep.join([env.get("PATH", "")] + [p for p in extra if os.path.isdir(p)])
    return env


def cura_material_args():
    """``--set`` arguments for the filament of Cura's active printer, as Cura's own PrintInformation
    reads it: diameter (``material_diameter``) and density of the first enabled extruder's material, and
    the price per kg when a spool cost is set for that material (Preferences > Materials). Empty outside
    Cura or when Cura has no printer; a value Cura does not have is left to the slicerplug profile."""
    args = []
    try:
        from UM.Application import Application
        app = Application.getInstance()
        stack = app.getGlobalContainerStack() if app is not None else None
        extruders = list(getattr(stack, "extruderList", None) or []) if stack is not None else []
        enabled = [e for e in extruders if getattr(e, "isEnabled", True)]
        source = (enabled or extruders or [stack])[0]
        if source is None:
            return args
        diameter = source.getProperty("material_diameter", "value")
        if diameter:
            args += ["--set", "filament_diameter_mm=%r" % float(diameter)]
        props = source.getMetaDataEntry("properties", {}) or {}
        density = props.get("density")
        if density and float(density) > 0:
            args += ["--set", "filament_density_g_cm3=%r" % float(density)]
        material = getattr(source, "material", None)
        guid = material.getMetaDataEntry("GUID") if material is not None else None
        prefs = json.loads(app.getPreferences().getValue("cura/material_settings") or "{}") if guid else {}
        values = prefs.get(guid) or {}
        spool_cost = float(values.get("spool_cost") or 0)
        spool_weight = float(values.get("spool_weight") or props.get("weight") or 0)
        if spool_cost > 0 and spool_weight > 0:
            args += ["--set", "filament_cost_per_kg=%r" % (spool_cost * 1000.0 / spool_weight)]
    except Exception as exc:  # an older/newer Cura without these: the profile's values are used
        _log("w", "could not read the material from Cura: %s" % (exc,))
    return args


class SlicerplugCost(Script):
    def __init__(self):
        super().__init__()

    def getSettingDataString(self):
        return json.dumps({
            "name": "slicerplug cost estimate",
            "key": "SlicerplugCost",
            "metadata": {},
            "version": 2,
            "settings": {
                "command": {
                    "label": "slicerplug command",
                    "description": "How to run slicerplug, e.g. 'slicerplug' or '/usr/bin/python3 -m slicerplug'. "
                                   "Empty: the one recorded by install-cura-script, else 'slicerplug' on PATH.",
                    "type": "str",
                    "default_value": ""
                },
                "model": {
                    "label": "Source model (optional)",
                    "description": "Path of the STL/3MF being printed; with it the saving of decomposing it "
                                   "is predicted when support is a large share of the filament.",
                    "type": "str",
                    "default_value": ""
                },
                "profile": {
                    "label": "slicerplug profile (optional)",
                    "description": "A slicerplug profile name or file (see `slicerplug profiles`). Cura's "
                                   "filament diameter, density and spool cost, where set, take precedence.",
                    "type": "str",
                    "default_value": ""
                },
                "decompose": {
                    "label": "Export the parts",
                    "description": "Also write the decomposed parts beside the model.",
                    "type": "bool",
                    "default_value": False
                },
                "timeout_s": {
                    "label": "Time limit (s)",
                    "description": "Give up (and keep the G-code unchanged) after this many seconds.",
                    "type": "int",
                    "default_value": 300,
                    "minimum_value": 5
                }
            }
        })

    def _setting(self, key, default):
        try:
            value = self.getSettingValueByKey(key)
        except Exception:
            value = None
        return default if value is None else value

    def _command(self):
        text = str(self._setting("command", "") or "").strip()
        if text:
            return shlex.split(text, posix=(os.name != "nt"))
        if _SLICERPLUG_COMMAND:
            return list(_SLICERPLUG_COMMAND)
        exe = shutil.which("slicerplug", path=_clean_env()["PATH"])
        if exe is None:
            raise RuntimeError("slicerplug not found: run `slicerplug install-cura-script` or set the command")
        return [exe]

    def execute(self, data):
        try:
            return self._execute(data)
        except Exception as exc:  # a post-processing script must never lose the user's G-code
            _log("e", "G-code left unchanged: %s" % (exc,))
            return data

    def _execute(self, data):
        data = [strip_block(chunk) for chunk in data]
        text = "".join(data)
        tmpdir = tempfile.mkdtemp(prefix="slicerplug-cura-")
        try:
            path = os.path.join(tmpdir, "cura.gcode")
            with open(path, "wb") as fh:
                fh.write(text.encode("utf-8"))
            cmd = self._command() + ["postprocess", "--strict", "--quiet"]
            model = str(self._setting("model", "") or "").strip()
            if model:
                cmd += ["--model", model]
            profile = str(self._setting("profile", "") or "").strip()
            if profile:
                cmd += ["--profile", profile]
            cmd += cura_material_args()
            if self._setting("decompose", False) in (True, "True", "true"):
                cmd += ["--decompose"]
            cmd.append(path)
            kwargs = {}
            if os.name == "nt":
                kwargs["creationflags"] = 0x08000000  # CREATE_NO_WINDOW
            proc = subprocess.run(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                  env=_clean_env(), timeout=float(self._setting("timeout_s", 300)), **kwargs)
            if proc.returncode != 0:
                err = proc.stderr.decode("utf-8", "replace").strip().splitlines()
                raise RuntimeError("%s exited %d: %s" % (cmd[0], proc.returncode, err[-1] if err else "no message"))
            with open(path, "rb") as fh:
                out = fh.read().decode("utf-8")
        finally:
            shutil.rmtree(tmpdir, ignore_errors=True)
        result = insert_block(data, text, out)
        _log("d", "added the slicerplug block")
        return result
