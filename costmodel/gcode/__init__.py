"""G-code: what a sliced file costs — filament, mass, money and planner time per feature and layer.

- :func:`evaluate_gcode` / :class:`GcodeCost` (:mod:`.evaluate`) — the streaming evaluator.
- :mod:`.lex` — chunked numpy tokenizer; :mod:`.reading` — chunks of whole lines from a file or stream.
- :mod:`.config` — embedded slicer configs and slicer-reported totals (:class:`~.config.EmbeddedInfo`).
- :mod:`.features` — feature-type and layer markers of the slicers, normalised.
- :mod:`.machine` — machine state across the rare commands (modes, ``M20x`` limits, tool changes).
- :mod:`.planner` — the trapezoid look-ahead planner (:class:`Planner`, :class:`Blocks`, :class:`Junction`).
- :mod:`.positions` — logical positions from sparse words (forward fills, running sums, G92/G28 resets).
- :mod:`.arcs` — G2/G3 as chords; :mod:`.tally` — the per-feature / per-layer accumulators.
- :mod:`.reference` — a plain line loop that cross-checks the evaluator in tests and benchmarks.
"""
from __future__ import annotations

from costmodel._lazy import lazy_getattr

_LAZY = {
    "evaluate_gcode": "costmodel.gcode.evaluate",
    "GcodeCost": "costmodel.gcode.evaluate",
    "GcodeError": "costmodel.errors",
    "Planner": "costmodel.gcode.planner",
    "Blocks": "costmodel.gcode.planner",
    "Junction": "costmodel.gcode.planner",
    "plan_time": "costmodel.gcode.planner",
    "reference_type_sums": "costmodel.gcode.reference",
}
__all__ = sorted(_LAZY)
__getattr__ = lazy_getattr(__name__, _LAZY)
