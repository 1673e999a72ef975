"""A profile as real-slicer settings: a PrusaSlicer 2.5 ``.ini`` and CuraEngine ``-s key=value`` pairs.

``to_prusaslicer_ini(profile)`` writes a *complete* config (PrusaSlicer 2.5's built-in defaults with
every value the profile knows replaced), so ``prusa-slicer --export-gcode --load X.ini mesh.stl`` slices
with the same settings the cost model assumed: supports on, automatic, ``support_style`` (grid by default).
``to_curaengine_settings(profile)`` gives leaf settings for ``CuraEngine slice -j fdmprinter.def.json
-s key=value ...``. CuraEngine never evaluates the ``value`` formulas of Cura's definitions (the Cura
front end does), so a setting we do not pass keeps its ``default_value`` even when it derives from one we
do (``support_wall_count`` is 1 by default, 0 by formula for line support; ``support_roof_pattern`` stays
concentric). :func:`resolve_cura_settings` evaluates every formula with our leaf values the way the front
end would, and the slicer is given all of them.
"""
from __future__ import annotations

import ast
import json
import math
import os
from importlib import resources

from costmodel.profiles.schema import PrinterProfile
from costmodel.mesh.support import CONTACT_MARGIN_MM, FIRST_LAYER_DENSITY

_PS_FLAVORS = {"marlin": "marlin", "marlin2": "marlin2", "marlinlegacy": "marlin", "reprap": "reprap",
               "reprapfirmware": "reprapfirmware", "klipper": "marlin2", "repetier": "repetier",
               "teacup": "teacup", "makerware": "makerware", "sailfish": "sailfish", "mach3": "mach3",
               "machinekit": "machinekit", "smoothie": "smoothie", "no-extrusion": "no-extrusion",
               "griffin": "marlin2", "ultigcode": "marlin2"}


def _num(x: float) -> str:
    return f"{float(x):.6g}"


