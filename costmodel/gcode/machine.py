"""Machine state of the G-code evaluator: positioning modes, units and the planner's limits, as set
by the embedded config, the profile and the rare commands (G90/G91, M82/M83, G20/G21, M201, M203,
M204, M205, M220, M566, Klipper's SET_VELOCITY_LIMIT), one snapshot row per change.
"""
from __future__ import annotations

import gzip
import os
import re

import numpy as np

from . import lex
from .config import CURA_DEFAULT_LIMITS, PRUSA_DEFAULT_LIMITS, EmbeddedInfo
from .planner import Junction
from ..profiles.schema import PrinterProfile

_K = lex.command_key
_COL = lex.PARAM_COLUMN
PRUSA_FAMILY = ("PrusaSlicer", "SuperSlicer", "Slic3r", "OrcaSlicer", "BambuStudio")

_COLUMNS = ["rel_xyz", "rel_e", "e_local_rel", "scale", "speed_factor", "accel", "travel_accel", "retract_accel",
            "max_acc_x", "max_acc_y", "max_acc_z", "max_acc_e", "max_feed_x", "max_feed_y", "max_feed_z",
            "max_feed_e", "jerk_x", "jerk_y", "jerk_z", "jerk_e", "min_feed", "min_travel_feed", "corner",
            "cap_accel", "cap_travel", "tool"]

# commands that are understood and do not change anything the evaluator tracks
_NOOP = {_K(c[0], int(c[1:])) for c in (
    "G10 G11 G17 G18 G19 G21 G22 G23 G29 G30 G31 G32 G34 G80 G81 G82 G53 G54 G55 G56 G57 G58 G59 G60 G61 G425 "
    "M0 M1 M17 M18 M20 M21 M22 M23 M24 M25 M26 M27 M28 M29 M30 M31 M32 M42 M73 M75 M76 M77 M78 M80 M81 M84 "
    "M85 M92 M104 M105 M106 M107 M108 M109 M110 M111 M112 M113 M114 M115 M116 M117 M118 M119 M120 M121 M140 "
    "M141 M142 M143 M145 M149 M150 M154 M155 M163 M164 M165 M190 M191 M200 M206 M207 M208 M209 M211 M217 "
    "M218 M221 M226 M240 M250 M260 M261 M280 M281 M290 M300 M301 M302 M303 M304 M305 M350 M351 M355 M360 "
    "M400 M401 M402 M404 M405 M406 M407 M410 M412 M413 M420 M421 M422 M428 M486 M500 M501 M502 M503 M504 "
    "M510 M511 M512 M524 M540 M569 M572 M575 M593 M600 M603 M605 M665 M666 M672 M701 M702 M710 M808 M851 "
    "M852 M860 M861 M862 M863 M864 M865 M866 M867 M868 M869 M871 M876 M900 M906 M907 M908 M909 M910 M911 "
    "M912 M913 M914 M915 M916 M917 M918 M928 M951 M993 M994 M995 M997 M999 M117 M118 M983 M1002 M960 M981 "
    "M982 M620 M621 M622 M623 M624 M625 M630 M631 M632 M633 M970 M971 M972 M973 M974 M975 M1003 M141 M191 "
    "M204 M201 M203 M205 M220 M566 G20 G90 G91 M82 M83 G4").split()}
_EXT_NOOP = {"EXCLUDE_OBJECT_DEFINE", "EXCLUDE_OBJECT_START", "EXCLUDE_OBJECT_END", "EXCLUDE_OBJECT",
             "PRINT_START", "PRINT_END", "START_PRINT", "END_PRINT", "BED_MESH_CALIBRATE", "BED_MESH_PROFILE",
             "SET_PRESSURE_ADVANCE", "SET_RETRACTION", "TIMELAPSE_TAKE_FRAME", "SET_GCODE_OFFSET",
             "SET_FAN_SPEED", "SET_HEATER_TEMPERATURE", "TEMPERATURE_WAIT", "SET_PRINT_STATS_INFO",
             "M486", "SET_IDLE_TIMEOUT", "SAVE_GCODE_STATE", "RESTORE_GCODE_STATE", "CLEAR_PAUSE", "PAUSE",
             "RESUME", "SET_LED", "SET_EXTRUDER_ROTATION_DISTANCE", "ACTIVATE_EXTRUDER", "SYNC_EXTRUDER_MOTION",
             "SET_INPUT_SHAPER", "SET_SKEW", "SKEW_PROFILE", "SET_Z_FAN_SPEED", "QUAD_GANTRY_LEVEL", "Z_TILT_ADJUST"}


