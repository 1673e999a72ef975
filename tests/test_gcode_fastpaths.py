"""The G-code evaluator's fast paths against plain references: the one-word number reader of the
blank-separated tokenizer, the forward fills by holes / by repeats, and the tokenizer's fast path
against its general byte-by-byte path."""
from __future__ import annotations

import random

import numpy as np
import pytest

from costmodel.gcode import lex, reading
from costmodel.gcode.positions import ffill


def _ref_number(text: str, i: int) -> tuple[float, int]:
    """What ``lex._number_ends`` reads at ``text[i]``: sign, up to 7 integer digits, an optional dot and
    up to 7 fraction digits (8 digits in either part is 'maybe more': NaN, end -1)."""
    j = i
    neg = text[j:j + 1] == "-"
    if text[j:j + 1] in "+-" and j < len(text):
        j += 1
    k = j
    while k < len(text) and text[k].isdigit() and k - j < 8:
        k += 1
    q1 = k - j
    q2 = 0
    dot = k < len(text) and text[k] == "."
    if dot:
        m = k + 1
        while m < len(text) and text[m].isdigit() and m - k - 1 < 8:
            m += 1
        q2 = m - k - 1
    if q1 + q2 == 0 or q1 == 8 or q2 == 8:
        return float("nan"), -1
    value = float(int(text[j:k] or "0"))
    if q2:
        value += float(int(text[k + 1:k + 1 + q2])) / 10.0 ** q2
    end = k + dot + q2
    return (-value if neg else value), end


def _words(rng: random.Random, n: int) -> list[str]:
    out = []
    for _ in range(n):
        r = rng.random()
        if r < 0.7:  # numbers around the 8-byte word's edge: 1-8 integer digits, 0-9 fraction digits
            s = str(rng.randint(0, 10 ** rng.randint(1, 8) - 1))
            if rng.random() < 0.8:
                s += "." + "".join(rng.choice("0123456789") for _ in range(rng.randint(0, 9)))
            if rng.random() < 0.2:
                s = rng.choice("-+") + s
            if rng.random() < 0.1:
                s = s.lstrip("0") or s
        else:
            s = "".join(rng.choice("0123456789.-+X;(") for _ in range(rng.randint(0, 12)))
        out.append(s)
    return out


@pytest.mark.parametrize("seed", range(6))
def test_number_ends_matches_reference(seed):
    rng = random.Random(seed)
    words = _words(rng, 3000)
    text = " ".join(words) + "\n"
    a = np.frombuffer(text.encode() + b"\0" * 48, np.uint8)
    starts = np.cumsum([0] + [len(w) + 1 for w in words[:-1]]).astype(np.int64)
    word_ends = starts + np.array([len(w) for w in words])
    got_v, got_e = lex._number_ends(a, starts)
    got_v2, got_e2 = lex._number_ends(a, starts, word_ends=word_ends)
    ref = [_ref_number(text, int(i)) for i in starts]
    ref_v = np.array([r[0] for r in ref])
    ref_e = np.array([r[1] for r in ref])
    np.testing.assert_array_equal(got_v, ref_v)
    np.testing.assert_array_equal(got_e, ref_e)
    np.testing.assert_array_equal(got_v2, ref_v)
    np.testing.assert_array_equal(got_e2, ref_e)


@pytest.mark.parametrize("density", [0.0, 0.01, 0.2, 0.5, 0.8, 0.97, 1.0])
def test_ffill_matches_loop(density):
    rng = np.random.default_rng(int(density * 100))
    for n in (1, 2, 7, 100, 5000):
        values = rng.random(n)
        mask = rng.random(n) < density
        start = float(rng.random())
        ref = np.empty(n)
        last = start
        for i in range(n):
            if mask[i]:
                last = values[i]
            ref[i] = last
        got = ffill(values, mask, start)
        np.testing.assert_array_equal(got, ref)
        assert got.dtype == np.float64 and got.shape == (n,)


def _slices():
    import gzip
    from pathlib import Path

    data = gzip.open(Path(__file__).parent / "data/gcode/prusa_sphere_support.gcode.gz").read()
    rng = random.Random(3)
    pos = 0
    while pos < len(data):
        cut = data.find(b"\n", pos + rng.randint(500, 40000))
        cut = len(data) - 1 if cut < 0 else cut
        yield data[pos:cut + 1]
        pos = cut + 1


def test_spaced_fast_path_equals_general_path(monkeypatch):
    """The blank-separated fast path and the byte-by-byte path read a real slice to the same tokens."""
    chunks = list(_slices())
    fast = [lex.tokenize(c) for c in chunks]
    calls = []
    orig = lex._tokenize_spaced

    def spy(*args):
        calls.append(1)
        return orig(*args)

    monkeypatch.setattr(lex, "_tokenize_spaced", spy)
    [lex.tokenize(c) for c in chunks]
    assert len(calls) == len(chunks)  # the fast path does read these chunks
    monkeypatch.setattr(lex, "_tokenize_spaced", lambda *args: None)
    for want in (lex.PARAMS, "ZE"):
        for c, f in zip(chunks, fast if want == lex.PARAMS else [None] * len(chunks)):
            slow = lex.tokenize(c, want=want)
            monkeypatch.setattr(lex, "_tokenize_spaced", orig)
            f = lex.tokenize(c, want=want)
            monkeypatch.setattr(lex, "_tokenize_spaced", lambda *args: None)
            for name in ("cmd", "values", "starts", "ends", "code_ends", "semicolons", "semicolon_lines"):
                np.testing.assert_array_equal(getattr(f, name), getattr(slow, name), err_msg=name)


def test_keep_freed_memory_is_harmless():
    assert reading.keep_freed_memory() in (True, False)
    buf = b"G1 X1 Y2 E0.5\n" * 100
    tok = lex.tokenize(buf)
    assert tok.n == 100 and float(tok.values[lex.PARAM_COLUMN["E"], 99]) == 0.5
