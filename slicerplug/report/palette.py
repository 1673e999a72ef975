"""The part colours every picture, table and plot of a decomposition shares."""
from __future__ import annotations

PALETTE = ["#4e79a7", "#f28e2b", "#59a14f", "#e15759", "#76b7b2", "#edc948", "#b07aa1", "#ff9da7",
           "#9c755f", "#bab0ac"]


def part_color(index: int) -> str:
    """The colour of part ``index`` (0-based) in every picture and table."""
    return PALETTE[index % len(PALETTE)]
