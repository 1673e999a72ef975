"""Import foreign profiles: PrusaSlicer ``.ini`` (single config or config bundle) and Cura definition JSON.

- :func:`load_prusaslicer_ini` -- a ``key = value`` config (``prusa-slicer --save``, or the config block
  of an exported G-code) or a config bundle with ``[print:NAME]``, ``[filament:NAME]``, ``[printer:NAME]``
  sections; one preset of each kind is flattened through its ``inherits`` chain (``;``-separated,
  parents applied left to right, the preset's own keys last). The presets are chosen by the keyword
  arguments, else the bundle's ``[presets]`` section, else the only non-abstract one.
- :func:`load_cura_json` -- a ``*.def.json`` with its ``inherits`` chain (``fdmprinter`` is looked up next
  to the file or in ``/usr/share/cura``, where Debian's ``cura`` package puts it); ``overrides`` are Cura
  keys (``CuraEngine -s key=value``) set before Cura's ``value`` expressions are evaluated.

Both return ``(PrinterProfile, ignored_keys)``: keys we do not model are ignored (``verbose`` lists them).
PrusaSlicer ``support_material_threshold`` is from the horizontal (0 = auto) like ours; Cura's
``support_angle`` is from the vertical and becomes ``90 - support_angle``.
"""
from __future__ import annotations

import json
import math
import re
from pathlib import Path

from costmodel.errors import ProfileError
from costmodel.profiles.schema import PROFILE_FIELDS, PrinterProfile, from_mapping

_SECTION = re.compile(r"^\[([^\]]+)\]\s*$")


# -- PrusaSlicer -------------------------------------------------------------------------------------
def parse_ini(text: str, *, source: str) -> dict[str, dict[str, str]]:
    """``{section: {key: value}}``; keys before any section go to section ``""``. Malformed lines name the line."""
    sections: dict[str, dict[str, str]] = {"": {}}
    current = ""
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if line.startswith(";") and "=" in line and current == "":  # exported G-code config block
            line = line[1:].strip()
        if not line or line[0] in "#;":
            continue
        m = _SECTION.match(line)
        if m:
            current = m.group(1).strip()
            sections.setdefault(current, {})
            continue
        if "=" not in line:
            raise ProfileError(f"{source}: line {lineno}: expected 'key = value', got {raw.strip()[:60]!r}")
        key, value = line.split("=", 1)
        key = key.strip()
        if not key or not re.fullmatch(r"[A-Za-z0-9_\-]+", key):
            raise ProfileError(f"{source}: line {lineno}: bad key {key!r}")
        sections[current][key] = value.strip()
    return sections


def _flatten(kind: str, name: str, sections, source: str, _seen=()) -> dict[str, str]:
    sec = sections.get(f"{kind}:{name}")
    if sec is None:
        have = sorted(s.split(":", 1)[1] for s in sections if s.startswith(kind + ":"))
        raise ProfileError(f"{source}: no [{kind}:{name}] preset; available: {', '.join(have) or '(none)'}")
    if name in _seen:
        raise ProfileError(f"{source}: [{kind}:{name}]: 'inherits' cycle")
    out: dict[str, str] = {}
    for parent in [p.strip() for p in sec.get("inherits", "").split(";") if p.strip()]:
        out.update(_flatten(kind, parent, sections, source, _seen + (name,)))
    out.update({k: v for k, v in sec.items() if k != "inherits"})
    return out


def flatten_bundle(sections, *, source: str, print_preset=None, filament_preset=None, printer_preset=None):
    """One flat ``{key: value}`` from a bundle: printer, then filament, then print preset (later wins)."""
    chosen = sections.get("presets", {})
    flat = dict(sections.get("", {}))
    for kind, explicit in (("printer", printer_preset), ("filament", filament_preset), ("print", print_preset)):
        names = [s.split(":", 1)[1] for s in sections if s.startswith(kind + ":")]
        if not names:
            continue
        name = explicit or chosen.get(kind)
        if kind == "filament" and not name:
            name = chosen.get("filament_1") or chosen.get("filament")
        if not name:
            concrete = [n for n in names if not (n.startswith("*") and n.endswith("*"))]
            if len(concrete) != 1:
                raise ProfileError(f"{source}: choose a {kind} preset (bundle has {len(concrete)}: "
                                   f"{', '.join(concrete[:8])}{'...' if len(concrete) > 8 else ''})")
            name = concrete[0]
        flat.update(_flatten(kind, name, sections, source))
    return flat


