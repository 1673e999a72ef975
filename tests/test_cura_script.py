"""The Cura script (SlicerplugCost) inside real Cura, on CuraEngine G-code, and its installer.

The Cura tests start Debian's Cura 4.13 (packages ``cura`` + ``python3-uranium`` + ``python3-pyqt5``, for
``/usr/bin/python3``) exactly as ``cura --headless`` does (``CuraApplication().run()``: all its plug-ins,
machine manager, event loop) in a subprocess with ``QT_QPA_PLATFORM=offscreen`` and a throw-away ``HOME``,
and drive it from its event loop the way a user does: ``slicerplug install-cura-script`` puts the script
into the user folder Cura scans; a printer is added (Ultimaker 2+, 2.85 mm) and its material set to ABS with
a spool cost; Cura's own PostProcessingPlugin lists the script, ``addScriptToList()`` runs the real
``Script.initialize()`` (our settings JSON deserialised by Uranium's ``DefinitionContainer``, an
``InstanceContainer`` and a ``ContainerStack`` in the registry); the settings are written to the printer's
metadata and come back when the user switches printers and back; then "Save to Disk" (the local-file
output device: its file dialog is accepted, ``writeStarted`` runs the scripts, GCodeWriter writes the
file) on CuraEngine output placed where CuraEngineBackend leaves a slice (``scene.gcode_dict``).

What differs from a desktop start: no QML window; the network plug-ins (Marketplace, cloud, printer
discovery, update checks, usage statistics, crash reports) and USB printing are disabled through Cura's own
``general/disabled_plugins`` preference; and ``view/opengl_version_detect = force_modern`` is preset,
because Qt's offscreen platform has no OpenGL and Uranium's OpenGL probe would otherwise end Cura (exit 1)
before it starts. Headless Cura creates no GL context.

Where ``/usr/bin/python3 -c "import UM, cura"`` fails (not Debian, or the packages are not installed) these
tests skip with the reason; the helper and installer tests below run everywhere.
"""
from __future__ import annotations

import ast
import json
import math
import os
import re
import shutil
import subprocess
import sys
from functools import lru_cache
from pathlib import Path

import pytest

from costmodel.gcode import evaluate_gcode
from costmodel.profiles import load_profile
from slicerplug.commands import install_cura_script as inst
from slicerplug.integrations import CURA_SCRIPT
from slicerplug.verify.slicers import cura_resource_dirs

SYSTEM_PYTHON = "/usr/bin/python3"  # the interpreter Debian's cura and python3-uranium are built for
INSTALLED_DEFINITIONS = Path("/usr/share/cura/resources/definitions")
ENGINE = shutil.which("CuraEngine")
BEGIN, END = "; slicerplug begin\n", "; slicerplug end\n"
NO_NETWORK = ("Toolbox", "CuraDrive", "DigitalLibrary", "UM3NetworkPrinting", "SliceInfoPlugin",
              "FirmwareUpdateChecker", "UpdateChecker", "SentryLogger", "USBPrinting")
SPOOL = {"spool_cost": 30.0, "spool_weight": 750}  # set for the ABS in the driver: 40 per kg


def _clean_env(home: Path | None = None) -> dict[str, str]:
    """A minimal environment for Debian's Python: nothing of pyenv's or pytest's, our CLI on PATH."""
    bindirs = [os.path.dirname(p) for p in (shutil.which("slicerplug"), sys.executable) if p]
    env = {"PATH": os.pathsep.join(dict.fromkeys(bindirs + ["/usr/bin", "/bin"])), "LANG": "C.UTF-8",
           "QT_QPA_PLATFORM": "offscreen"}
    if home is not None:
        runtime = home / "runtime"
        runtime.mkdir(mode=0o700, exist_ok=True)
        env.update(HOME=str(home), XDG_RUNTIME_DIR=str(runtime))
    return env


@lru_cache(maxsize=None)
def cura_version() -> str | None:
    """The version of Cura that ``/usr/bin/python3`` imports, or None."""
    if cura_missing():
        return None
    code = "from cura.ApplicationMetadata import CuraVersion; print(CuraVersion)"
    r = subprocess.run([SYSTEM_PYTHON, "-c", code], capture_output=True, text=True, timeout=60, env=_clean_env())
    return r.stdout.strip() or None


