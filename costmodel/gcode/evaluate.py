"""Streaming, vectorised G-code cost evaluator: filament, volume, mass, money and print time,
per normalised feature type and per layer, side by side with what the slicer itself reported.

>>> cost = evaluate_gcode("part.gcode")                    # doctest: +SKIP
>>> cost.filament_mm, cost.time_s, cost.per_feature["support"]["mass_g"]   # doctest: +SKIP

The file is read in chunks of about 1 MiB; each chunk is tokenized with numpy
(:mod:`costmodel.gcode.lex`), positions are rebuilt with cumulative sums that restart at absolute
values and ``G92`` resets, extrusion is the part of the net E motion that goes beyond its running
maximum (so retractions and the unretractions that refill them are not extrusion; this equals the
slicer's "filament used"), and moves go to the streaming trapezoid planner
(:mod:`costmodel.gcode.planner`). Only rare commands (mode changes, ``M20x`` limits) are read one by one.
Memory is bounded by the chunk size.
"""
from __future__ import annotations

import math
import os
from collections import deque
from dataclasses import dataclass, field
from typing import Iterable

import numpy as np

from . import lex, reading
from ..errors import GcodeError
from .arcs import expand_arcs
from .config import TRAILER_BYTES, EmbeddedInfo
from .features import CUSTOM, FEATURES, N_BUCKETS, OTHER, TRAVEL, find_markers
from .machine import Machine, initial_machine, prescan
from .positions import ffill, rebuild_positions
from .tally import Tally, line_ffill, markers_before
from .planner import Blocks, Junction, Planner
from ..profiles.schema import PrinterProfile
from ..jsonsafe import json_safe

_K = lex.command_key
G0, G1, G2, G3, G4, G28, G92 = (_K("G", n) for n in (0, 1, 2, 3, 4, 28, 92))
_MOTION = np.array(sorted([G0, G1, G2, G3, G28, G92]), np.int32)  # rows that move or set the position
_COL = lex.PARAM_COLUMN


@dataclass
class GcodeCost:
    """What a G-code file costs. Lengths in mm of filament, volume mm³, mass g, money in the
    profile's currency, time s. ``per_feature`` maps every normalised feature name to its totals
    (they add up to the totals); ``layers`` lists per-layer totals in print order.

    Like the slicers' own "filament used", the totals leave out what the custom start/end G-code
    extrudes (purge lines, primes: PrusaSlicer's ``;TYPE:Custom`` sections, Cura's start G-code);
    that is ``custom_gcode_filament_mm``. Its time is in the total (and in ``other``) for the
    PrusaSlicer family, whose estimate includes it; Cura's estimate leaves the start/end G-code
    out, and so does ours for Cura files (``custom_gcode_time_excluded_s``)."""

    source: str
    filament_mm: float
    volume_mm3: float
    mass_g: float
    cost: float
    time_s: float
    per_feature: dict[str, dict[str, float]]
    layers: list[dict[str, float]]
    slicer_reported: dict[str, object]
    unknown_commands: dict[str, int]
    truncated: bool
    slicer: str
    flavor: str
    junction: str
    filament_diameter_mm: float
    density_g_cm3: float
    cost_per_kg: float
    custom_gcode_filament_mm: float = 0.0
    custom_gcode_time_excluded_s: float = 0.0
    lines: int = 0
    moves: int = 0
    limits_from: str = "profile"
    warnings: list[str] = field(default_factory=list)

    @property
    def support_filament_mm(self) -> float:
        return sum(self.per_feature[f]["filament_mm"] for f in ("support", "support_interface"))

    def to_dict(self) -> dict:
        """A JSON-ready dict (no NaN: a time that was not estimated is ``None``)."""
        out = json_safe({
            "schema": "slicerplug.gcode_cost/1",
            "source": self.source,
            "slicer": self.slicer, "flavor": self.flavor, "junction": self.junction,
            "filament_mm": self.filament_mm, "volume_mm3": self.volume_mm3, "mass_g": self.mass_g,
            "cost": self.cost, "time_s": self.time_s,
            "support_filament_mm": self.support_filament_mm,
            "custom_gcode_filament_mm": self.custom_gcode_filament_mm,
            "custom_gcode_time_excluded_s": self.custom_gcode_time_excluded_s,
            "per_feature": self.per_feature,
            "layers": [],
            "slicer_reported": dict(self.slicer_reported),
            "unknown_commands": dict(self.unknown_commands),
            "truncated": self.truncated,
            "material": {"filament_diameter_mm": self.filament_diameter_mm, "density_g_cm3": self.density_g_cm3,
                         "cost_per_kg": self.cost_per_kg},
            "limits_from": self.limits_from,
            "lines": self.lines, "moves": self.moves,
            "warnings": list(self.warnings),
        })
        out["layers"] = [_plain_row(row) for row in self.layers]
        return out