def _first(value: str) -> str:
    return value.split(",")[0].split(";")[0].strip()


def _num(value: str, *, key: str, source: str, base: float | None = None) -> float:
    v = _first(value)
    try:
        if v.endswith("%"):
            if base is None:
                raise ValueError
            return float(v[:-1]) / 100.0 * base
        return float(v)
    except ValueError:
        raise ProfileError(f"{source}: key {key!r}: expected a number, got {value!r}") from None


def prusaslicer_to_fields(cfg: dict[str, str], *, source: str) -> tuple[dict[str, object], list[str]]:
    """Our field values from flat PrusaSlicer keys; returns (fields, ignored PrusaSlicer keys)."""
    d = PrinterProfile()
    used: set[str] = set()

    def get(key, default=None):
        if key in cfg:
            used.add(key)
            return cfg[key]
        return default

    def num(key, default, base=None):
        v = get(key)
        return default if v is None or v == "" else _num(v, key=key, source=source, base=base)

    out: dict[str, object] = {}
    lh = num("layer_height", d.layer_height_mm)
    out["layer_height_mm"] = lh
    out["first_layer_height_mm"] = num("first_layer_height", lh, base=lh)
    nozzle = num("nozzle_diameter", d.nozzle_diameter_mm)
    out["nozzle_diameter_mm"] = nozzle
    default_w = num("extrusion_width", 0.0, base=lh)

    def width(key, auto_factor):
        w = num(key, 0.0, base=lh)
        return w if w > 0 else (default_w if default_w > 0 else auto_factor * nozzle)

    out["extrusion_width_mm"] = width("perimeter_extrusion_width", 1.125)
    out["external_perimeter_width_mm"] = width("external_perimeter_extrusion_width", 1.125)
    out["infill_extrusion_width_mm"] = width("infill_extrusion_width", 1.125)
    out["support_extrusion_width_mm"] = width("support_material_extrusion_width", 1.0)
    flw = num("first_layer_extrusion_width", 0.0, base=out["first_layer_height_mm"])
    out["first_layer_extrusion_width_mm"] = flw if flw > 0 else out["extrusion_width_mm"]
    ints = {"perimeters": "perimeters", "top_solid_layers": "top_solid_layers",
            "bottom_solid_layers": "bottom_solid_layers", "support_material_interface_layers": "support_interface_layers",
            "support_material_bottom_interface_layers": "support_bottom_interface_layers", "skirts": "skirt_loops",
            "skirt_height": "skirt_height_layers"}
    for k, f in ints.items():
        v = get(k)
        if v not in (None, ""):
            out[f] = _first(v)
    bools = {"support_material": "support_enabled", "support_material_buildplate_only": "support_on_build_plate_only",
             "support_material_with_sheath": "support_with_sheath", "extra_perimeters": "extra_perimeters"}
    for k, f in bools.items():
        v = get(k)
        if v not in (None, ""):
            out[f] = _first(v)
    v = get("dont_support_bridges")
    if v not in (None, ""):
        out["support_bridges"] = "0" if _first(v) == "1" else "1"
    if "fill_density" in cfg:
        out["infill_density"] = _num(get("fill_density"), key="fill_density", source=source, base=1.0) \
            if get("fill_density").strip().endswith("%") else num("fill_density", d.infill_density)
    strs = {"fill_pattern": "infill_pattern", "support_material_style": "support_style",
            "support_material_pattern": "support_pattern"}
    for k, f in strs.items():
        v = get(k)
        if v not in (None, ""):
            out[f] = _first(v)
    flav = get("gcode_flavor")
    if flav:
        out["gcode_flavor"] = {"marlinlegacy": "marlin"}.get(flav, flav)
    plain = {"support_material_threshold": "support_threshold_deg", "support_material_spacing": "support_spacing_mm",
             "support_material_interface_spacing": "support_interface_spacing_mm",
             "support_material_contact_distance": "support_top_contact_mm",
             "support_material_bottom_contact_distance": "support_bottom_contact_mm",
             "filament_diameter": "filament_diameter_mm", "filament_density": "filament_density_g_cm3",
             "filament_cost": "filament_cost_per_kg", "perimeter_speed": "perimeter_speed_mm_s",
             "infill_speed": "infill_speed_mm_s", "support_material_speed": "support_speed_mm_s",
             "bridge_speed": "bridge_speed_mm_s", "travel_speed": "travel_speed_mm_s",
             "gap_fill_speed": "gap_fill_speed_mm_s", "max_print_height": "max_height_mm",
             "skirt_distance": "skirt_distance_mm", "slowdown_below_layer_time": "slowdown_below_layer_time_s",
             "min_print_speed": "min_print_speed_mm_s", "retract_length": "retract_length_mm",
             "retract_speed": "retract_speed_mm_s", "temperature": "nozzle_temperature_c",
             "bed_temperature": "bed_temperature_c", "solid_infill_below_area": "solid_infill_below_area_mm2",
             "top_solid_min_thickness": "top_solid_min_thickness_mm",
             "bottom_solid_min_thickness": "bottom_solid_min_thickness_mm"}
    for k, f in plain.items():
        v = get(k)
        if v not in (None, ""):
            out[f] = _num(v, key=k, source=source)
    if out.get("filament_density_g_cm3", 1.0) <= 0:
        out["filament_density_g_cm3"] = d.filament_density_g_cm3  # PrusaSlicer's "unset"
    per = out.get("perimeter_speed_mm_s", d.perimeter_speed_mm_s)
    out["external_perimeter_speed_mm_s"] = num("external_perimeter_speed", d.external_perimeter_speed_mm_s, base=per)
    out["small_perimeter_speed_mm_s"] = num("small_perimeter_speed", d.small_perimeter_speed_mm_s, base=per)
    inf = out.get("infill_speed_mm_s", d.infill_speed_mm_s)
    solid = num("solid_infill_speed", d.solid_infill_speed_mm_s, base=inf)
    out["solid_infill_speed_mm_s"] = solid
    out["top_solid_infill_speed_mm_s"] = num("top_solid_infill_speed", d.top_solid_infill_speed_mm_s, base=solid)
    sup = out.get("support_speed_mm_s", d.support_speed_mm_s)
    out["support_interface_speed_mm_s"] = num("support_material_interface_speed", sup, base=sup)
    out["first_layer_speed_mm_s"] = num("first_layer_speed", d.first_layer_speed_mm_s, base=per)
    ext_w = out["external_perimeter_width_mm"]
    out["support_xy_gap_mm"] = num("support_material_xy_spacing", d.support_xy_gap_mm, base=ext_w)
    for k, f in (("machine_max_acceleration_extruding", "max_accel_mm_s2"),
                 ("machine_max_acceleration_travel", "max_accel_travel_mm_s2"),
                 ("machine_max_acceleration_retracting", "max_accel_retract_mm_s2"),
                 ("machine_max_acceleration_x", "max_accel_x_mm_s2"), ("machine_max_acceleration_y", "max_accel_y_mm_s2"),
                 ("machine_max_acceleration_z", "max_accel_z_mm_s2"), ("machine_max_acceleration_e", "max_accel_e_mm_s2"),
                 ("machine_max_feedrate_x", "max_feedrate_x_mm_s"), ("machine_max_feedrate_y", "max_feedrate_y_mm_s"),
                 ("machine_max_feedrate_z", "max_feedrate_z_mm_s"), ("machine_max_feedrate_e", "max_feedrate_e_mm_s"),
                 ("machine_max_jerk_x", "jerk_x_mm_s"), ("machine_max_jerk_y", "jerk_y_mm_s"),
                 ("machine_max_jerk_z", "jerk_z_mm_s"), ("machine_max_jerk_e", "jerk_e_mm_s"),
                 ("machine_min_extruding_rate", "min_feedrate_mm_s"), ("machine_min_travel_rate", "min_travel_feedrate_mm_s")):
        v = get(k)
        if v not in (None, ""):
            out[f] = _num(v, key=k, source=source)
    da = num("default_acceleration", 0.0)
    if da > 0:
        out["max_accel_mm_s2"] = da
    bed = get("bed_shape")
    if bed:
        try:
            pts = [tuple(float(c) for c in p.split("x")) for p in bed.split(",")]
            xs, ys = [p[0] for p in pts], [p[1] for p in pts]
            out["bed_x_mm"], out["bed_y_mm"] = max(xs) - min(xs), max(ys) - min(ys)
        except ValueError:
            raise ProfileError(f"{source}: key 'bed_shape': expected 'XxY,XxY,...', got {bed!r}") from None
    pname = cfg.get("print_settings_id") or cfg.get("printer_settings_id")
    if pname:
        out["name"] = pname
    ignored = sorted(set(cfg) - used - {"print_settings_id", "printer_settings_id", "filament_settings_id"})
    return out, ignored