class Machine:
    """Current machine settings (a float vector, see :attr:`columns`) and what set them."""

    columns = {name: i for i, name in enumerate(_COLUMNS)}

    def __init__(self, vec: np.ndarray, *, flavor: str, junction: Junction, limits_from: str,
                 filament_diameter_mm: float, density_g_cm3: float, cost_per_kg: float, slicer: str):
        self.vec = vec
        self.flavor = flavor
        self.junction = junction
        self.limits_from = limits_from
        self.filament_diameter_mm = filament_diameter_mm
        self.density_g_cm3 = density_g_cm3
        self.cost_per_kg = cost_per_kg
        self.slicer = slicer
        self.unterminated = False

    def _set(self, name, value) -> None:
        self.vec[self.columns[name]] = value

    def _get(self, name) -> float:
        return float(self.vec[self.columns[name]])

    def _accel(self, value: float, cap: str) -> float:
        c = self._get(cap)
        return value if c <= 0 else min(value, c)

    def run_events(self, tok: lex.Tokens, events: np.ndarray, unknown: dict[str, int]):
        """Apply the rare commands at line indices ``events`` in order.

        Returns ``(snap_lines (k+1,), snaps (k+1, ncol), syncs)``: the machine state in force from
        each snapshot line on (the first is the state at the chunk start, line -1), and
        ``(line, dwell_s)`` of each synchronising command (dwell, tool change).
        """
        lines = [-1]
        snaps = [self.vec.copy()]
        syncs: list[tuple[int, float]] = []
        cmds = tok.cmd[events]
        # fast path: drop commands that cannot change anything
        keep = ~lex.command_in(cmds, _NOOP_UNTRACKED)
        events, cmds = events[keep], cmds[keep]
        for i, c in zip(events.tolist(), cmds.tolist()):
            changed = self._event(tok, i, c, syncs, unknown)
            if changed:
                lines.append(i)
                snaps.append(self.vec.copy())
        return np.asarray(lines, np.int64), np.asarray(snaps), syncs

    def _event(self, tok, i, c, syncs, unknown) -> bool:
        v = tok.values[:, i]

        def val(letter):
            x = v[_COL[letter]]
            return None if x != x else float(x)

        if c == -2:
            return self._extended(tok.code(i), unknown)
        letter, num = chr(c >> 16), c & 0xFFFF
        if letter == "G":
            if num == 90:
                self._set("rel_xyz", 0)
                self._set("rel_e", self._get("e_local_rel"))
            elif num == 91:
                self._set("rel_xyz", 1)
                self._set("rel_e", 1)
            elif num == 20:
                self._set("scale", 25.4)
            elif num == 21:
                self._set("scale", 1.0)
            elif num == 4:
                p, s = val("P"), val("S")
                dwell = (p or 0.0) / 1000.0 + (s or 0.0)
                syncs.append((i, max(dwell, 0.0) if np.isfinite(dwell) else 0.0))
                return False
            else:
                return self._unknown(c, unknown)
            return True
        if letter == "M":
            if num == 82:
                self._set("e_local_rel", 0)
                self._set("rel_e", self._get("rel_xyz"))
            elif num == 83:
                self._set("e_local_rel", 1)
                self._set("rel_e", 1)
            elif num == 201:
                for k, a in enumerate("XYZE"):
                    x = val(a)
                    if x is not None and x > 0:
                        self.vec[self.columns["max_acc_x"] + k] = x
            elif num == 203:
                f = 1.0 / 60.0 if self.flavor == "reprapfirmware" else 1.0
                for k, a in enumerate("XYZE"):
                    x = val(a)
                    if x is not None and x > 0:
                        self.vec[self.columns["max_feed_x"] + k] = x * f
            elif num == 204:
                s, p, r, t = val("S"), val("P"), val("R"), val("T")
                if s is not None and s > 0:  # legacy format: S print (and travel), T retract
                    self._set("accel", self._accel(s, "cap_accel"))
                    self._set("travel_accel", self._accel(s, "cap_travel"))
                    if t is not None and t > 0:
                        self._set("retract_accel", t)
                else:
                    if p is not None and p > 0:
                        self._set("accel", self._accel(p, "cap_accel"))
                    if r is not None and r > 0:
                        self._set("retract_accel", r)
                    if t is not None and t > 0:
                        self._set("travel_accel", self._accel(t, "cap_travel"))
            elif num == 205:
                x, y, z, e = val("X"), val("Y"), val("Z"), val("E")
                if x is not None and x >= 0:
                    self._set("jerk_x", x)
                    self._set("jerk_y", x)
                if y is not None and y >= 0:
                    self._set("jerk_y", y)
                if z is not None and z >= 0:
                    self._set("jerk_z", z)
                if e is not None and e >= 0:
                    self._set("jerk_e", e)
                s, t = val("S"), val("T")
                if s is not None and s >= 0:
                    self._set("min_feed", s)
                if t is not None and t >= 0:
                    self._set("min_travel_feed", t)
                j = _junction_dev(tok.code(i))
                if j is not None and self.junction is Junction.JUNCTION_DEVIATION:
                    self._set("corner", j)
            elif num == 566:
                for k, a in enumerate("XYZE"):
                    x = val(a)
                    if x is not None and x >= 0:
                        self.vec[self.columns["jerk_x"] + k] = x / 60.0
            elif num == 220:
                s = val("S")
                if s is not None and s > 0:
                    self._set("speed_factor", s / 100.0)
            else:
                return self._unknown(c, unknown)
            return True
        if letter == "T":
            if num != int(self._get("tool")):
                self._set("tool", num)
                syncs.append((i, 0.0))
                return True
            return False
        return self._unknown(c, unknown)

    def _unknown(self, c, unknown) -> bool:
        name = lex.command_name(c)
        unknown[name] = unknown.get(name, 0) + 1
        return False

    def _extended(self, code: bytes, unknown) -> bool:
        text = code.decode("utf-8", "replace").strip()
        word = text.split(None, 1)[0].upper() if text else ""
        if word == "SET_VELOCITY_LIMIT":
            changed = False
            for key, value in re.findall(r"([A-Z_]+)\s*=\s*([-+]?\d*\.?\d+)", text.upper()):
                x = float(value)
                if x <= 0:
                    continue
                if key == "ACCEL":
                    self._set("accel", x)
                    self._set("travel_accel", x)
                    changed = True
                elif key == "VELOCITY":
                    self._set("max_feed_x", x)
                    self._set("max_feed_y", x)
                    changed = True
                elif key == "SQUARE_CORNER_VELOCITY" and self.junction is Junction.KLIPPER:
                    self._set("corner", x)
                    changed = True
            return changed
        if word in _EXT_NOOP or word.startswith(("EXCLUDE_OBJECT", "_")):
            return False
        key = word[:32] if word else "?"
        unknown[key] = unknown.get(key, 0) + 1
        return False

    def truncated(self, info: EmbeddedInfo, saw_any: bool) -> bool:
        if not saw_any:
            return False
        if info.slicer in PRUSA_FAMILY or info.slicer == "Cura":
            return not info.saw_end
        return self.unterminated