class _Evaluator:
    def __init__(self, name: str, profile: PrinterProfile, info: EmbeddedInfo, *, planner: bool,
                 junction: Junction | None):
        self.name = name
        self.profile = profile
        self.info = info
        self.m: Machine = initial_machine(profile, info)
        self.junction = junction or self.m.junction
        self.planner = Planner(junction=self.junction) if planner else None
        self.want = lex.PARAMS if planner else "ZE"  # without a time estimate only E (and Z) matter
        self.tally = Tally()
        self.pos = np.zeros(4)  # logical X Y Z E
        self.net_e = 0.0
        self.max_e = 0.0
        self.feed = 0.0  # mm/min, logical units
        self.feature = OTHER
        self.layer = 0
        self.layer_has_moves = False
        self.layer_markers = 0
        self.unknown: dict[str, int] = {}
        self.lines = 0
        self.moves = 0
        self.extra_time = np.zeros(N_BUCKETS)
        # Cura marks no custom G-code: what comes before its first layer is its start G-code
        self.cura = info.slicer == "Cura"
        self.feature = CUSTOM if self.cura else OTHER
        # Cura's own estimate leaves its start/end G-code out; PrusaSlicer's includes it
        self.tally.count_custom_time = not self.cura

    # ------------------------------------------------------------------ one chunk
    def chunk(self, buf: bytes) -> None:
        tok = lex.tokenize(buf, want=self.want)
        n = tok.n
        self.lines += n
        cmd = tok.cmd
        feat_lines, feat_ids, layer_lines = find_markers(buf, tok.starts, cura=self.cura, tokens=tok)
        ismotion = lex.command_in(cmd, _MOTION)
        rows = np.flatnonzero(ismotion)
        events = np.flatnonzero(~ismotion & (cmd != -1))
        # rare commands, in order: machine state snapshots and sync points
        snap_lines, snaps, syncs = self.m.run_events(tok, events, self.unknown)
        if rows.size == 0 and not syncs:
            self._advance_markers(feat_lines, feat_ids, layer_lines, rows)
            return
        # feature and layer in force at each row
        feat = line_ffill(n, feat_lines, feat_ids, self.feature, rows).astype(np.int64)
        layer = self._layers(layer_lines, rows)
        if feat_lines.size:
            self.feature = int(feat_ids[-1])
        # snapshot index of each row (0 = the state at the chunk start)
        s = markers_before(snap_lines[1:], rows) if snap_lines.size > 1 else np.zeros(rows.size, np.int64)
        self._moves(tok, rows, cmd.take(rows), snaps, s, feat, layer, syncs)

    def _layers(self, layer_lines, rows):
        """Layer index of each row (line index); a marker with no move since the previous one is
        the same layer (slicers that write two kinds of markers), moves before the first marker
        are layer 0."""
        if layer_lines.size == 0:
            if rows.size:
                self.layer_has_moves = True
            return np.full(rows.size, self.layer, np.int64)
        k = markers_before(layer_lines, rows)  # markers of this chunk before each row
        counts = np.bincount(k, minlength=layer_lines.size + 1)
        moved = self.layer_has_moves or counts[0] > 0
        cur = self.layer
        ids = np.empty(layer_lines.size, np.int64)
        for j in range(layer_lines.size):
            if moved or self.layer_markers == 0:
                cur += 1
                moved = False
            self.layer_markers += 1
            ids[j] = cur
            moved = moved or counts[j + 1] > 0
        lookup = np.empty(ids.size + 1, np.int64)
        lookup[0] = self.layer
        lookup[1:] = ids
        self.layer = cur
        self.layer_has_moves = moved
        return lookup[k]

    def _advance_markers(self, feat_lines, feat_ids, layer_lines, rows):
        if feat_lines.size:
            self.feature = int(feat_ids[-1])
        if layer_lines.size:
            self._layers(layer_lines, rows)

    def _moves(self, tok, rows, rcmd, snaps, s, feat, layer, syncs) -> None:
        """Positions, extrusion and (with the planner) the time of a chunk's motion ``rows``."""
        if rows.size == 0:
            for _line, dwell in syncs:
                if self.planner is not None:
                    self.tally.add_time(*self.planner.finish())
                self.extra_time[self.feature] += dwell
            return
        state = _SnapshotColumns(snaps, s)
        scale = state.rows("scale")
        unit = np.ndim(scale) == 0 and scale == 1.0
        newpos, delta = self._positions(tok, rows, rcmd, state, scale)
        extr, self.net_e, self.max_e = extrusion_beyond_max(delta[3], net_e=self.net_e, max_e=self.max_e)
        self.tally.add_extrusion(feat, layer, extr, newpos[2])
        if self.planner is None:
            return
        # feedrate (mm/min, modal across G0/G1/G2/G3)
        f = tok.values[_COL["F"]].take(rows)
        if not unit:
            f = f * scale
        feed = ffill(f, (f > 0) & (rcmd != G92), self.feed)  # NaN compares False
        self.feed = float(feed[-1])
        blocks, idx = self._blocks(tok, rows, rcmd, state, scale, newpos, delta, feed, extr, feat, layer)
        self._plan(blocks, rows.take(idx), feat.take(idx), syncs)

    def _positions(self, tok, rows, rcmd, state, scale):
        """(4, nr) logical positions and displacements of the motion rows (see :mod:`.positions`)."""
        is92 = rcmd == G92
        is28 = rcmd == G28
        vals = tok.values[:4].take(rows, axis=1)  # X Y Z E words of the motion rows, (4, nr)
        if not (np.ndim(scale) == 0 and scale == 1.0):
            vals = vals * scale
        none_given = None
        if is92.any() or is28.any():
            resets = np.flatnonzero(is92 | is28)
            none_given = np.zeros(rows.size, bool)
            none_given[resets] = np.isnan(vals[:, resets]).all(axis=0)
            if "X" not in self.want:  # X/Y words were not parsed: look at the (rare) G92/G28 lines
                for j in np.flatnonzero(none_given & (is92 | is28)):
                    code = tok.code(int(rows[j])).upper()
                    none_given[j] = b"X" not in code[3:] and b"Y" not in code[3:]
        newpos, delta = rebuild_positions(vals, is92, is28, rel_xyz=state.rows("rel_xyz") > 0,
                                          rel_e=state.rows("rel_e") > 0, start=self.pos, none_given=none_given,
                                          axes=range(4) if self.planner is not None else (2, 3))
        self.pos = newpos[:, -1].copy()
        return newpos, delta

    def _blocks(self, tok, rows, rcmd, state, scale, newpos, delta, feed, extr, feat, layer):
        """The planner's :class:`Blocks` for the rows that move (arcs as chords), and their row indices."""
        dx, dy, dz, de = delta
        xyz = (dx != 0) | (dy != 0) | (dz != 0)
        idx = np.flatnonzero((rcmd != G92) & (xyz | (de != 0)))
        self.moves += idx.size
        d = delta.take(idx, axis=1).T  # (m, 4) with contiguous columns
        xyz = xyz.take(idx)
        rc = rcmd.take(idx)
        is_arc = (rc == G2) | (rc == G3)
        if is_arc.any():
            sc = np.broadcast_to(scale, rows.shape)[idx]
            ij = np.stack([tok.values[_COL["I"], rows[idx]], tok.values[_COL["J"], rows[idx]]], axis=1) * sc[:, None]
            start_xy = np.stack([newpos[0, idx], newpos[1, idx]], axis=1) - d[:, :2]
            d, src = expand_arcs(d, start_xy, ij, tok.values[_COL["R"], rows[idx]] * sc, rc == G2, is_arc)
            idx = idx[src]
            xyz = xyz[src]
        # kind of move: 0 print (or a move without extrusion along z), 1 travel, 2 E only
        travel = xyz & ~(d[:, 3] > 0)
        kind = travel.view(np.int8) + 2 * (~xyz).view(np.int8)
        fmm = feed.take(idx) * (state.moves("speed_factor", idx) / 60.0)
        min_feed, min_travel = state.moves("min_feed", idx), state.moves("min_travel_feed", idx)
        if np.any(min_feed) or np.any(min_travel):
            fmm = np.maximum(fmm, _pick(kind, (min_feed, min_travel, min_feed)))
        accel = _pick(kind, (state.moves("accel", idx), state.moves("travel_accel", idx),
                             state.moves("retract_accel", idx)))
        fi = feat.take(idx)
        keep = (extr.take(idx) > 0) | (fi == CUSTOM)  # a move that does not extrude is travel
        tfeat = fi * keep + TRAVEL * ~keep
        blocks = Blocks(delta_mm=d, feed_mm_s=fmm, accel_mm_s2=accel, max_feed_mm_s=state.moves("max_feed_x", idx, 4),
                        max_accel_mm_s2=state.moves("max_acc_x", idx, 4), jerk_mm_s=state.moves("jerk_x", idx, 4),
                        corner=np.broadcast_to(state.moves("corner", idx), idx.shape),
                        labels=np.stack([tfeat, layer.take(idx)], axis=1))
        return blocks, idx

    def _plan(self, blocks: Blocks, row_lines, row_feat, syncs) -> None:
        """Plan ``blocks``; synchronising commands (dwell, tool change) bring the planner to a stop."""
        if not syncs:
            self.tally.add_time(*self.planner.add(blocks))
            return
        start = 0
        for line, dwell in syncs:
            stop = int(np.searchsorted(row_lines, line))
            if stop > start:
                self.tally.add_time(*self.planner.add(_take(blocks, slice(start, stop))))
            self.tally.add_time(*self.planner.finish())
            fk = self.feature if stop >= row_lines.size else int(row_feat[min(stop, row_lines.size - 1)])
            self.extra_time[fk] += dwell
            start = stop
        if start < row_lines.size:
            self.tally.add_time(*self.planner.add(_take(blocks, slice(start, row_lines.size))))

    def finish(self) -> None:
        if self.planner is not None:
            self.tally.add_time(*self.planner.finish())