def load_prusaslicer_ini(path: str | Path, *, overrides: dict[str, str] | None = None, print_preset=None,
                         filament_preset=None, printer_preset=None) -> tuple[PrinterProfile, list[str]]:
    """A PrusaSlicer config or bundle -> (profile, ignored keys). ``overrides`` are PrusaSlicer keys."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError as exc:
        raise ProfileError(f"{path}: cannot read: {exc.strerror or exc}") from None
    sections = parse_ini(text, source=str(path))
    if any(":" in s for s in sections):
        cfg = flatten_bundle(sections, source=str(path), print_preset=print_preset,
                             filament_preset=filament_preset, printer_preset=printer_preset)
    else:
        cfg = {k: v for sec in sections.values() for k, v in sec.items()}
    cfg.update(overrides or {})
    fields, ignored = prusaslicer_to_fields(cfg, source=str(path))
    fields.setdefault("name", path.stem)
    profile, _ = from_mapping(fields, source=str(path), strict=True)
    return profile, ignored


# -- Cura -----------------------------------------------------------------------------------------------
def _cura_search_dirs(path: Path) -> list[Path]:
    return [path.parent, Path("/usr/share/cura/resources/definitions")]


def _cura_chain(path: Path) -> list[dict]:
    """Definition dicts from the root (fdmprinter) down to ``path``."""
    chain = []
    seen = set()
    current = path
    while True:
        try:
            data = json.loads(current.read_text(encoding="utf-8"))
        except OSError as exc:
            raise ProfileError(f"{current}: cannot read: {exc.strerror or exc}") from None
        except json.JSONDecodeError as exc:
            raise ProfileError(f"{current}: malformed JSON: line {exc.lineno}: {exc.msg}") from None
        if not isinstance(data, dict):
            raise ProfileError(f"{current}: a Cura definition must be a JSON object")
        chain.append(data)
        parent = data.get("inherits")
        if not parent:
            break
        if parent in seen:
            raise ProfileError(f"{path}: 'inherits' cycle through {parent!r}")
        seen.add(parent)
        for d in _cura_search_dirs(path):
            cand = d / f"{parent}.def.json"
            if cand.is_file():
                current = cand
                break
        else:
            raise ProfileError(f"{current}: inherits {parent!r} but {parent}.def.json was not found "
                               f"(looked next to the file and in the Cura resources; run .ci/setup)")
    return chain[::-1]


def _collect_settings(node: dict, out: dict[str, dict]) -> None:
    for key, spec in node.items():
        if not isinstance(spec, dict):
            continue
        if "type" in spec or "default_value" in spec:
            if spec.get("type") != "category":
                out[key] = dict(spec)
        if "children" in spec:
            _collect_settings(spec["children"], out)


class _CuraScope(dict):
    """Lazily evaluates Cura ``value`` expressions; unknown names raise KeyError (-> default_value)."""

    def __init__(self, specs: dict[str, dict], fixed: dict[str, object]):
        super().__init__()
        self.specs, self.fixed, self.busy = specs, fixed, set()
        helpers = {"extruderValue": lambda _e, k: self.value(k), "extruderValues": lambda k: [self.value(k)],
                   "resolveOrValue": lambda k: self.value(k), "defaultExtruderPosition": lambda: 0,
                   "valueFromContainer": lambda *a: 0, "anyExtruderWithMaterial": lambda *a: 0,
                   "anyExtruderNrWithOrDefault": lambda *a: 0, "math": math, "min": min, "max": max, "round": round,
                   "int": int, "float": float, "str": str, "len": len, "sum": sum, "abs": abs, "any": any, "all": all,
                   "bool": bool, "True": True, "False": False, "None": None, "map": map, "list": list}
        self.helpers = helpers

    def value(self, key: str):
        if key in self.fixed:
            return self.fixed[key]
        spec = self.specs.get(key)
        if spec is None:
            raise KeyError(key)
        if "value" in spec and key not in self.busy:
            self.busy.add(key)
            try:
                expr = spec["value"]
                result = eval(compile(str(expr), key, "eval"), {"__builtins__": {}}, self) \
                    if isinstance(expr, str) else expr
                self.fixed[key] = result
                return result
            except Exception:  # noqa: BLE001 - any unsupported expression falls back to default_value
                pass
            finally:
                self.busy.discard(key)
        result = spec.get("default_value")
        self.fixed[key] = result
        return result

    def __missing__(self, key):
        if key in self.helpers:
            return self.helpers[key]
        return self.value(key)


def cura_values(path: str | Path, *, overrides: dict[str, str] | None = None) -> dict[str, object]:
    """Every Cura setting of a definition (evaluated), with ``overrides`` (Cura keys) applied first."""
    path = Path(path)
    specs: dict[str, dict] = {}
    for data in _cura_chain(path):
        _collect_settings(data.get("settings", {}), specs)
        for key, spec in (data.get("overrides") or {}).items():
            if not isinstance(spec, dict):
                raise ProfileError(f"{path}: overrides.{key}: expected an object, got {spec!r}")
            specs.setdefault(key, {}).update(spec)
            if "default_value" in spec and "value" not in spec:
                specs[key].pop("value", None)
    fixed: dict[str, object] = {}
    for k, v in (overrides or {}).items():
        fixed[k] = _cura_literal(v)
    scope = _CuraScope(specs, fixed)
    return {k: scope.value(k) for k in specs}


def _cura_literal(v):
    if not isinstance(v, str):
        return v
    t = v.strip()
    if t.lower() in ("true", "false"):
        return t.lower() == "true"
    try:
        return int(t)
    except ValueError:
        try:
            return float(t)
        except ValueError:
            return t


_CURA_TO_OURS = {
    "layer_height": "layer_height_mm", "layer_height_0": "first_layer_height_mm",
    "machine_nozzle_size": "nozzle_diameter_mm", "line_width": "extrusion_width_mm",
    "wall_line_width_0": "external_perimeter_width_mm", "infill_line_width": "infill_extrusion_width_mm",
    "support_line_width": "support_extrusion_width_mm", "wall_line_count": "perimeters",
    "top_layers": "top_solid_layers", "bottom_layers": "bottom_solid_layers",
    "support_enable": "support_enabled", "support_top_distance": "support_top_contact_mm",
    "support_bottom_distance": "support_bottom_contact_mm", "support_xy_distance": "support_xy_gap_mm",
    "material_diameter": "filament_diameter_mm", "speed_wall_0": "external_perimeter_speed_mm_s",
    "speed_wall_x": "perimeter_speed_mm_s", "speed_infill": "infill_speed_mm_s",
    "speed_topbottom": "solid_infill_speed_mm_s", "speed_support_infill": "support_speed_mm_s",
    "speed_support_interface": "support_interface_speed_mm_s", "speed_travel": "travel_speed_mm_s",
    "speed_layer_0": "first_layer_speed_mm_s", "machine_width": "bed_x_mm", "machine_depth": "bed_y_mm",
    "machine_height": "max_height_mm", "machine_max_acceleration_x": "max_accel_x_mm_s2",
    "machine_max_acceleration_y": "max_accel_y_mm_s2", "machine_max_acceleration_z": "max_accel_z_mm_s2",
    "machine_max_acceleration_e": "max_accel_e_mm_s2", "machine_max_feedrate_x": "max_feedrate_x_mm_s",
    "machine_max_feedrate_y": "max_feedrate_y_mm_s", "machine_max_feedrate_z": "max_feedrate_z_mm_s",
    "machine_max_feedrate_e": "max_feedrate_e_mm_s", "machine_max_jerk_xy": "jerk_x_mm_s",
    "machine_max_jerk_z": "jerk_z_mm_s", "machine_max_jerk_e": "jerk_e_mm_s",
    "retraction_amount": "retract_length_mm", "retraction_speed": "retract_speed_mm_s",
    "cool_min_layer_time": "slowdown_below_layer_time_s", "cool_min_speed": "min_print_speed_mm_s",
    "material_print_temperature": "nozzle_temperature_c", "material_bed_temperature": "bed_temperature_c",
    "skirt_gap": "skirt_distance_mm",
}
_CURA_USED = {"infill_sparse_density", "infill_pattern", "support_angle", "support_line_distance",
              "support_interface_enable", "support_roof_enable", "support_bottom_enable", "support_roof_height",
              "support_bottom_height", "support_roof_line_distance", "support_pattern", "support_type",
              "acceleration_enabled", "acceleration_print", "acceleration_travel", "machine_acceleration",
              "initial_layer_line_width_factor", "adhesion_type", "skirt_line_count", "machine_gcode_flavor"}
_CURA_INFILL = {"grid": "grid", "lines": "rectilinear", "triangles": "triangles", "trihexagon": "stars",
                "cubic": "cubic", "cubicsubdiv": "adaptivecubic", "tetrahedral": "cubic", "quarter_cubic": "cubic",
                "concentric": "concentric", "zigzag": "rectilinear", "cross": "grid", "cross_3d": "grid",
                "gyroid": "gyroid", "lightning": "lightning"}


def load_cura_json(path: str | Path, *, overrides: dict[str, str] | None = None) -> tuple[PrinterProfile, list[str]]:
    """A Cura definition (+ Cura-key overrides) -> (profile, ignored Cura keys)."""
    path = Path(path)
    vals = cura_values(path, overrides=overrides)
    src = str(path)
    out: dict[str, object] = {}
    for ck, ours in _CURA_TO_OURS.items():
        v = vals.get(ck)
        if v is None or v == "":
            continue
        out[ours] = v
    out["jerk_y_mm_s"] = out.get("jerk_x_mm_s", PrinterProfile().jerk_y_mm_s)
    if vals.get("infill_sparse_density") is not None:
        out["infill_density"] = float(vals["infill_sparse_density"]) / 100.0
    if vals.get("infill_pattern"):
        out["infill_pattern"] = _CURA_INFILL.get(str(vals["infill_pattern"]), "grid")
    if vals.get("support_angle") is not None:
        out["support_threshold_deg"] = 90.0 - float(vals["support_angle"])  # Cura: from vertical
    w_sup = float(out.get("support_extrusion_width_mm", PrinterProfile().support_extrusion_width_mm))
    if vals.get("support_line_distance") is not None:
        out["support_spacing_mm"] = max(float(vals["support_line_distance"]) - w_sup, 0.0)
    lh = float(out.get("layer_height_mm", PrinterProfile().layer_height_mm))
    iface_on = bool(vals.get("support_interface_enable", False))
    roof = bool(vals.get("support_roof_enable", iface_on))
    floor = bool(vals.get("support_bottom_enable", iface_on))
    out["support_interface_layers"] = int(round(float(vals.get("support_roof_height") or 0) / lh)) if roof else 0
    out["support_bottom_interface_layers"] = int(round(float(vals.get("support_bottom_height") or 0) / lh)) if floor else 0
    if vals.get("support_roof_line_distance") is not None:
        out["support_interface_spacing_mm"] = max(float(vals["support_roof_line_distance"]) - w_sup, 0.0)
    out["support_pattern"] = "rectilinear-grid" if vals.get("support_pattern") == "grid" else "rectilinear"
    out["support_on_build_plate_only"] = vals.get("support_type") == "buildplate"
    if vals.get("acceleration_enabled") and vals.get("acceleration_print"):
        out["max_accel_mm_s2"] = vals["acceleration_print"]
        out["max_accel_travel_mm_s2"] = vals.get("acceleration_travel") or vals["acceleration_print"]
    elif vals.get("machine_acceleration"):
        out["max_accel_mm_s2"] = out["max_accel_travel_mm_s2"] = vals["machine_acceleration"]
    factor = vals.get("initial_layer_line_width_factor")
    if factor is not None:
        out["first_layer_extrusion_width_mm"] = float(out.get("extrusion_width_mm", 0.4)) * float(factor) / 100.0
    adhesion = vals.get("adhesion_type")
    out["skirt_loops"] = int(vals.get("skirt_line_count") or 1) if adhesion == "skirt" else 0
    flavor = str(vals.get("machine_gcode_flavor", ""))
    out["gcode_flavor"] = "reprap" if "RepRap (RepRap)" in flavor else ("griffin" if flavor == "Griffin" else "marlin")
    out["name"] = str((_cura_chain(path)[-1]).get("name") or path.name.split(".")[0])
    for k in ("support_top_contact_mm", "support_bottom_contact_mm"):
        out.setdefault(k, PrinterProfile().support_top_contact_mm)
    # Cura's first-layer height may exceed our nozzle rule for tiny nozzles; let validate() decide
    profile, _ = from_mapping({k: v for k, v in out.items() if k in PROFILE_FIELDS}, source=src, strict=True)
    chain = _cura_chain(path)
    named = {k for d in chain[1:] for k in (d.get("overrides") or {})} | set(overrides or {})
    ignored = sorted(k for k in named if k not in _CURA_TO_OURS and k not in _CURA_USED)
    return profile, ignored