_NOOP_UNTRACKED = np.array(sorted(_NOOP - {_K(c[0], int(c[1:])) for c in
                                           "M204 M201 M203 M205 M220 M566 G20 G21 G90 G91 M82 M83 G4".split()}),
                           np.int32)


def _junction_dev(code: bytes) -> float | None:
    m = re.search(rb"[Jj]\s*([-+]?\d*\.?\d+)", code[4:])
    return float(m.group(1)) if m else None


def _normal_flavor(text: str) -> str:
    t = text.strip().lower().replace(" ", "").replace("-", "")
    if t.startswith("marlin2") or t == "marlinfirmware":
        return "marlin2"
    if "klipper" in t:
        return "klipper"
    if "reprapfirmware" in t or t in ("rrf", "reprapfirmware"):
        return "reprapfirmware"
    if t.startswith("marlin") and t != "marlinlegacy":
        return "marlin"
    if t == "marlinlegacy":
        return "marlin"
    if "reprap" in t or "sprinter" in t:
        return "reprap"
    return t or "unknown"


def initial_machine(profile: PrinterProfile, info: EmbeddedInfo) -> Machine:
    """The machine at the start of the file: limits from the embedded config, else the profile."""
    cfg = info.number
    slicer = info.slicer
    flavor = _normal_flavor(info.config.get("gcode_flavor", "") or str(info.reported.get("flavor", ""))
                            or profile.gcode_flavor)
    p = profile
    lim = {"max_acc": (p.max_accel_x_mm_s2, p.max_accel_y_mm_s2, p.max_accel_z_mm_s2, p.max_accel_e_mm_s2),
           "max_feed": (p.max_feedrate_x_mm_s, p.max_feedrate_y_mm_s, p.max_feedrate_z_mm_s, p.max_feedrate_e_mm_s),
           "jerk": (p.jerk_x_mm_s, p.jerk_y_mm_s, p.jerk_z_mm_s, p.jerk_e_mm_s),
           "accel": p.max_accel_mm_s2, "retract_accel": p.max_accel_retract_mm_s2,
           "travel_accel": p.max_accel_travel_mm_s2, "min_feed": p.min_feedrate_mm_s,
           "min_travel_feed": p.min_travel_feedrate_mm_s}
    caps = (0.0, 0.0)
    limits_from = "profile"
    if slicer in PRUSA_FAMILY and "machine_max_acceleration_x" in info.config:
        usage = info.config.get("machine_limits_usage", "emit_to_gcode").strip()
        if usage != "ignore" and flavor in ("marlin", "marlin2", "reprapfirmware", "klipper"):
            def num(key, default):
                x = cfg(key)
                return default if x is None else x
            d = PRUSA_DEFAULT_LIMITS
            travel_key = "machine_max_acceleration_extruding" if flavor in ("marlin", "klipper") \
                else "machine_max_acceleration_travel"
            ext = num("machine_max_acceleration_extruding", 0.0)
            trv = num(travel_key, 0.0)
            ret = num("machine_max_acceleration_retracting", 0.0)
            lim = {"max_acc": tuple(num(f"machine_max_acceleration_{a}", d["max_acc"][k]) for k, a in enumerate("xyze")),
                   "max_feed": tuple(num(f"machine_max_feedrate_{a}", d["max_feed"][k]) for k, a in enumerate("xyze")),
                   "jerk": (num("machine_max_jerk_x", 10.0), num("machine_max_jerk_y", 10.0), d["jerk"][2],
                            num("machine_max_jerk_e", 2.5)),
                   "accel": ext if ext > 0 else d["accel"], "retract_accel": ret if ret > 0 else d["retract_accel"],
                   "travel_accel": trv if trv > 0 else d["travel_accel"],
                   "min_feed": num("machine_min_extruding_rate", 0.0),
                   "min_travel_feed": num("machine_min_travel_rate", 0.0)}
            caps = (ext, trv)
            limits_from = "config"
        else:
            lim = dict(PRUSA_DEFAULT_LIMITS)
            caps = (lim["accel"], lim["travel_accel"])
            limits_from = "slicer defaults"
    elif slicer == "Cura":
        d = CURA_DEFAULT_LIMITS

        def cnum(key, default):
            x = cfg(key)
            return default if x is None else x
        acc = cnum("machine_acceleration", d["accel"])
        jxy = cnum("machine_max_jerk_xy", d["jerk"][0])
        lim = {"max_acc": tuple(cnum(f"machine_max_acceleration_{a}", d["max_acc"][k]) for k, a in enumerate("xyze")),
               "max_feed": tuple(cnum(f"machine_max_feedrate_{a}", d["max_feed"][k]) for k, a in enumerate("xyze")),
               "jerk": (jxy, jxy, cnum("machine_max_jerk_z", d["jerk"][2]), cnum("machine_max_jerk_e", d["jerk"][3])),
               "accel": acc, "retract_accel": acc, "travel_accel": acc,
               "min_feed": cnum("machine_minimum_feedrate", 0.0), "min_travel_feed": cnum("machine_minimum_feedrate", 0.0)}
        limits_from = "config" if info.config else "slicer defaults"
    if slicer in PRUSA_FAMILY:
        junction = Junction.PRUSA
    elif slicer == "Cura":
        junction = Junction.CURA
    elif p.junction_deviation_mm > 0:
        junction = Junction.JUNCTION_DEVIATION
    elif flavor == "klipper" or p.gcode_flavor == "klipper":
        junction = Junction.KLIPPER
    else:
        junction = Junction.MARLIN_JERK
    corner = p.junction_deviation_mm if junction is Junction.JUNCTION_DEVIATION else p.square_corner_velocity_mm_s
    rel_e = 0.0  # firmware default; slicers write M83 for relative E
    vec = np.zeros(len(_COLUMNS))
    vals = {"rel_xyz": 0.0, "rel_e": rel_e, "e_local_rel": rel_e, "scale": 1.0, "speed_factor": 1.0,
            "accel": lim["accel"], "travel_accel": lim["travel_accel"], "retract_accel": lim["retract_accel"],
            "min_feed": lim["min_feed"], "min_travel_feed": lim["min_travel_feed"], "corner": corner,
            "cap_accel": caps[0], "cap_travel": caps[1], "tool": 0.0}
    for k, a in enumerate("xyze"):
        vals[f"max_acc_{a}"] = lim["max_acc"][k]
        vals[f"max_feed_{a}"] = lim["max_feed"][k]
        vals[f"jerk_{a}"] = lim["jerk"][k]
    for k, x in vals.items():
        vec[Machine.columns[k]] = float(x)
    # material: embedded config first, then the profile
    dens = cfg("filament_density") or cfg("material_density")
    dia = cfg("filament_diameter") or cfg("material_diameter")
    price = cfg("filament_cost")
    return Machine(vec, flavor=flavor, junction=junction, limits_from=limits_from,
                   filament_diameter_mm=dia if dia and dia > 0 else p.filament_diameter_mm,
                   density_g_cm3=dens if dens and dens > 0 else p.filament_density_g_cm3,
                   cost_per_kg=price if price and price > 0 else p.filament_cost_per_kg, slicer=slicer)