class _SnapshotColumns:
    """Machine-state columns of a chunk's snapshots (:meth:`Machine.run_events`) per motion row or per
    move: one float when the chunk does not change the column, else an array.

    snaps : (k, ncol) float — the states in force from each snapshot on; s : (nr,) int — the snapshot
    of each motion row."""

    def __init__(self, snaps: np.ndarray, s: np.ndarray):
        self.snaps, self.s = snaps, s

    def _const(self, c: np.ndarray) -> bool:
        return c.shape[0] == 1 or bool((c == c[0]).all())

    def rows(self, name: str):
        c = self.snaps[:, Machine.columns[name]]
        return c[0] if self._const(c) else c[self.s]

    def moves(self, name: str, idx: np.ndarray, width: int = 1):
        k = Machine.columns[name]
        c = self.snaps[:, k: k + width]
        if self._const(c):
            return np.broadcast_to(c[0], (idx.size, width)) if width > 1 else float(c[0, 0])
        c = c[self.s[idx]]
        return c if width > 1 else c[:, 0]


def _plain_row(row):
    """``json_safe(row)`` for a layer record; its usual values (str keys, ints, finite floats, None) are
    taken as they are, without a call per value (15 k records on a 100 MB file)."""
    if type(row) is not dict:
        return json_safe(row)
    for k, v in row.items():
        if type(k) is not str or not (v is None or type(v) is int or (type(v) is float and v - v == 0.0)):
            return json_safe(row)
    return dict(row)


