"""Our comment block in a G-code file: build it, find an old one, and splice it in.

The block is a run of comment lines between ``; slicerplug begin`` and ``; slicerplug end``::

    ; slicerplug begin
    ; slicerplug 0.1.0: cost of out.gcode (PrusaSlicer 2.5.0)
    ; feature              filament_mm   mass_g     cost       time
    ; support                    310.6     0.93     0.02     4m 10s
    ...
    ; slicerplug end

Every line of it starts with ``;``, so removing comment lines from the result gives back the input
byte for byte. It goes right after the leading run of comment / blank lines of the file (the
slicer's header, thumbnails, Griffin ``;END_OF_HEADER``), before the first command, or replaces our
previous block where it stands. Lines never start with a tag a G-code reader acts on (``;TYPE:``,
``;LAYER:``, ``;TIME:``, ``; key = value``...).
"""
from __future__ import annotations

import json
import math
import re

from costmodel.units import format_duration

BEGIN = b"; slicerplug begin"
END = b"; slicerplug end"
HEAD_BYTES = 4 << 20
"""How much of the start of a file is searched for the header end and an old block."""

_COMMENT_OR_BLANK = re.compile(rb"[ \t]*(;[^\r\n]*)?\r?\n")
_FORBIDDEN = re.compile(r"^\s*(TYPE:|FEATURE:|LAYER|CHANGE_LAYER|Z:|Z_HEIGHT:|TIME|FLAVOR|filament used|"
                        r"total filament|estimated printing|generated|Generated|PRINT\.|HEADER_BLOCK|"
                        r"CONFIG_BLOCK|SETTING_3|MIN[XYZ]|MAX[XYZ]|END_OF_HEADER|START_OF_HEADER|thumbnail)",
                        re.IGNORECASE)


class BlockError(ValueError):
    """An old slicerplug block is malformed (begin without end, or a non-comment line inside)."""


def detect_newline(head: bytes) -> bytes:
    """``b"\\r\\n"`` when the first line of ``head`` ends with CRLF, else ``b"\\n"``."""
    i = head.find(b"\n")
    return b"\r\n" if i > 0 and head[i - 1:i] == b"\r" else b"\n"


def _line_ends(head: bytes, start: int) -> int:
    """Index just past the end of the line that starts at ``start`` (or ``len(head)``)."""
    j = head.find(b"\n", start)
    return len(head) if j < 0 else j + 1


def find_block(head: bytes) -> tuple[int, int] | None:
    """Byte span ``(start, stop)`` of our existing block in ``head``, ``None`` if there is none.

    ``start`` is the start of the begin line, ``stop`` just past the end line's newline. Raises
    :class:`BlockError` if the block has no end within ``head`` or holds a non-comment line, so a
    malformed block is never "replaced" at the cost of a toolpath byte.
    """
    m = re.search(rb"(?m)^" + re.escape(BEGIN) + rb"[ \t]*\r?$", head)
    if m is None:
        return None
    start = m.start()
    e = re.search(rb"(?m)^" + re.escape(END) + rb"[ \t]*\r?$", head[start:])
    if e is None:
        raise BlockError("an old '; slicerplug begin' has no '; slicerplug end' in the file header")
    stop = _line_ends(head, start + e.end())
    inner = head[start:stop]
    for line in inner.splitlines():
        if not line.lstrip(b" \t").startswith(b";"):
            raise BlockError("an old slicerplug block holds a non-comment line")
    return start, stop


def header_end(head: bytes) -> int:
    """Offset of the first line of ``head`` that is not a comment or blank (start of that line).

    If every complete line of ``head`` is a comment, the end of the last complete line.
    """
    pos = 0
    n = len(head)
    while pos < n:
        m = _COMMENT_OR_BLANK.match(head, pos)
        if m is None:
            return pos
        pos = m.end()
    return pos


def splice(head: bytes, block: bytes) -> tuple[int, int]:
    """Where ``block`` goes in ``head``: replace ``head[start:stop]`` by it.

    ``start == stop`` (an insertion at the header end) unless an old block is there to replace.
    """
    old = find_block(head)
    if old is not None:
        return old
    at = header_end(head)
    return at, at


def _clean(text: str) -> str:
    text = re.sub(r"[\r\n\t\v\f\x00-\x08\x0e-\x1f]+", " ", str(text)).rstrip()  # one line, no control chars
    text = text.replace(" = ", ": ").replace(";", ",")  # readers look for ';TAG' anywhere in a line
    if _FORBIDDEN.match(text):
        text = "- " + text
    return text