def prusaslicer_values(profile: PrinterProfile) -> dict[str, str]:
    """PrusaSlicer 2.5 keys -> values for everything ``profile`` determines."""
    p = profile
    pair = lambda x: f"{_num(x)},{_num(x)}"  # noqa: E731  (normal, stealth mode)
    return {
        "layer_height": _num(p.layer_height_mm),
        "first_layer_height": _num(p.first_layer_height_mm),
        "nozzle_diameter": _num(p.nozzle_diameter_mm),
        "extrusion_width": _num(p.extrusion_width_mm),
        "perimeter_extrusion_width": _num(p.extrusion_width_mm),
        "external_perimeter_extrusion_width": _num(p.external_perimeter_width_mm),
        "infill_extrusion_width": _num(p.infill_extrusion_width_mm),
        "solid_infill_extrusion_width": _num(p.infill_extrusion_width_mm),
        "top_infill_extrusion_width": _num(p.infill_extrusion_width_mm),
        "support_material_extrusion_width": _num(p.support_extrusion_width_mm),
        "first_layer_extrusion_width": _num(p.first_layer_extrusion_width_mm),
        "perimeters": str(int(p.perimeters)),
        "extra_perimeters": "1" if p.extra_perimeters else "0",
        "top_solid_layers": str(int(p.top_solid_layers)),
        "bottom_solid_layers": str(int(p.bottom_solid_layers)),
        "top_solid_min_thickness": _num(p.top_solid_min_thickness_mm),
        "bottom_solid_min_thickness": _num(p.bottom_solid_min_thickness_mm),
        "solid_infill_below_area": _num(p.solid_infill_below_area_mm2),
        "fill_density": f"{_num(100.0 * p.infill_density)}%",
        "fill_pattern": p.infill_pattern,
        "support_material": "1" if p.support_enabled else "0",
        "support_material_auto": "1",
        "support_material_threshold": _num(round(p.support_threshold_deg)),
        "support_material_style": p.support_style,
        "support_material_pattern": p.support_pattern,
        "support_material_spacing": _num(p.support_spacing_mm),
        "support_material_interface_layers": str(int(p.support_interface_layers)),
        "support_material_bottom_interface_layers": str(int(p.support_bottom_interface_layers)),
        "support_material_interface_spacing": _num(p.support_interface_spacing_mm),
        "support_material_contact_distance": _num(p.support_top_contact_mm),
        "support_material_bottom_contact_distance": _num(p.support_bottom_contact_mm),
        "support_material_xy_spacing": _num(p.support_xy_gap_mm),
        "support_material_buildplate_only": "1" if p.support_on_build_plate_only else "0",
        "support_material_with_sheath": "1" if p.support_with_sheath else "0",
        "support_material_speed": _num(p.support_speed_mm_s),
        "support_material_interface_speed": _num(p.support_interface_speed_mm_s),
        "dont_support_bridges": "0" if p.support_bridges else "1",
        "raft_layers": "0",
        "filament_diameter": _num(p.filament_diameter_mm),
        "filament_density": _num(p.filament_density_g_cm3),
        "filament_cost": _num(p.filament_cost_per_kg),
        "temperature": _num(p.nozzle_temperature_c),
        "first_layer_temperature": _num(p.nozzle_temperature_c),
        "bed_temperature": _num(p.bed_temperature_c),
        "first_layer_bed_temperature": _num(p.bed_temperature_c),
        "perimeter_speed": _num(p.perimeter_speed_mm_s),
        "external_perimeter_speed": _num(p.external_perimeter_speed_mm_s),
        "small_perimeter_speed": _num(p.small_perimeter_speed_mm_s),
        "infill_speed": _num(p.infill_speed_mm_s),
        "solid_infill_speed": _num(p.solid_infill_speed_mm_s),
        "top_solid_infill_speed": _num(p.top_solid_infill_speed_mm_s),
        "gap_fill_speed": _num(p.gap_fill_speed_mm_s),
        "bridge_speed": _num(p.bridge_speed_mm_s),
        "travel_speed": _num(p.travel_speed_mm_s),
        "first_layer_speed": _num(p.first_layer_speed_mm_s),
        "max_print_speed": _num(max(p.infill_speed_mm_s, p.perimeter_speed_mm_s, p.support_speed_mm_s,
                                    p.solid_infill_speed_mm_s)),
        "slowdown_below_layer_time": _num(p.slowdown_below_layer_time_s),
        "min_print_speed": _num(p.min_print_speed_mm_s),
        "retract_length": _num(p.retract_length_mm),
        "retract_speed": _num(p.retract_speed_mm_s),
        "skirts": str(int(p.skirt_loops)),
        "skirt_distance": _num(p.skirt_distance_mm),
        "skirt_height": str(max(int(p.skirt_height_layers), 1)),
        "brim_width": "0",
        "default_acceleration": "0",
        "machine_limits_usage": "time_estimate_only",
        "machine_max_acceleration_extruding": pair(p.max_accel_mm_s2),
        "machine_max_acceleration_travel": pair(p.max_accel_travel_mm_s2),
        "machine_max_acceleration_retracting": pair(p.max_accel_retract_mm_s2),
        "machine_max_acceleration_x": pair(p.max_accel_x_mm_s2),
        "machine_max_acceleration_y": pair(p.max_accel_y_mm_s2),
        "machine_max_acceleration_z": pair(p.max_accel_z_mm_s2),
        "machine_max_acceleration_e": pair(p.max_accel_e_mm_s2),
        "machine_max_feedrate_x": pair(p.max_feedrate_x_mm_s),
        "machine_max_feedrate_y": pair(p.max_feedrate_y_mm_s),
        "machine_max_feedrate_z": pair(p.max_feedrate_z_mm_s),
        "machine_max_feedrate_e": pair(p.max_feedrate_e_mm_s),
        "machine_max_jerk_x": pair(p.jerk_x_mm_s),
        "machine_max_jerk_y": pair(p.jerk_y_mm_s),
        "machine_max_jerk_z": pair(p.jerk_z_mm_s),
        "machine_max_jerk_e": pair(p.jerk_e_mm_s),
        "machine_min_extruding_rate": pair(p.min_feedrate_mm_s),
        "machine_min_travel_rate": pair(p.min_travel_feedrate_mm_s),
        "bed_shape": f"0x0,{_num(p.bed_x_mm)}x0,{_num(p.bed_x_mm)}x{_num(p.bed_y_mm)},0x{_num(p.bed_y_mm)}",
        "max_print_height": _num(p.max_height_mm),
        "gcode_flavor": _PS_FLAVORS.get(p.gcode_flavor, "marlin2"),
        "variable_layer_height": "0",
    }


def _defaults_text() -> str:
    return resources.files("costmodel.profiles").joinpath("data/prusaslicer-2.5-defaults.ini").read_text(encoding="utf-8")