def extrusion_beyond_max(de: np.ndarray, *, net_e: float, max_e: float):
    """Extrusion of each row: the part of the net E motion beyond its running maximum, so a retraction
    and the unretraction that refills it extrude nothing (the slicers' "filament used").

    de : (n,) float — E displacement per row; ``net_e``/``max_e``: net E and its maximum so far.
    Returns ``(extr (n,), net_e, max_e)`` after the rows:
    ``extr_i = max(0, net_i - max(max_e, net_0..net_{i-1}))`` with ``net_i = net_e + sum_{j<=i} de_j``.
    """
    net = np.cumsum(de)
    net += net_e
    runmax = np.maximum(net, max_e)
    np.maximum.accumulate(runmax, out=runmax)
    extr = np.empty_like(net)
    extr[0] = net[0] - max_e
    np.subtract(net[1:], runmax[:-1], out=extr[1:])
    np.maximum(extr, 0.0, out=extr)
    return extr, float(net[-1]), float(runmax[-1])


def _pick(kind: np.ndarray, options) -> np.ndarray:
    """``options[kind[i]]`` for each row: scalars by a table lookup, arrays by ``np.choose``."""
    if all(np.ndim(o) == 0 for o in options):
        return np.asarray(options, np.float64)[kind]
    return np.choose(kind, [np.broadcast_to(o, kind.shape) for o in options])


