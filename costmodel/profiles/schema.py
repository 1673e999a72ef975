"""The printer profile record and its validation (Klipper style: units in every name).

``PrinterProfile`` is the one description of a printer, its slicing settings and its filament that
the layer slicer, the support estimator, the material model, the G-code evaluator and the planner
read. :func:`from_mapping` builds one from ``{field: value}`` on top of a base profile and
:func:`validate` checks every value, naming the key that is wrong. The loaders
(:mod:`costmodel.profiles.loader` for our TOML, :mod:`costmodel.profiles.importers` for PrusaSlicer
.ini and Cura JSON) build on these two and import nothing else from each other.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from costmodel.errors import ProfileError


@dataclass(frozen=True)
class PrinterProfile:
    """A printer, its slicing settings and its filament.

    Angles: ``support_threshold_deg`` is measured from the horizontal (PrusaSlicer's convention):
    a surface whose angle to the horizontal is below it needs support; 0 means "auto" (a region needs
    support where it overhangs the layer below by more than half the external-perimeter width).
    """

    name: str = "default"
    # --- layers and extrusion
    layer_height_mm: float = 0.2
    first_layer_height_mm: float = 0.2
    nozzle_diameter_mm: float = 0.4
    extrusion_width_mm: float = 0.45
    external_perimeter_width_mm: float = 0.45
    infill_extrusion_width_mm: float = 0.45
    support_extrusion_width_mm: float = 0.35
    perimeters: int = 2
    top_solid_layers: int = 5
    bottom_solid_layers: int = 4
    infill_density: float = 0.15  # fraction 0..1
    # --- support (the slope profile)
    support_enabled: bool = True
    support_threshold_deg: float = 0.0  # from horizontal; 0 = auto
    support_spacing_mm: float = 2.0  # distance between support lines
    support_interface_layers: int = 2
    support_interface_spacing_mm: float = 0.2
    support_top_contact_mm: float = 0.2  # z gap between support top and model
    support_bottom_contact_mm: float = 0.2  # z gap between model and support resting on it
    support_xy_gap_mm: float = 0.6  # horizontal gap between support and model walls
    support_on_build_plate_only: bool = False
    # --- filament
    filament_diameter_mm: float = 1.75
    filament_density_g_cm3: float = 1.24
    filament_cost_per_kg: float = 25.0
    # --- speeds (mm/s)
    perimeter_speed_mm_s: float = 45.0
    external_perimeter_speed_mm_s: float = 25.0
    infill_speed_mm_s: float = 80.0
    solid_infill_speed_mm_s: float = 20.0
    top_solid_infill_speed_mm_s: float = 15.0
    support_speed_mm_s: float = 60.0
    support_interface_speed_mm_s: float = 60.0
    bridge_speed_mm_s: float = 60.0
    travel_speed_mm_s: float = 130.0
    first_layer_speed_mm_s: float = 30.0
    # --- machine limits (planner)
    max_accel_mm_s2: float = 1500.0  # printing moves (M204 P/S)
    max_accel_travel_mm_s2: float = 1500.0  # M204 T
    max_accel_retract_mm_s2: float = 1500.0  # M204 R
    max_accel_x_mm_s2: float = 9000.0  # M201
    max_accel_y_mm_s2: float = 9000.0
    max_accel_z_mm_s2: float = 500.0
    max_accel_e_mm_s2: float = 10000.0
    max_feedrate_x_mm_s: float = 500.0  # M203
    max_feedrate_y_mm_s: float = 500.0
    max_feedrate_z_mm_s: float = 12.0
    max_feedrate_e_mm_s: float = 120.0
    jerk_x_mm_s: float = 10.0  # M205 X/Y/Z/E (Marlin classic jerk)
    jerk_y_mm_s: float = 10.0
    jerk_z_mm_s: float = 0.2
    jerk_e_mm_s: float = 2.5
    junction_deviation_mm: float = 0.0  # > 0 selects junction-deviation mode
    square_corner_velocity_mm_s: float = 5.0  # Klipper
    min_feedrate_mm_s: float = 0.0
    min_travel_feedrate_mm_s: float = 0.0
    # --- machine
    bed_x_mm: float = 250.0
    bed_y_mm: float = 210.0
    max_height_mm: float = 210.0
    gcode_flavor: str = "marlin2"
    # --- the cost model's finer slicer settings, all with PrusaSlicer 2.5 meaning
    first_layer_extrusion_width_mm: float = 0.42
    support_style: str = "grid"  # grid | snug (PrusaSlicer support_material_style)
    support_pattern: str = "rectilinear"  # rectilinear | rectilinear-grid | honeycomb
    support_with_sheath: bool = True
    support_bottom_interface_layers: int = -1  # -1 = same as support_interface_layers
    support_bridges: bool = True  # False = PrusaSlicer dont_support_bridges (bridges carry themselves)
    infill_pattern: str = "gyroid"  # PrusaSlicer fill_pattern
    solid_infill_below_area_mm2: float = 70.0  # PrusaSlicer: islands smaller than this get solid infill
    top_solid_min_thickness_mm: float = 0.0
    bottom_solid_min_thickness_mm: float = 0.0
    extra_perimeters: bool = False  # PrusaSlicer extra_perimeters (added on sloping regions)
    skirt_loops: int = 0
    skirt_distance_mm: float = 3.0
    skirt_height_layers: int = 1
    small_perimeter_speed_mm_s: float = 25.0
    gap_fill_speed_mm_s: float = 20.0
    slowdown_below_layer_time_s: float = 5.0  # cooling: slow down layers faster than this
    min_print_speed_mm_s: float = 10.0
    retract_length_mm: float = 0.8
    retract_speed_mm_s: float = 35.0
    nozzle_temperature_c: float = 215.0
    bed_temperature_c: float = 60.0

    def replace(self, **changes) -> "PrinterProfile":
        return dataclasses.replace(self, **changes)

    # -- derived quantities ------------------------------------------------------------------------
    @property
    def support_bottom_interface_layers_effective(self) -> int:
        n = self.support_bottom_interface_layers
        return self.support_interface_layers if n < 0 else n

    @property
    def auto_threshold_deg(self) -> float:
        """The slope (from horizontal) below which PrusaSlicer's auto threshold (0) asks for support:
        a layer stepping out by more than half the external perimeter width, i.e.
        ``atan(layer_height / (0.5 * external_perimeter_width))``."""
        return math.degrees(math.atan2(self.layer_height_mm, 0.5 * self.external_perimeter_width_mm))

    @property
    def effective_threshold_deg(self) -> float:
        """``support_threshold_deg`` with 0 ("auto") resolved (see :attr:`auto_threshold_deg`)."""
        t = self.support_threshold_deg
        return self.auto_threshold_deg if t <= 0 else t

    @property
    def filament_area_mm2(self) -> float:
        return math.pi * (0.5 * self.filament_diameter_mm) ** 2


PROFILE_FIELDS: dict[str, dataclasses.Field] = {f.name: f for f in dataclasses.fields(PrinterProfile)}

# inclusive ranges; a value outside is a ProfileError naming the key
_RANGES: dict[str, tuple[float, float]] = {
    "layer_height_mm": (0.01, 2.0),
    "first_layer_height_mm": (0.01, 2.0),
    "nozzle_diameter_mm": (0.05, 3.0),
    "extrusion_width_mm": (0.05, 5.0),
    "external_perimeter_width_mm": (0.05, 5.0),
    "infill_extrusion_width_mm": (0.05, 5.0),
    "support_extrusion_width_mm": (0.05, 5.0),
    "first_layer_extrusion_width_mm": (0.05, 5.0),
    "perimeters": (0, 100),
    "top_solid_layers": (0, 1000),
    "bottom_solid_layers": (0, 1000),
    "infill_density": (0.0, 1.0),
    "support_threshold_deg": (0.0, 90.0),
    "support_spacing_mm": (0.0, 100.0),
    "support_interface_layers": (0, 100),
    "support_bottom_interface_layers": (-1, 100),
    "support_interface_spacing_mm": (0.0, 100.0),
    "support_top_contact_mm": (0.0, 10.0),
    "support_bottom_contact_mm": (0.0, 10.0),
    "support_xy_gap_mm": (0.0, 50.0),
    "filament_diameter_mm": (0.1, 10.0),
    "filament_density_g_cm3": (0.1, 25.0),
    "filament_cost_per_kg": (0.0, 1e6),
    "skirt_loops": (0, 100),
    "skirt_distance_mm": (0.0, 1000.0),
    "skirt_height_layers": (0, 100000),
    "slowdown_below_layer_time_s": (0.0, 3600.0),
    "min_print_speed_mm_s": (0.0, 10000.0),
    "retract_length_mm": (0.0, 100.0),
    "retract_speed_mm_s": (0.0, 10000.0),
    "nozzle_temperature_c": (0.0, 600.0),
    "bed_temperature_c": (0.0, 300.0),
    "bed_x_mm": (1.0, 1e5),
    "bed_y_mm": (1.0, 1e5),
    "max_height_mm": (1.0, 1e5),
    "junction_deviation_mm": (0.0, 10.0),
    "top_solid_min_thickness_mm": (0.0, 1000.0),
    "solid_infill_below_area_mm2": (0.0, 1e6),
    "bottom_solid_min_thickness_mm": (0.0, 1000.0),
}
_POSITIVE_SUFFIXES = ("_speed_mm_s",)
_NONNEG_SUFFIXES = ("_mm_s2", "_mm_s", "_mm")
_CHOICES: dict[str, tuple[str, ...]] = {
    "support_style": ("grid", "snug", "organic"),
    "support_pattern": ("rectilinear", "rectilinear-grid", "honeycomb"),
    "gcode_flavor": ("marlin", "marlin2", "marlinlegacy", "reprap", "reprapfirmware", "klipper", "repetier",
                     "teacup", "makerware", "sailfish", "mach3", "machinekit", "smoothie", "griffin",
                     "ultigcode", "no-extrusion"),
}


def _coerce(key: str, value, *, source: str) -> object:
    """Convert ``value`` to the type of field ``key`` (strings accepted), or a ProfileError naming it."""
    field = PROFILE_FIELDS[key]
    default = field.default
    try:
        if isinstance(default, bool):
            if isinstance(value, bool):
                return value
            text = str(value).strip().lower()
            if text in ("1", "true", "yes", "on"):
                return True
            if text in ("0", "false", "no", "off"):
                return False
            raise ValueError(value)
        if isinstance(default, int):
            if isinstance(value, bool):
                raise ValueError(value)
            f = float(value)
            if f != int(f):
                raise ValueError(value)
            return int(f)
        if isinstance(default, float):
            if isinstance(value, bool):
                raise ValueError(value)
            f = float(value)
            if not math.isfinite(f):
                raise ValueError(value)
            return f
        return str(value)
    except (TypeError, ValueError):
        kind = type(default).__name__
        raise ProfileError(f"{source}: key {key!r}: expected {kind}, got {value!r}") from None


def validate(profile: PrinterProfile, *, source: str = "profile") -> PrinterProfile:
    """Check every value's range; a ProfileError names ``source`` and the key. Returns ``profile``."""
    for key, field in PROFILE_FIELDS.items():
        value = getattr(profile, key)
        if isinstance(field.default, bool):
            if not isinstance(value, bool):
                raise ProfileError(f"{source}: key {key!r}: expected bool, got {value!r}")
            continue
        if isinstance(field.default, (int, float)):
            if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
                raise ProfileError(f"{source}: key {key!r}: expected a finite number, got {value!r}")
            lo_hi = _RANGES.get(key)
            if lo_hi is None:
                if key.endswith(_POSITIVE_SUFFIXES):
                    lo_hi = (1e-6, 1e6)
                elif key.endswith(_NONNEG_SUFFIXES):
                    lo_hi = (0.0, 1e7)
            if lo_hi is not None and not (lo_hi[0] <= value <= lo_hi[1]):
                raise ProfileError(f"{source}: key {key!r}: {value!r} is out of range [{lo_hi[0]:g}, {lo_hi[1]:g}]")
        elif key in _CHOICES and value not in _CHOICES[key]:
            raise ProfileError(f"{source}: key {key!r}: {value!r} is not one of {', '.join(_CHOICES[key])}")
    if profile.first_layer_height_mm > 1.5 * max(profile.nozzle_diameter_mm, profile.layer_height_mm) + 1e-9:
        raise ProfileError(f"{source}: key 'first_layer_height_mm': {profile.first_layer_height_mm} is thicker than "
                           f"the nozzle allows ({profile.nozzle_diameter_mm} mm nozzle)")
    if profile.layer_height_mm > profile.nozzle_diameter_mm + 1e-9:
        raise ProfileError(f"{source}: key 'layer_height_mm': {profile.layer_height_mm} is thicker than the nozzle "
                           f"({profile.nozzle_diameter_mm} mm)")
    return profile


def from_mapping(values: dict, *, base: PrinterProfile | None = None, source: str = "profile",
                 strict: bool = True) -> tuple[PrinterProfile, list[str]]:
    """Build a profile from ``{field: value}`` on top of ``base``; returns (profile, ignored keys).

    ``strict``: unknown keys are a ProfileError (our TOML); otherwise they are returned as ignored.
    """
    base = base or PrinterProfile()
    changes: dict[str, object] = {}
    ignored: list[str] = []
    for key, value in values.items():
        if key not in PROFILE_FIELDS:
            if strict:
                raise ProfileError(f"{source}: unknown key {key!r}")
            ignored.append(key)
            continue
        changes[key] = _coerce(key, value, source=source)
    return validate(dataclasses.replace(base, **changes), source=source), ignored