@lru_cache(maxsize=None)
def cura_missing() -> str | None:
    """Why real Cura cannot run here, or None."""
    if not os.access(SYSTEM_PYTHON, os.X_OK):
        return f"no {SYSTEM_PYTHON}: Debian's cura / python3-uranium are built for it (apt install cura)"
    code = "import UM, cura, cura.CuraApplication, PyQt5.QtCore"
    try:
        r = subprocess.run([SYSTEM_PYTHON, "-c", code], capture_output=True, text=True, timeout=60, env=_clean_env())
    except (OSError, subprocess.TimeoutExpired) as exc:
        return f"{SYSTEM_PYTHON} -c 'import UM, cura' could not run: {exc}"
    if r.returncode != 0:
        last = (r.stderr.strip().splitlines() or ["no message"])[-1]
        return (f"{SYSTEM_PYTHON} -c 'import UM, cura' failed ({last}): install Debian's cura and python3-uranium "
                "(bookworm: 4.13, with python3-pyqt5) to test the script in real Cura")
    if not Path("/usr/lib/cura/plugins/PostProcessingPlugin/Script.py").is_file():
        return "Cura's PostProcessingPlugin is not in /usr/lib/cura/plugins (Debian's cura package)"
    return None


def cura_layers(text: str) -> list[str]:
    """G-code as Cura's backend hands it to post-processing: the engine's header (up to the
    ';Generated with' line), then the start G-code, then one string per ';LAYER:n'."""
    cut = text.index("\n", text.index(";Generated with Cura_SteamEngine")) + 1
    return [text[:cut]] + [part for part in re.split(r"(?=^;LAYER:-?\d)", text[cut:], flags=re.MULTILINE) if part]


def _model(path: Path) -> None:
    """A small tee: an 8 mm stem under a 30 mm bar, so the bar's overhang needs support."""
    import trimesh

    stem = trimesh.creation.box((8.0, 8.0, 10.0))
    stem.apply_translation((0, 0, 5.0))
    bar = trimesh.creation.box((30.0, 8.0, 3.0))
    bar.apply_translation((0, 0, 11.5))
    m = trimesh.boolean.union([stem, bar], engine="manifold")
    m.apply_translation((50.0, 50.0, 0.0))  # centre of fdmprinter's 100 x 100 bed
    m.export(path)