def to_prusaslicer_ini(profile: PrinterProfile) -> str:
    """A complete PrusaSlicer 2.5 config for ``profile`` (all keys; the profile's values replace defaults)."""
    if not isinstance(profile, PrinterProfile):
        raise TypeError(f"expected a PrinterProfile, got {type(profile).__name__}")
    values = prusaslicer_values(profile)
    out = [f"# generated by costmodel.profiles.slicer_settings from profile {profile.name!r}"]
    seen = set()
    for line in _defaults_text().splitlines():
        if not line.strip() or line.lstrip().startswith("#") or "=" not in line:
            continue
        key = line.split("=", 1)[0].strip()
        seen.add(key)
        out.append(f"{key} = {values[key]}" if key in values else line)
    out.extend(f"{k} = {v}" for k, v in values.items() if k not in seen)
    return "\n".join(out) + "\n"


_CURA_INFILL = {"gyroid": "gyroid", "grid": "grid", "rectilinear": "lines", "alignedrectilinear": "lines",
                "line": "lines", "triangles": "triangles", "stars": "triangles", "cubic": "cubic",
                "honeycomb": "cubic", "3dhoneycomb": "cubic", "concentric": "concentric",
                "adaptivecubic": "cubicsubdiv", "supportcubic": "cubicsubdiv", "lightning": "lightning"}
_CURA_SUPPORT_PATTERN = {"rectilinear": "zigzag", "rectilinear-grid": "grid", "honeycomb": "grid"}
_CURA_FLAVOR = {"reprap": "RepRap (RepRap)", "reprapfirmware": "RepRap (RepRap)", "griffin": "Griffin",
                "ultigcode": "UltiGCode", "makerware": "MakerBot", "repetier": "Repetier"}