def _take(b: Blocks, sl) -> Blocks:
    return Blocks(b.delta_mm[sl], b.feed_mm_s[sl], b.accel_mm_s2[sl], b.max_feed_mm_s[sl], b.max_accel_mm_s2[sl],
                  b.jerk_mm_s[sl], b.corner[sl], b.labels[sl])


def evaluate_gcode(source: str | os.PathLike | Iterable[bytes | str], *, profile: PrinterProfile | None = None,
                   planner: bool = True, junction: Junction | str | None = None,
                   chunk_bytes: int = reading.CHUNK_BYTES) -> GcodeCost:
    """Filament, volume, mass, money and print time of a G-code file, per feature and per layer.

    ``source``: a path (``.gz`` allowed), bytes, a binary/text stream, or an iterable of lines.
    ``profile``: material and machine limits used when the file's embedded config does not say
    (density, cost per kg, filament diameter, M201/M203/M204/M205 limits). ``planner=False``
    skips the time estimate (faster). ``junction``: force a junction model (see
    :class:`costmodel.gcode.planner.Junction`); by default it follows the slicer that made the file.
    Raises :class:`~costmodel.errors.GcodeError` for binary or unreadable input.
    """
    if profile is None:
        profile = PrinterProfile()
    if not isinstance(profile, PrinterProfile):
        raise TypeError(f"profile must be a PrinterProfile, got {type(profile).__name__}")
    jn = None if junction is None else Junction.parse(junction, what="junction model")
    if chunk_bytes < 4096:
        raise ValueError(f"chunk_bytes must be >= 4096, got {chunk_bytes}")
    return _evaluate_impl(source, profile, planner=bool(planner), junction=jn, chunk_bytes=int(chunk_bytes))


def _evaluate_impl(source, profile, *, planner, junction, chunk_bytes) -> GcodeCost:
    name = reading.source_name(source)
    info = EmbeddedInfo()
    if isinstance(source, (str, os.PathLike)):
        prescan(os.fspath(source), info)
    ev = None
    first = True
    saw_any = False
    status: dict = {}
    tails: deque[bytes] = deque()  # the chunks after the first that reach into the file's last 256 KiB
    tail_bytes = 0
    for buf, name in reading.iter_chunks(source, chunk_bytes=chunk_bytes, status=status):
        if first:
            info.scan(buf, first=True)
        else:
            tails.append(buf)
            tail_bytes += len(buf)
            while tail_bytes - len(tails[0]) >= TRAILER_BYTES:
                tail_bytes -= len(tails.popleft())
        if ev is None:
            info.finish()
            ev = _Evaluator(name, profile, info, planner=planner, junction=junction)
        first = False
        saw_any = True
        ev.chunk(buf)
    for buf in tails:  # totals and configs at the end of the file (PrusaSlicer, Orca, Cura trailers)
        info.scan(buf, first=False)
    if ev is None:
        info.finish()
        ev = _Evaluator(name, profile, info, planner=planner, junction=junction)
    ev.finish()
    ev.m.unterminated = bool(status.get("unterminated"))
    info.cura_settings.clear()
    return _result(ev, saw_any)


