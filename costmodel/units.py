"""Formatting of quantities for people: the one duration format every surface prints."""
from __future__ import annotations

import math


def format_duration(seconds: float | None, *, missing: str = "-") -> str:
    """``seconds`` rounded to the second as ``"1h 02m 03s"`` (``"2m 05s"`` under an hour).

    ``missing`` is returned for None, NaN, infinities and non-numbers (an estimate that was not made).

    >>> format_duration(3723.4), format_duration(125), format_duration(None)
    ('1h 02m 03s', '2m 05s', '-')
    """
    if isinstance(seconds, bool) or not isinstance(seconds, (int, float)) or not math.isfinite(seconds):
        return missing
    s = int(round(seconds))
    sign = "-" if s < 0 else ""
    h, rem = divmod(abs(s), 3600)
    m, sec = divmod(rem, 60)
    return f"{sign}{h}h {m:02d}m {sec:02d}s" if h else f"{sign}{m}m {sec:02d}s"