def to_curaengine_settings(profile: PrinterProfile) -> dict[str, str]:
    """Leaf settings (``CuraEngine slice -s key=value``) matching ``profile`` as closely as Cura allows.

    Cura measures ``support_angle`` from the vertical: ``90 - threshold`` (auto resolved to its slope).
    """
    if not isinstance(profile, PrinterProfile):
        raise TypeError(f"expected a PrinterProfile, got {type(profile).__name__}")
    p = profile
    sup_w = p.support_extrusion_width_mm
    sup_w0 = sup_w * p.first_layer_extrusion_width_mm / p.extrusion_width_mm  # Cura's first-layer factor
    n_int = int(p.support_interface_layers)
    n_bot = int(p.support_bottom_interface_layers_effective)
    s = {
        "layer_height": p.layer_height_mm, "layer_height_0": p.first_layer_height_mm,
        "machine_nozzle_size": p.nozzle_diameter_mm, "line_width": p.extrusion_width_mm,
        "wall_line_width_0": p.external_perimeter_width_mm, "wall_line_width_x": p.extrusion_width_mm,
        "skin_line_width": p.infill_extrusion_width_mm, "infill_line_width": p.infill_extrusion_width_mm,
        "support_line_width": sup_w, "support_interface_line_width": sup_w,
        "initial_layer_line_width_factor": 100.0 * p.first_layer_extrusion_width_mm / p.extrusion_width_mm,
        "wall_line_count": int(p.perimeters), "top_layers": int(p.top_solid_layers),
        "bottom_layers": int(p.bottom_solid_layers),
        "infill_sparse_density": 100.0 * p.infill_density,
        "infill_pattern": _CURA_INFILL.get(p.infill_pattern, "grid"),
        "support_enable": p.support_enabled, "support_type": "buildplate" if p.support_on_build_plate_only else "everywhere",
        "support_angle": 90.0 - p.effective_threshold_deg,
        # PrusaSlicer's rectilinear base support is lines joined along the island outline: Cura's zigzag
        "support_pattern": _CURA_SUPPORT_PATTERN.get(p.support_pattern, "zigzag"), "support_connect_zigzags": True,
        # PrusaSlicer grows every contact area SUPPORT_MATERIAL_MARGIN into free space before projecting it
        # down (the cost model's CONTACT_MARGIN_MM): Cura's horizontal expansion of the support areas
        "support_offset": CONTACT_MARGIN_MM,
        "support_line_distance": p.support_spacing_mm + sup_w,
        # PrusaSlicer prints the first support layer at raft_first_layer_density (the cost model's
        # FIRST_LAYER_DENSITY); Cura's first-layer lines are line_width * initial_layer_line_width_factor wide
        "support_initial_layer_line_distance": sup_w0 / FIRST_LAYER_DENSITY if FIRST_LAYER_DENSITY
        else p.support_spacing_mm + sup_w,
        # PrusaSlicer semantics: a sheath is the only support wall, the xy gap holds under overhangs
        # too, no towers under small overhangs, interfaces however small
        "support_wall_count": 1 if p.support_with_sheath else 0,
        "support_xy_overrides_z": "xy_overrides_z",
        "support_use_towers": False,
        "minimum_interface_area": 0.0,
        "support_z_distance": p.support_top_contact_mm, "support_top_distance": p.support_top_contact_mm,
        "support_bottom_distance": p.support_bottom_contact_mm or p.support_top_contact_mm,
        "support_xy_distance": p.support_xy_gap_mm,
        "support_interface_enable": n_int > 0 or n_bot > 0,
        "support_roof_enable": n_int > 0, "support_bottom_enable": n_bot > 0,
        "support_roof_height": n_int * p.layer_height_mm, "support_bottom_height": n_bot * p.layer_height_mm,
        "support_interface_height": max(n_int, n_bot) * p.layer_height_mm,
        "support_roof_line_distance": p.support_interface_spacing_mm + sup_w,
        "support_bottom_line_distance": p.support_interface_spacing_mm + sup_w,
        "support_interface_pattern": "lines",
        "material_diameter": p.filament_diameter_mm, "material_density": p.filament_density_g_cm3,
        "material_print_temperature": p.nozzle_temperature_c, "material_bed_temperature": p.bed_temperature_c,
        "speed_print": p.perimeter_speed_mm_s, "speed_wall_0": p.external_perimeter_speed_mm_s,
        "speed_wall_x": p.perimeter_speed_mm_s, "speed_infill": p.infill_speed_mm_s,
        "speed_topbottom": p.solid_infill_speed_mm_s, "speed_support": p.support_speed_mm_s,
        "speed_support_infill": p.support_speed_mm_s, "speed_support_interface": p.support_interface_speed_mm_s,
        "speed_travel": p.travel_speed_mm_s, "speed_layer_0": p.first_layer_speed_mm_s,
        "speed_print_layer_0": p.first_layer_speed_mm_s, "speed_travel_layer_0": p.travel_speed_mm_s,
        "acceleration_enabled": True, "acceleration_print": p.max_accel_mm_s2,
        "acceleration_travel": p.max_accel_travel_mm_s2,
        "jerk_enabled": True, "jerk_print": p.jerk_x_mm_s, "jerk_travel": p.jerk_x_mm_s,
        "machine_max_acceleration_x": p.max_accel_x_mm_s2, "machine_max_acceleration_y": p.max_accel_y_mm_s2,
        "machine_max_acceleration_z": p.max_accel_z_mm_s2, "machine_max_acceleration_e": p.max_accel_e_mm_s2,
        "machine_max_feedrate_x": p.max_feedrate_x_mm_s, "machine_max_feedrate_y": p.max_feedrate_y_mm_s,
        "machine_max_feedrate_z": p.max_feedrate_z_mm_s, "machine_max_feedrate_e": p.max_feedrate_e_mm_s,
        "machine_max_jerk_xy": p.jerk_x_mm_s, "machine_max_jerk_z": p.jerk_z_mm_s, "machine_max_jerk_e": p.jerk_e_mm_s,
        "machine_width": p.bed_x_mm, "machine_depth": p.bed_y_mm, "machine_height": p.max_height_mm,
        "machine_center_is_zero": False, "machine_heated_bed": p.bed_temperature_c > 0,
        "machine_gcode_flavor": _CURA_FLAVOR.get(p.gcode_flavor, "RepRap (Marlin/Sprinter)"),
        "retraction_amount": p.retract_length_mm, "retraction_speed": p.retract_speed_mm_s,
        "cool_min_layer_time": p.slowdown_below_layer_time_s, "cool_min_speed": p.min_print_speed_mm_s,
        "adhesion_type": "skirt" if p.skirt_loops > 0 else "none",
        "skirt_line_count": max(int(p.skirt_loops), 1), "skirt_gap": p.skirt_distance_mm,
    }
    return {k: _cura_str(v) for k, v in s.items()}


