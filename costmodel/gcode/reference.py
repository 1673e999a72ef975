"""A deliberately plain reference tally of G-code, to cross-check the vectorised reader.

Tests and benchmarks compare :func:`costmodel.gcode.evaluate_gcode` with this line-by-line loop; it
shares no code with the reader (no tokenizer, no feature table), so an agreement means something.
Slow by design: use it on fixtures, not on user files.
"""
from __future__ import annotations

from typing import Iterable


def reference_type_sums(lines: Iterable[str]) -> dict[str, float]:
    """Positive E of XY moves per raw ``;TYPE:`` section name (M82/M83 and G92 E honoured)."""
    sums: dict[str, float] = {}
    e_rel, e, kind = False, 0.0, "none"
    for raw in lines:
        line = raw.strip()
        if line.startswith(";TYPE:"):
            kind = line[6:].strip()
            continue
        words = line.split(";", 1)[0].split()
        if not words:
            continue
        if words[0] == "M83":
            e_rel = True
        elif words[0] == "M82":
            e_rel = False
        elif words[0] == "G92":
            for w in words[1:]:
                if w[0] == "E":
                    e = float(w[1:])
        elif words[0] in ("G0", "G1"):
            has_xy = any(w[0] in "XY" for w in words[1:])
            for w in words[1:]:
                if w[0] == "E":
                    v = float(w[1:])
                    d = v if e_rel else v - e
                    e = e + v if e_rel else v
                    if has_xy and d > 0:
                        sums[kind] = sums.get(kind, 0.0) + d
    return sums