def format_block(lines: list[str], *, newline: bytes = b"\n") -> bytes:
    """The block: ``BEGIN``, each of ``lines`` as a comment, ``END``; every line ends in ``newline``."""
    out = [BEGIN]
    for line in lines:
        out.append(b"; " + _clean(line).encode("utf-8", "replace"))
    out.append(END)
    return newline.join(out) + newline


def cost_lines(cost: dict, *, name: str, version: str, saving: dict | None = None,
               note: str | None = None) -> list[str]:
    """Text lines of the block from a :meth:`GcodeCost.to_dict` document.

    ``saving``: ``{"model", "part_count", "estimated_saving", "support_filament_mm", "mass_g", "cost",
    "parts_dir", "report"}`` (all optional but ``model``) when a decomposition was predicted.
    ``note``: one extra line (for example why no saving is shown).
    """
    rep = cost.get("slicer_reported") or {}
    who = cost.get("slicer") or "unknown slicer"
    if rep.get("slicer_version"):
        who = f"{who} {rep['slicer_version']}"
    lines = [f"slicerplug {version}: cost of {name} ({who}, time model {cost.get('junction', '-')})"]
    lines.append(f"{'feature':<20}{'filament_mm':>12}{'mass_g':>9}{'cost':>9}{'time':>12}")
    for fname, row in cost["per_feature"].items():
        if row["filament_mm"] == 0 and row["time_s"] == 0:
            continue
        lines.append(f"{fname:<20}{row['filament_mm']:>12.1f}{row['mass_g']:>9.2f}{row['cost']:>9.2f}"
                     f"{format_duration(row['time_s']):>12}")
    lines.append(f"{'total':<20}{cost['filament_mm']:>12.1f}{cost['mass_g']:>9.2f}{cost['cost']:>9.2f}"
                 f"{format_duration(cost['time_s']):>12}")
    mat = cost.get("material") or {}
    if mat:
        lines.append(f"material: diameter {mat.get('filament_diameter_mm'):g} mm, density "
                     f"{mat.get('density_g_cm3'):g} g/cm3, {mat.get('cost_per_kg'):g} per kg")
    sup = float(cost.get("support_filament_mm") or 0.0)
    total = float(cost["filament_mm"] or 0.0)
    share = sup / total if total > 0 else 0.0
    lines.append(f"support share of filament: {share:.1%} ({sup:.1f} mm)")
    if saving:
        k = saving.get("part_count")
        frac = saving.get("estimated_saving")
        if frac is None:
            lines.append(f"decomposition of {saving['model']}: no saving computed")
        elif k is None or k <= 1 or frac <= 0:
            lines.append(f"decomposition of {saving['model']}: no cut is predicted to save support; "
                         "print it whole in its best orientation")
        else:
            per = cost["per_feature"]
            smass = per["support"]["mass_g"] + per["support_interface"]["mass_g"]
            lines.append(f"decomposing {saving['model']} into {k} parts is predicted to save {frac:.0%} of the "
                         "support of the whole model in its best orientation")
            lines.append(f"applied to this file's support that is roughly {sup * frac:.0f} mm of filament, "
                         f"{smass * frac:.2f} g")
        if saving.get("parts_dir"):
            lines.append(f"parts written to {saving['parts_dir']}")
        if saving.get("report"):
            lines.append(f"report written to {saving['report']}")
    if note:
        lines.append(note)
    if cost.get("truncated"):
        lines.append("warning: the G-code looks truncated")
    summary = {"filament_mm": round(total, 3), "support_filament_mm": round(sup, 3),
               "mass_g": round(float(cost["mass_g"]), 4), "cost": round(float(cost["cost"]), 4),
               "time_s": None if not isinstance(cost.get("time_s"), (int, float)) or math.isnan(cost["time_s"])
               else round(float(cost["time_s"]), 1)}
    if saving and saving.get("estimated_saving") is not None:
        summary["estimated_saving"] = saving["estimated_saving"]
        summary["part_count"] = saving.get("part_count")
    lines.append("slicerplug_json " + json.dumps(summary, separators=(",", ":")))
    return lines


def strip_comment_lines(data: bytes) -> bytes:
    """``data`` without its comment-only lines (tests and checks: a toolpath is what remains)."""
    lines = data.splitlines(keepends=True)
    return b"".join(ln for ln in lines if not ln.lstrip(b" \t").startswith(b";"))