def _cura_str(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return _num(v)
    return str(v)


# -- Cura's ``value`` formulas ---------------------------------------------------------------------------
_FORMULA_BUILTINS = {"max": max, "min": min, "sum": sum, "any": any, "all": all, "abs": abs, "round": round,
                     "int": int, "float": float, "str": str, "bool": bool, "len": len, "map": map, "list": list,
                     "math": math, "True": True, "False": False, "None": None}


def _flatten_definition(doc: dict, out: dict[str, dict]) -> None:
    def walk(node: dict) -> None:
        for key, child in (node.get("children") or {}).items():
            out[key] = child
            walk(child)

    for category in (doc.get("settings") or {}).values():
        walk(category)


def _parse_cura(text: str, kind: str | None):
    """A ``-s`` string as the Python value Cura's formulas see (by the setting's ``type``)."""
    t = str(text).strip()
    if kind == "bool":
        return t.lower() in ("true", "1", "yes", "on")
    if kind in ("int", "extruder", "optional_extruder"):
        return int(float(t))
    if kind == "float":
        return float(t)
    if kind and kind.startswith("["):
        return ast.literal_eval(t) if t else []
    return t


def _format_cura(value, kind: str | None) -> str:
    if kind == "bool" or isinstance(value, bool):
        return "true" if value else "false"
    if kind in ("int", "extruder", "optional_extruder"):
        return str(round(float(value)))
    if kind == "float":
        return _num(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(str(v) for v in value) + "]"
    return str(value)


def resolve_cura_settings(leaf: dict[str, str], definition_files) -> dict[str, str]:
    """``leaf`` plus every formula setting of Cura's definitions evaluated on top of it (``-s`` strings).

    leaf : {key: str} (e.g. :func:`to_curaengine_settings`); definition_files : paths of
    ``fdmprinter.def.json`` (and ``fdmextruder.def.json``). A setting with a ``value`` formula that
    ``leaf`` does not fix gets the formula's result (``extruderValue``/``resolveOrValue`` read the one
    extruder). Settings without a formula keep their ``default_value``, which CuraEngine reads itself,
    and are not returned. A formula that cannot be evaluated is left out (its default stays).
    """
    if isinstance(definition_files, (str, os.PathLike)):
        definition_files = [definition_files]
    nodes: dict[str, dict] = {}
    for path in definition_files:
        with open(path, encoding="utf-8") as fh:
            _flatten_definition(json.load(fh), nodes)
    return _resolve_impl({str(k): str(v) for k, v in leaf.items()}, nodes)


def _resolve_impl(leaf: dict[str, str], nodes: dict[str, dict]) -> dict[str, str]:
    cache: dict[str, object] = {}
    busy: set[str] = set()
    failed: set[str] = set()

    def default(key: str):
        node = nodes[key]
        v = node.get("default_value")
        if node.get("type") in ("int", "extruder", "optional_extruder") and isinstance(v, str):
            try:
                return int(float(v))
            except ValueError:
                return v
        return v

    def value(key: str):
        if key in cache:
            return cache[key]
        if key not in nodes:
            raise NameError(key)
        node = nodes[key]
        if key in leaf:
            out = _parse_cura(leaf[key], node.get("type"))
        elif "value" in node and key not in busy:
            busy.add(key)
            try:
                out = evaluate(str(node["value"]))
            except Exception:  # noqa: BLE001 - a formula we cannot evaluate keeps Cura's default
                failed.add(key)
                out = default(key)
            finally:
                busy.discard(key)
        else:
            out = default(key)
        cache[key] = out
        return out

    funcs = {"extruderValue": lambda _extruder, key: value(key), "extruderValues": lambda key: [value(key)],
             "resolveOrValue": value, "defaultExtruderPosition": lambda: "0",
             "anyExtruderWithMaterial": lambda key: "0", "anyExtruderNrWithOrDefault": lambda key: 0,
             "valueFromContainer": lambda key, _index=0: value(key), "extruderValueFromContainer":
             lambda _extruder, key, _index=0: value(key)}

    def evaluate(expr: str):
        tree = ast.parse(expr, mode="eval")
        names = {n.id for n in ast.walk(tree) if isinstance(n, ast.Name)}
        scope = {"__builtins__": {}, **_FORMULA_BUILTINS, **funcs}
        for name in names:
            if name in nodes:
                scope[name] = value(name)
        return eval(compile(tree, "<cura formula>", "eval"), scope)  # Cura's own definition files

    out = dict(leaf)
    for key, node in nodes.items():
        if key in leaf or "value" not in node:
            continue
        v = value(key)
        if key not in failed:
            out[key] = _format_cura(v, node.get("type"))
    return out