@pytest.fixture(scope="session")
def cura_gcode(tmp_path_factory) -> Path:
    """One CuraEngine 4.13 slice (support on) of the tee, with the installed Cura's definitions."""
    if (INSTALLED_DEFINITIONS / "fdmprinter.def.json").is_file():
        definitions = INSTALLED_DEFINITIONS
    else:
        dirs = cura_resource_dirs()
        definitions = Path(dirs[0]) if dirs else None
    if ENGINE is None or definitions is None:
        pytest.skip("CuraEngine or Cura's fdmprinter.def.json missing (apt install cura-engine cura)")
    d = tmp_path_factory.mktemp("cura")
    model = d / "tee.stl"
    _model(model)
    out = d / "tee.gcode"
    r = subprocess.run([ENGINE, "slice", "-j", str(definitions / "fdmprinter.def.json"), "-s", "support_enable=true",
                        "-s", "layer_height=0.2", "-l", str(model), "-o", str(out)], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    return out


# Runs in Debian's /usr/bin/python3 (argv: layers.json save_dir result.json): Cura as `cura --headless`,
# driven from its event loop. Every step calls Cura's or Uranium's own code.
_DRIVER = r"""
import json, os, sys, time, traceback

t0 = time.time()
layers_path, save_dir, out_path, spool = sys.argv[1], sys.argv[2], sys.argv[3], json.loads(sys.argv[4])
sys.argv = ["/usr/bin/cura", "--headless"]  # as the launcher; Uranium takes the install prefix from argv[0]

from PyQt5.QtCore import QTimer
from PyQt5.QtWidgets import QApplication
from cura.CuraApplication import CuraApplication
from UM.PluginRegistry import PluginRegistry
from UM.Resources import Resources

app = CuraApplication()
app.setQuitOnLastWindowClosed(False)  # no main window: closing the save dialog must not end Cura
res = {}


def finish(code):
    res.pop("_keep", None)
    res["total_s"] = time.time() - t0
    with open(out_path, "w", encoding="utf-8") as fh:
        json.dump(res, fh)
    app.exit(code)


def step(fn):
    def run(*args):
        try:
            fn(*args)
        except Exception:
            res["error"] = traceback.format_exc()
            finish(1)
    return run


@step
def started():
    res["cura_version"] = app.getVersion()
    res["start_s"] = time.time() - t0
    machines = app.getMachineManager()
    machines.addMachine("ultimaker2_plus")  # the "Add printer" dialog
    printer = app.getGlobalContainerStack()
    res["printer"] = printer.getName()
    res["material_set"] = machines.setMaterialById("0", "generic_abs")  # the material menu
    extruder = printer.extruderList[0]
    guid = extruder.material.getMetaDataEntry("GUID")
    # Preferences > Materials: spool cost and weight of this material
    app.getPreferences().setValue("cura/material_settings", json.dumps({guid: spool}))
    res["material"] = {"id": extruder.material.getId(), "diameter": extruder.getProperty("material_diameter", "value"),
                       "properties": extruder.getMetaDataEntry("properties", {})}

    plugin = PluginRegistry.getInstance().getPluginObject("PostProcessingPlugin")
    res["plugin_file"] = sys.modules[type(plugin).__module__].__file__
    res["loaded"] = plugin.loadedScriptList
    res["label"] = plugin.getScriptLabelByKey("SlicerplugCost")
    plugin.addScriptToList("SlicerplugCost")  # "Add a script": a new instance, Script.initialize()
    script = plugin._script_list[-1]
    keys = list(script.getSettingData()["settings"])
    registry = app.getContainerRegistry()
    res["definition_id"] = script.getDefinitionId()
    res["registered"] = [c.getId() for c in registry.findDefinitionContainers(id="SlicerplugCost")]
    stack = registry.findContainerStacks(id=script.getStackId())[0]
    res["defaults"] = {k: [repr(script.getSettingValueByKey(k)), stack.getProperty(k, "type"),
                           stack.getProperty(k, "label")] for k in keys}
    script._instance.setProperty("timeout_s", "value", 120)  # what the settings panel does
    plugin.writeScriptsToStack()  # what closing the dialog does
    res["stored"] = printer.getMetaDataEntry("post_processing_scripts")
    machines.addMachine("creality_ender3")  # another printer: its own (empty) script list
    res["n_scripts_other"] = len(plugin._script_list)
    machines.setActiveMachine(printer.getId())  # back: the list comes back from the printer's metadata
    res["n_scripts"] = len(plugin._script_list)
    script = plugin._script_list[0]
    res["restored"] = {k: repr(script.getSettingValueByKey(k)) for k in keys}

    with open(layers_path, encoding="utf-8") as fh:
        layers = json.load(fh)
    scene = app.getController().getScene()
    scene.gcode_dict = {app.getMultiBuildPlateModel().activeBuildPlate: list(layers)}  # as CuraEngineBackend
    app.getPreferences().setValue("local_file/dialog_save_path", save_dir)
    device = app.getOutputDeviceManager().getOutputDevice("local_file")
    res["_keep"] = on_finished = lambda _dev: QTimer.singleShot(0, lambda: saved(script, layers, device))
    device.writeFinished.connect(on_finished)  # Uranium's signals hold their slots weakly: keep a reference
    QTimer.singleShot(50, accept_dialog)
    res["t_save"] = time.time()
    device.requestWrite([], "tee")  # "Save to Disk": file dialog, writeStarted (scripts run), GCodeWriter


@step
def accept_dialog():
    dialog = QApplication.activeModalWidget()
    if dialog is None:
        QTimer.singleShot(50, accept_dialog)
        return
    res["dialog"] = type(dialog).__name__
    dialog.accept()  # the proposed name, tee.gcode, in save_dir


@step
def saved(script, layers, device):
    res["save_s"] = time.time() - res.pop("t_save")
    scene = app.getController().getScene()
    plate = app.getMultiBuildPlateModel().activeBuildPlate
    res["out"] = list(scene.gcode_dict[plate])
    device.writeStarted.emit(device)  # the same slice saved again
    res["out_second_save"] = list(scene.gcode_dict[plate])
    res["rerun"] = script.execute(list(res["out"]))  # our script on its own output
    script._instance.setProperty("command", "value", "slicerplug")  # looked up on PATH
    res["via_path"] = script.execute(list(layers))
    script._instance.setProperty("command", "value", "/nonexistent/slicerplug")
    res["bad_command"] = script.execute(list(layers))
    script._instance.setProperty("command", "value", "")
    res["junk"] = script.execute(["\x00\x01 junk"])
    log = Resources.getStoragePath(Resources.Resources, "cura.log")
    with open(log, encoding="utf-8", errors="replace") as fh:
        res["log"] = [line for line in fh.read().splitlines() if "SlicerplugCost" in line]
    finish(0)


app.initializationFinished.connect(lambda: QTimer.singleShot(0, started))
QTimer.singleShot(240000, lambda: (res.setdefault("error", "timed out inside Cura"), finish(3)))
app.run()  # what /usr/bin/cura does
"""


@pytest.fixture(scope="module")
def in_cura(cura_gcode, tmp_path_factory) -> dict:
    """The driver's results: Cura started headless, our script installed, added, restored and run."""
    reason = cura_missing()
    if reason:
        pytest.skip(reason)
    exe = shutil.which("slicerplug")
    if exe is None:
        pytest.skip("the slicerplug entry point is not on PATH (pip install -e .)")
    version = cura_version() or ""
    if not version.startswith("4."):
        pytest.skip(f"the driver uses Cura 4's API (PyQt5); {SYSTEM_PYTHON} has Cura {version or '?'}")
    folder = ".".join(version.split(".")[:2])  # Cura keeps its user files in ~/.config/cura/4.13 and so on
    d = tmp_path_factory.mktemp("incura")
    home = d / "home"
    config = home / ".config" / "cura" / folder
    config.mkdir(parents=True)
    (config / "cura.cfg").write_text(f"[general]\nversion = 7\ndisabled_plugins = {','.join(NO_NETWORK)}\n\n"
                                     "[view]\nopengl_version_detect = force_modern\n")
    data = home / ".local" / "share" / "cura" / folder
    data.mkdir(parents=True)  # as Cura leaves it after its first start
    env = _clean_env(home)
    r = subprocess.run([exe, "install-cura-script"], capture_output=True, text=True, env=env, timeout=120)
    assert r.returncode == 0, r.stderr  # found ~/.local/share/cura/<version> by itself
    installed = data / "scripts" / "SlicerplugCost.py"
    line = re.search(r"^_SLICERPLUG_COMMAND = (\[.*?\])", installed.read_text(), re.MULTILINE)
    assert line, "no command recorded"
    command = json.loads(line.group(1))  # the interpreter the entry point runs (python or python3.11: one file)
    assert command[1:] == ["-m", "slicerplug"] and Path(command[0]).resolve() == Path(sys.executable).resolve()
    layers = cura_layers(cura_gcode.read_text())
    (d / "layers.json").write_text(json.dumps(layers))
    (d / "driver.py").write_text(_DRIVER)
    (d / "saved").mkdir()
    r = subprocess.run([SYSTEM_PYTHON, str(d / "driver.py"), str(d / "layers.json"), str(d / "saved"),
                        str(d / "result.json"), json.dumps(SPOOL)],
                       capture_output=True, text=True, timeout=600, env=env, cwd=d)
    res = json.loads((d / "result.json").read_text()) if (d / "result.json").is_file() else {}
    assert r.returncode == 0 and "error" not in res, res.get("error") or r.stderr[-3000:]
    res["layers"] = layers
    res["saved_file"] = (d / "saved" / "tee.gcode").read_text()
    return res


def _block(text: str) -> str:
    start = text.index(BEGIN)
    return text[start:text.index(END, start) + len(END)]


def _seconds(s: str) -> float:
    return sum(float(n) * {"h": 3600, "m": 60, "s": 1}[u] for n, u in re.findall(r"(\d+(?:\.\d+)?)([hms])", s))


def test_cura_loads_the_installed_script_and_keeps_its_settings(in_cura):
    r = in_cura
    assert r["cura_version"].startswith("4.13")
    assert r["plugin_file"] == "/usr/lib/cura/plugins/PostProcessingPlugin/PostProcessingPlugin.py"
    src = CURA_SCRIPT.read_text().replace("from ..Script import Script", "Script = object")
    ns: dict = {}
    exec(compile(src, str(CURA_SCRIPT), "exec"), ns)
    ours = json.loads(ns["SlicerplugCost"]().getSettingDataString())
    assert "SlicerplugCost" in r["loaded"] and "ChangeAtZ" in r["loaded"]  # beside Cura's bundled scripts
    assert r["label"] == ours["name"]
    assert r["definition_id"] == "SlicerplugCost" and r["registered"] == ["SlicerplugCost"]
    # every setting as Uranium's DefinitionContainer read it: default value (typed), type, label
    assert r["defaults"] == {k: [repr(s["default_value"]), s["type"], s["label"]] for k, s in ours["settings"].items()}
    # written to the printer's metadata; another printer has none; back, it is restored (values as strings)
    assert "[SlicerplugCost]" in r["stored"] and "timeout_s = 120" in r["stored"]
    assert r["n_scripts_other"] == 0 and r["n_scripts"] == 1
    assert ast.literal_eval(r["restored"]["timeout_s"]) in (120, "120")
    assert ast.literal_eval(r["restored"]["decompose"]) in (False, "False")


@pytest.mark.slicer
def test_cura_save_adds_the_block_to_engine_gcode(in_cura, cura_gcode):
    layers, out = in_cura["layers"], in_cura["out"]
    assert in_cura["dialog"] == "QFileDialog"
    assert len(layers) > 10 and layers[2].startswith(";LAYER:0")
    assert len(out) == len(layers)
    assert [i for i, (a, b) in enumerate(zip(layers, out)) if a != b] == [0]  # every toolpath string unchanged
    head = out[0]
    block = _block(head)
    # the header gets the block right after CuraEngine's ';Generated with' line, Cura its ';POSTPROCESSED' mark
    assert head == layers[0] + block + ";POSTPROCESSED\n"
    assert all(line.startswith(";") for line in block.splitlines())
    assert "".join(out).replace(block, "").replace(";POSTPROCESSED\n", "") == cura_gcode.read_text()
    # the file Cura wrote is that list (GCodeWriter adds ';SETTING_3' lines only for changed settings)
    joined = "".join(out)
    assert in_cura["saved_file"].startswith(joined)
    assert all(ln.startswith(";SETTING_3 ") for ln in in_cura["saved_file"][len(joined):].splitlines())
    assert in_cura["out_second_save"] == out  # Cura's ';POSTPROCESSED' guard: not run twice

    # mass and cost with the filament of Cura's printer and material, everything else the evaluator's
    mat = in_cura["material"]
    assert mat["id"].startswith("generic_abs") and in_cura["material_set"]
    diameter, density = float(mat["diameter"]), float(mat["properties"]["density"])
    per_kg = SPOOL["spool_cost"] * 1000.0 / SPOOL["spool_weight"]
    assert diameter == 2.85 and density != 1.24  # not slicerplug's defaults, so the test can tell
    profile = load_profile(None, overrides={"filament_diameter_mm": str(diameter),
                                            "filament_density_g_cm3": str(density),
                                            "filament_cost_per_kg": str(per_kg)})
    ev = evaluate_gcode(cura_gcode, profile=profile).to_dict()
    js = json.loads(next(ln for ln in block.splitlines() if ln.startswith("; slicerplug_json ")).split(" ", 2)[2])
    assert js["filament_mm"] == pytest.approx(ev["filament_mm"], abs=1e-3)
    assert js["support_filament_mm"] == pytest.approx(ev["support_filament_mm"], abs=1e-3)
    assert js["time_s"] == pytest.approx(ev["time_s"], abs=0.1)
    assert ev["support_filament_mm"] > 0 and ev["time_s"] > 60
    # Cura's own formula (PrintInformation): weight = volume * density, cost = spool cost * weight / spool weight
    grams = ev["filament_mm"] * math.pi * (diameter / 2) ** 2 * density / 1000.0
    assert js["mass_g"] == pytest.approx(grams, abs=1e-3) and js["mass_g"] == pytest.approx(ev["mass_g"], abs=1e-3)
    assert js["cost"] == pytest.approx(SPOOL["spool_cost"] * grams / SPOOL["spool_weight"], abs=1e-3)
    assert f"diameter {diameter:g} mm, density {density:g} g/cm3, {per_kg:g} per kg" in block
    # the feature table: name, filament_mm, mass_g, cost, time
    rows = {m[1]: (float(m[2]), float(m[3]), _seconds(m[4])) for m in
            (re.fullmatch(r"; (\w+) +([\d.]+) +([\d.]+) +[\d.]+ +(\d.*s)", ln) for ln in block.splitlines()) if m}
    used = {name: f for name, f in ev["per_feature"].items() if f["filament_mm"] or f["time_s"]}
    assert set(rows) == set(used) | {"total"} and {"support", "travel"} <= set(used)
    for name, f in used.items():
        assert rows[name] == (pytest.approx(f["filament_mm"], abs=0.05), pytest.approx(f["mass_g"], abs=0.005),
                              pytest.approx(f["time_s"], abs=1.0)), name
    assert rows["total"] == (pytest.approx(ev["filament_mm"], abs=0.05), pytest.approx(ev["mass_g"], abs=0.005),
                             pytest.approx(ev["time_s"], abs=1.0))
    # what Cura wrote still evaluates the same
    after = evaluate_gcode(in_cura["saved_file"].encode(), profile=profile).to_dict()["per_feature"]
    for name, f in ev["per_feature"].items():
        assert after[name]["filament_mm"] == pytest.approx(f["filament_mm"], abs=1e-9)


@pytest.mark.slicer
def test_cura_script_rerun_and_command_on_path(in_cura):
    layers, out = in_cura["layers"], in_cura["out"]
    again = in_cura["rerun"]
    assert "".join(again).count(BEGIN) == 1 and again[1:] == layers[1:]
    assert _block(again[0]) == _block(out[0])
    # the "command" setting 'slicerplug', found on PATH, gives the same result as the recorded command
    assert in_cura["via_path"] == [layers[0] + _block(out[0])] + layers[1:]


@pytest.mark.slicer
def test_cura_script_failure_keeps_the_gcode_and_logs(in_cura):
    assert in_cura["bad_command"] == in_cura["layers"]
    assert in_cura["junk"] == ["\x00\x01 junk"]
    errors = [ln for ln in in_cura["log"] if " - ERROR - " in ln and "[SlicerplugCost] G-code left unchanged" in ln]
    assert len(errors) == 2 and "/nonexistent/slicerplug" in errors[0] and "NUL" in errors[1]
    assert sum("[SlicerplugCost] added the slicerplug block" in ln for ln in in_cura["log"]) == 3
    assert not any("could not read the material" in ln for ln in in_cura["log"])


def test_insert_block_places_at_boundaries():
    src = CURA_SCRIPT.read_text().replace("from ..Script import Script", "Script = object")
    ns: dict = {}
    exec(compile(src, str(CURA_SCRIPT), "exec"), ns)  # the helpers without Cura
    data = ["; a\n", ";LAYER:0\nG1\n"]
    text = "".join(data)
    block = "; slicerplug begin\n; x\n; slicerplug end\n"
    out = ns["insert_block"](data, text, text[:4] + block + text[4:])
    assert out == ["; a\n" + block, ";LAYER:0\nG1\n"]
    with pytest.raises(ValueError):
        ns["insert_block"](data, text, text.replace("G1", "G0") + block)
    assert ns["strip_block"](out[0]) == "; a\n"


def test_default_cura_dirs(tmp_path):
    home = tmp_path / "home"
    for ver in ("4.13", "5.2", "5.10"):
        (home / ".local" / "share" / "cura" / ver).mkdir(parents=True)
    got = inst.default_scripts_dir(env={}, platform="linux", home=home)
    assert got == home / ".local" / "share" / "cura" / "5.10" / "scripts"
    mac = tmp_path / "mac"
    (mac / "Library" / "Application Support" / "cura" / "5.7").mkdir(parents=True)
    assert inst.default_scripts_dir(env={}, platform="darwin", home=mac).parent.name == "5.7"
    appdata = tmp_path / "AppData" / "Roaming"
    (appdata / "cura" / "5.8").mkdir(parents=True)
    assert inst.default_scripts_dir(env={"APPDATA": str(appdata)}, platform="win32", home=tmp_path) == \
        appdata / "cura" / "5.8" / "scripts"
    from slicerplug.errors import InputError

    with pytest.raises(InputError, match="--cura-dir"):
        inst.default_scripts_dir(env={}, platform="linux", home=tmp_path / "nobody")


def test_install_is_atomic_and_idempotent(tmp_path):
    scripts = tmp_path / "scripts"
    p1 = inst.install(scripts, command=["/opt/x/python", "-m", "slicerplug"])
    p2 = inst.install(scripts, command=["C:\\Program Files\\py\\python.exe", "-m", "slicerplug"])
    assert p1 == p2 and sorted(x.name for x in scripts.iterdir()) == ["SlicerplugCost.py"]
    text = p2.read_text()
    assert text.count("_SLICERPLUG_COMMAND = [") == 1
    ns: dict = {}
    line = next(ln for ln in text.splitlines() if ln.startswith("_SLICERPLUG_COMMAND"))
    exec(line, ns)
    assert ns["_SLICERPLUG_COMMAND"] == ["C:\\Program Files\\py\\python.exe", "-m", "slicerplug"]
    compile(text, "SlicerplugCost.py", "exec")