def _result(ev: _Evaluator, saw_any: bool) -> GcodeCost:
    info, m = ev.info, ev.m
    dia = m.filament_diameter_mm
    area = math.pi * dia * dia / 4.0
    dens = m.density_g_cm3
    price = m.cost_per_kg
    t = ev.tally
    ftime = t.time + ev.extra_time
    ftime[OTHER] += ftime[CUSTOM]
    per = {}
    for i, fname in enumerate(FEATURES):
        fil = float(t.fil[i])
        vol = fil * area
        mass = vol * dens / 1000.0
        per[fname] = {"filament_mm": fil, "volume_mm3": vol, "mass_g": mass, "cost": mass / 1000.0 * price,
                      "time_s": float(ftime[i])}
    fil = float(t.fil[:CUSTOM].sum())
    custom = float(t.fil[CUSTOM])
    vol = fil * area
    mass = vol * dens / 1000.0
    nl = t.layer_fil.size
    ltime = np.zeros(nl)
    ltime[: min(nl, t.layer_time.size)] = t.layer_time[:nl]
    idx = np.flatnonzero((t.layer_fil != 0) | (ltime != 0))  # layers with filament or time
    layers = [{"index": i, "z_mm": None if z != z else z, "filament_mm": f, "support_filament_mm": sup, "time_s": lt}
              for i, z, f, sup, lt in zip(idx.tolist(), t.layer_z.take(idx).tolist(), t.layer_fil.take(idx).tolist(),
                                          t.layer_sup.take(idx).tolist(), ltime.take(idx).tolist())]
    rep = dict(info.reported)
    if info.slicer == "Cura" and rep.get("time_s") == 6666 and not rep.get("filament_mm"):
        # CuraEngine's command line leaves its header placeholders (";TIME:6666", ";Filament used: 0m")
        rep["time_s"] = rep["filament_mm"] = None
        rep["placeholders"] = True
    rep["slicer"] = info.slicer
    if info.slicer_version:
        rep["slicer_version"] = info.slicer_version
    warnings = []
    if m.limits_from == "profile" and ev.planner is not None:
        warnings.append("no embedded slicer config: machine limits and material from the profile")
    if rep.get("placeholders"):
        warnings.append("CuraEngine header placeholders (;TIME:6666) ignored; its real figures are on its stderr")
    if ev.unknown:
        warnings.append(f"{sum(ev.unknown.values())} unknown command(s) ignored")
    trunc = m.truncated(info, saw_any)
    if trunc:
        warnings.append("the file looks truncated (no end-of-print trailer or a cut last line)")
    return GcodeCost(
        source=ev.name, warnings=warnings, filament_mm=fil, volume_mm3=vol, mass_g=mass, cost=mass / 1000.0 * price,
        custom_gcode_filament_mm=custom, custom_gcode_time_excluded_s=t.custom_time,
        time_s=float(ftime[:CUSTOM].sum()) if ev.planner is not None else float("nan"),
        per_feature=per, layers=layers, slicer_reported=rep,
        unknown_commands=dict(sorted(ev.unknown.items())), truncated=trunc,
        slicer=info.slicer, flavor=m.flavor, junction=str(ev.junction), filament_diameter_mm=dia,
        density_g_cm3=dens, cost_per_kg=price, lines=ev.lines, moves=ev.moves, limits_from=m.limits_from)


__all__ = ["GcodeCost", "evaluate_gcode", "GcodeError"]