HEAD_BYTES = 1 << 16
TAIL_BYTES = 1 << 19


def prescan(path: str, info: EmbeddedInfo) -> None:
    """Read the head and the tail of a file for its embedded config (it is at the end of
    PrusaSlicer, Orca and Cura files, but the limits are needed from the first move)."""
    tmp = EmbeddedInfo()
    try:
        with open(path, "rb") as fh:
            magic = fh.read(2)
            fh.seek(0)
            if magic == b"\x1f\x8b":
                head, tail = _gz_head_tail(fh)
            else:
                head = fh.read(HEAD_BYTES)
                size = os.fstat(fh.fileno()).st_size
                if size > HEAD_BYTES:
                    fh.seek(max(size - TAIL_BYTES, HEAD_BYTES))
                    tail = fh.read()
                else:
                    tail = b""
    except (OSError, EOFError, gzip.BadGzipFile):
        return  # the streaming pass reports unreadable files
    if b"\0" in head[:65536]:
        return
    tmp.scan(head[: head.rfind(b"\n") + 1] if b"\n" in head else head, first=True)
    if tail:
        cut = tail.find(b"\n")
        tmp.scan(tail[cut + 1:] if cut >= 0 else b"", first=False)
    tmp.finish()
    info.config.update(tmp.config)
    info.slicer, info.slicer_version = tmp.slicer, tmp.slicer_version
    for k, v in tmp.reported.items():
        info.reported.setdefault(k, v)


def _gz_head_tail(fh):
    gz = gzip.GzipFile(fileobj=fh)
    head = gz.read(HEAD_BYTES)
    tail = b""
    while True:
        piece = gz.read(1 << 20)
        if not piece:
            break
        tail = (tail + piece)[-TAIL_BYTES:]
    return head, tail
