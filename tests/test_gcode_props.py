"""Property tests (hypothesis): the number parser, extrusion accounting, chunking, robustness."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from costmodel.errors import GcodeError
from costmodel.gcode import evaluate_gcode
from costmodel.gcode.lex import parse_numbers

FAST = settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@FAST
@given(st.lists(st.tuples(st.booleans(), st.integers(0, 99_999_999), st.integers(0, 8), st.integers(0, 10 ** 8 - 1)),
                min_size=1, max_size=40))
def test_parse_numbers_matches_float(items):
    toks = []
    for neg, ip, nfrac, frac in items:
        t = str(ip)
        if nfrac:
            t += "." + str(frac).zfill(8)[:nfrac]
        toks.append(("-" if neg else "") + t)
    text = (" ".join(toks) + " " * 40).encode()
    a = np.frombuffer(text, np.uint8)
    pos = np.cumsum([0] + [len(t) + 1 for t in toks[:-1]])
    got = parse_numbers(a, np.asarray(pos, np.int64))
    ref = np.array([float(t) for t in toks])
    np.testing.assert_allclose(got, ref, rtol=1e-15, atol=0)


def _reference_extrusion(program):
    """Filament by a plain loop: positive E beyond the retraction debt."""
    e_rel, e, debt, total = False, 0.0, 0.0, 0.0
    for kind, value in program:
        if kind == "M82":
            e_rel = False
        elif kind == "M83":
            e_rel = True
        elif kind == "G92":
            e = value
        else:
            d = value if e_rel else value - e
            e = e + value if e_rel else value
            if d < 0:
                debt -= d
            else:
                pay = min(debt, d)
                debt -= pay
                total += d - pay
    return total


programs = st.lists(st.one_of(
    st.tuples(st.just("M82"), st.just(0.0)), st.tuples(st.just("M83"), st.just(0.0)),
    st.tuples(st.just("G92"), st.floats(-50, 50, allow_nan=False).map(lambda x: round(x, 3))),
    st.tuples(st.just("G1"), st.floats(-5, 60, allow_nan=False).map(lambda x: round(x, 4))),
), min_size=1, max_size=60)


def _render(program):
    lines = []
    for i, (kind, value) in enumerate(program):
        if kind in ("M82", "M83"):
            lines.append(kind)
        elif kind == "G92":
            lines.append(f"G92 E{value:.3f}")
        else:
            lines.append(f"G1 X{i % 7} Y{i % 5} E{value:.4f} F1200")
    return "\n".join(lines) + "\n"


@FAST
@given(programs)
def test_extrusion_accounting_matches_reference(program):
    text = _render(program)
    c = evaluate_gcode(text.encode(), planner=False)
    assert c.filament_mm == pytest.approx(_reference_extrusion(program), abs=1e-6)
    assert c.filament_mm >= 0


@FAST
@given(programs, st.integers(4096, 9000))
def test_chunk_size_does_not_change_results(program, chunk):
    text = (_render(program) * 40).encode()
    a = evaluate_gcode(text, chunk_bytes=chunk)
    b = evaluate_gcode(text)
    assert a.filament_mm == pytest.approx(b.filament_mm, rel=1e-9, abs=1e-9)
    assert a.time_s == pytest.approx(b.time_s, rel=1e-6, abs=1e-9)


_WORDS = ["G0", "G1", "G2", "G3", "G4", "G28", "G90", "G91", "G92", "G20", "G21", "G10", "G11", "M82", "M83",
          "M201", "M203", "M204", "M205", "M220", "T0", "T1", "X", "Y", "Z", "E", "F", "I", "J", "R", "S", "P", ";",
          ";TYPE:Support material", ";LAYER_CHANGE", "; FEATURE: Outer wall", "(", ")", "=", "SET_VELOCITY_LIMIT",
          "ACCEL=", "-", ".", "1e5", "nan", "inf", "\t", " ", "\r"]
_tokens = st.one_of(st.sampled_from(_WORDS), st.floats(allow_nan=True, allow_infinity=True).map(str),
                    st.integers(-10 ** 12, 10 ** 12).map(str), st.text(max_size=6))


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.lists(_tokens, max_size=8).map(" ".join), max_size=40))
def test_random_gcode_never_raises_anything_else(lines):
    text = "\n".join(lines)
    try:
        c = evaluate_gcode(text.encode("utf-8", "replace"))
    except GcodeError:
        return
    assert c.filament_mm >= 0 and not math.isnan(c.filament_mm)
    assert c.time_s >= 0
    c.to_dict()


@settings(max_examples=60, deadline=None)
@given(st.binary(min_size=1, max_size=3000))
def test_random_bytes_only_gcode_error(data):
    try:
        evaluate_gcode(data)
    except GcodeError as exc:
        assert "\n" not in str(exc)
