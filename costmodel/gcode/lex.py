"""Chunked, vectorised G-code tokenizer (numpy over whole chunks of lines, no Python object per line).

A chunk is ``bytes`` that ends with ``b"\\n"``. :func:`tokenize` finds, for every line, its command
(``G1``, ``M204``, ``T0`` …) and the numeric value of the words that matter to a cost evaluator
(:data:`PARAMS`). Numbers are parsed with SWAR arithmetic on ``uint64`` words: the integer and the
fractional part (up to 8 digits each) are read as 8-byte words, aligned, and folded with three
multiply-and-mask steps, so a token costs a handful of 1-D integer operations.

Comments (``;`` to the end of the line, and ``( … )``) are excluded from the words; lines whose first
word is not a letter followed by a number (Klipper's ``SET_VELOCITY_LIMIT …``) are reported as
``extended`` so the caller can read them one by one (they are rare).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable

import numpy as np

PARAMS = "XYZEFIJRPST"
"""Words whose values are returned, in column order of :attr:`Tokens.values`."""
PARAM_COLUMN = {c: i for i, c in enumerate(PARAMS)}

_CMD_LETTERS = np.array([chr(_b) in "GMTgmt" for _b in range(256)])

_C_LETTER, _C_NUMSTART, _C_DIGIT, _C_UNDER = 1, 2, 4, 8
_CLASS = np.array([(_C_LETTER if chr(_b).isascii() and chr(_b).isalpha() else 0)
                   | (_C_NUMSTART if chr(_b) in "0123456789.-+" else 0)
                   | (_C_DIGIT if chr(_b).isascii() and chr(_b).isdigit() else 0)
                   | (_C_UNDER if _b == 95 else 0) for _b in range(256)], np.uint8)

_FEW_MAX = len(PARAMS)  # the per-letter path is faster than classifying every byte, even for all words
_PAD = 48  # bytes of padding after a chunk so fixed windows never run off the end
_BYTEMASK = np.array([(1 << (8 * n)) - 1 if n < 8 else (1 << 64) - 1 for n in range(9)], np.uint64)
_POW10 = 10.0 ** np.arange(9)
_ALIGN_SHIFT = np.array([(8 - n) * 8 & 63 for n in range(9)], np.uint64)  # n digits to the top of a word

@dataclass
class Tokens:
    """Words of one chunk of ``n`` lines.

    cmd : (n,) int32 — ``ord(letter) << 16 | number`` of the command (``G1`` -> ``71 << 16 | 1``);
        -1 for a blank or comment-only line, -2 for an extended (non letter+number) command.
    values : (len(PARAMS), n) float64 — value of each word of :data:`PARAMS` (NaN when absent);
        one row per word, so a word's column over many lines is contiguous.
    starts, ends : (n,) int64 — byte span of each line in ``buf`` (``ends`` excludes the newline).
    code_ends : (n,) int64 — where the code part of each line stops (first ``;`` or ``(``).
    padded : (len(buf) + 48,) uint8 — the chunk's bytes and zero padding (shared with the marker scan).
    semicolons, semicolon_lines : (k,) int64 — byte offset and line index of every ``;``.
    """

    buf: bytes
    cmd: np.ndarray
    values: np.ndarray
    starts: np.ndarray
    ends: np.ndarray
    code_ends: np.ndarray
    padded: np.ndarray | None = None
    semicolons: np.ndarray | None = None
    semicolon_lines: np.ndarray | None = None

    @property
    def n(self) -> int:
        return int(self.cmd.shape[0])

    def line(self, i: int) -> bytes:
        return self.buf[int(self.starts[i]):int(self.ends[i])]

    def code(self, i: int) -> bytes:
        return self.buf[int(self.starts[i]):int(self.code_ends[i])]


def command_key(letter: str, number: int) -> int:
    """The :attr:`Tokens.cmd` code of ``letter`` + ``number`` (``command_key("G", 1)``)."""
    return (ord(letter.upper()) << 16) | int(number)


def command_in(cmd: np.ndarray, keys: np.ndarray) -> np.ndarray:
    """``np.isin(cmd, keys)`` for command codes; ``keys`` (k,) int32 sorted. Returns (n,) bool.

    A binary search (``np.isin`` sorts its arguments through ``np.unique``, which also imports
    ``numpy.ma``: 20 ms of start-up for a command-line run)."""
    if keys.size == 0:
        return np.zeros(cmd.shape, bool)
    i = np.searchsorted(keys, cmd)
    np.minimum(i, keys.size - 1, out=i)
    return keys[i] == cmd


def command_name(key: int) -> str:
    if key < 0:
        return "?"
    return f"{chr(key >> 16)}{key & 0xFFFF}"


def _parse8(words: np.ndarray, ndig: np.ndarray) -> np.ndarray:
    """Integer value of the first ``ndig`` (0..8) decimal digits packed little-endian in ``words``.

    words : (k,) uint64 — bytes already reduced to digit values 0..9.
    ndig : (k,) int — number of leading bytes that are digits.
    """
    w = words & _BYTEMASK.take(ndig)
    w <<= _ALIGN_SHIFT.take(ndig)  # the digits at the top, zeros below: every byte is 0..9
    w *= np.uint64(2561)  # pairs of digits in 16-bit lanes (no 0x0F mask needed: bytes are < 16)
    w >>= np.uint64(8)
    w &= np.uint64(0x00FF00FF00FF00FF)
    w *= np.uint64(6553601)
    w >>= np.uint64(16)
    w &= np.uint64(0x0000FFFF0000FFFF)
    w *= np.uint64(42949672960001)
    w >>= np.uint64(32)
    return w


def _u64_view(a: np.ndarray) -> np.ndarray:
    """``v[i]`` = the 8 bytes ``a[i:i+8]`` as a little-endian uint64 (unaligned, no copy)."""
    return np.ndarray((a.size - 8,), dtype="<u8", buffer=a, offset=0, strides=(1,))


_ZEROS = np.uint64(0x3030303030303030)
_LOW7 = np.uint64(0x7F7F7F7F7F7F7F7F)
_ADD = np.uint64(0x7676767676767676)
_HIGH = np.uint64(0x8080808080808080)


_CTZ8_LIST = [8] + [(_n & -_n).bit_length() - 1 for _n in range(1, 256)]
_CTZ8 = np.array(_CTZ8_LIST, np.int64)  # index of the lowest set bit of a byte, 8 if none
_GATHER_HIGH_BITS = np.uint64(0x0102040810204080)  # moves bit 8k to bit 56+k (k = 0..7)


def _digit_run(t: np.ndarray) -> np.ndarray:
    """Number of leading decimal digits (0..8) of words already reduced by ``'0'`` per byte.

    A byte is a digit when its value is < 10: ``(v & 0x7f) + 0x76`` sets the high bit of every
    byte >= 10 without carrying into the next byte; one multiplication gathers the eight flags into
    the top byte (bit k = byte k is not a digit), and a table gives the lowest set bit.
    """
    flags = (((t & _LOW7) + _ADD) | t) & _HIGH
    # (an int64 index: numpy converts a uint64 index array element by element)
    return _CTZ8.take((((flags >> np.uint64(7)) * _GATHER_HIGH_BITS) >> np.uint64(56)).view(np.int64))


def parse_numbers(a: np.ndarray, pos: np.ndarray) -> np.ndarray:
    """Decimal numbers starting at byte offsets ``pos`` of ``a``.

    a : (N + pad,) uint8 — the buffer, padded with at least 32 bytes.
    pos : (k,) int64 — start of each number (a sign is allowed).
    Returns (k,) float64; NaN where no digit follows or the integer part has more than 8 digits.
    The integer part and the fractional part (up to 8 digits; more are truncated) are read as
    8-byte words (SWAR), so a number costs a few 1-D integer operations.
    """
    if pos.size == 0:
        return np.zeros(0, np.float64)
    first = a[pos]
    neg = first == 45
    pos = pos + (neg | (first == 43))
    u = _u64_view(a)
    t1 = u[pos] - _ZEROS
    q1 = _digit_run(t1)
    hasdot = a[pos + q1] == 46
    t2 = u[pos + q1 + 1] - _ZEROS
    q2 = np.where(hasdot, _digit_run(t2), 0)
    ip = _parse8(t1, q1)
    fp = _parse8(t2, q2)
    value = ip.astype(np.float64) + fp.astype(np.float64) / _POW10[q2]
    bad = (q1 + q2 == 0) | ((q1 == 8) & ((a[pos + 8] - np.uint8(48)) < 10))
    value[bad] = np.nan
    value[neg] = -value[neg]
    return value


_TABLES: dict[str, np.ndarray] = {}


def _letter_table(want: str) -> np.ndarray:
    t = _TABLES.get(want)
    if t is None:
        t = np.full(256, -1, np.int8)
        for c in want:
            t[ord(c)] = t[ord(c.lower())] = PARAM_COLUMN[c]
        _TABLES[want] = t
    return t


def tokenize(buf: bytes, *, want: str = PARAMS) -> Tokens:
    """Words of every line of ``buf`` (which must end with a newline); see :class:`Tokens`.

    ``want``: the words of :data:`PARAMS` to parse (others stay NaN), e.g. ``"EZ"`` when only the
    extrusion is needed."""
    tok, a, sc, lid = _tokenize(buf, want)
    tok.padded = a
    semi = a[sc] == 59
    tok.semicolons, tok.semicolon_lines = sc[semi], lid[semi]
    return tok


def _tokenize(buf: bytes, want: str):
    a = np.frombuffer(buf + b"\0" * _PAD, np.uint8)
    body = a[: len(buf)]
    # one scan for the bytes that end words: newlines, blanks, comment starts (";", "(")
    sep = np.flatnonzero((body == 10) | (body == 32) | (body == 59) | (body == 40))
    kind = body.take(sep)
    isnl = kind == 10
    nl = sep.compress(isnl)
    sep_lid = np.cumsum(isnl)  # the line of each separator (a newline ends its own line)
    sep_lid -= isnl
    n = nl.size
    starts = np.empty(n, np.int64)
    if n:
        starts[0] = 0
        starts[1:] = nl[:-1] + 1
    if b"\r" in buf:  # strip \r
        ends = nl - ((nl > starts) & (a.take(np.maximum(nl - 1, 0)) == 13))
    else:
        ends = nl.copy()
    code_ends = ends.copy()
    iscom = (kind == 59) | (kind == 40)
    sc = sep.compress(iscom)
    sc_lid = sep_lid.compress(iscom)
    if sc.size:
        firsts = np.ones(sc.size, bool)
        firsts[1:] = sc_lid[1:] != sc_lid[:-1]
        lid = sc_lid[firsts]
        code_ends[lid] = np.minimum(code_ends[lid], sc[firsts])
    N = len(buf)
    fnb = starts.copy()
    if n:
        for _ in range(64):  # leading blanks are rare: advance only those lines
            c0 = a[np.minimum(fnb, N)]
            bl = ((c0 == 32) | (c0 == 9)) & (fnb < ends)
            if not bl.any():
                break
            fnb[bl] += 1
    if n and b"\t" not in buf:
        blanks = np.flatnonzero(kind == 32)
        tok = _tokenize_spaced(buf, a, nl, starts, ends, code_ends, fnb, want, sep, sep_lid, blanks)
        if tok is not None:
            return tok, a, sc, sc_lid
    if n and len(want) <= _FEW_MAX:
        tok = _tokenize_few(buf, a, nl, starts, ends, code_ends, fnb, want)
        if tok is not None:
            return tok, a, sc, sc_lid
    # candidate words: a letter followed by a number character, not preceded by a letter or '_'
    cls = _CLASS[a]  # one table lookup classifies every byte
    L = np.flatnonzero(cls[:N] & (cls[1: N + 1] >> 1) & np.uint8(1))
    if L.size:
        prev = cls[np.maximum(L - 1, 0)]
        ok = ((prev & np.uint8(_C_LETTER | _C_UNDER)) == 0) | (L == 0)
        ok &= ~((body[L] == 101) & ((prev & np.uint8(_C_DIGIT)) != 0) & (L > 0))  # "1e-3": an exponent
        L = L[ok]
    lid = np.searchsorted(nl, L)
    keep = L < code_ends[np.minimum(lid, n - 1)] if n else np.zeros(0, bool)
    L = L[keep]
    lid = lid[keep]
    letters = body[L]
    # command = first G/M/T word of the line, when it is the first word of the line
    cmd = np.full(n, -1, np.int32)
    iscmd = _CMD_LETTERS[letters]
    first_in_line = np.ones(L.size, bool)
    first_in_line[1:] = lid[1:] != lid[:-1]
    # skip a leading N (line number) word: the command is then the second word
    isn = (letters | np.uint8(0x20)) == 110
    second = np.zeros(L.size, bool)
    second[1:] = first_in_line[:-1] & isn[:-1] & ~first_in_line[1:]
    cpos = np.flatnonzero((first_in_line | second) & iscmd)
    cv = parse_numbers(a, L[cpos] + 1)
    okc = np.isfinite(cv) & (cv >= 0) & (cv < 65536)
    cpos = cpos[okc]
    cl = lid[cpos]
    cmd[cl] = ((letters[cpos] & np.uint8(0xDF)).astype(np.int32) << 16) | cv[okc].astype(np.int32)
    # is the command the first non-blank byte of its line?  otherwise the line is extended
    # (e.g. "SET_VELOCITY_LIMIT ACCEL=500", "EXCLUDE_OBJECT_START NAME=a")
    has_code = fnb < code_ends
    cmdstart = np.full(n, -1, np.int64)
    cmdstart[cl] = L[cpos]
    extended = has_code & ((cmd < 0) | (cmdstart != fnb))
    cmd[extended] = -2
    values = np.full((len(PARAMS), n), np.nan)
    col = _letter_table(want)[letters]
    notcmd = np.ones(L.size, bool)
    notcmd[cpos] = False
    sel = np.flatnonzero((col >= 0) & notcmd)
    values[col[sel], lid[sel]] = parse_numbers(a, L[sel] + 1)
    return Tokens(buf=buf, cmd=cmd, values=values, starts=starts, ends=ends, code_ends=code_ends), a, sc, sc_lid


def _number_ends(a: np.ndarray, pos: np.ndarray, *, first: np.ndarray | None = None,
                 word_ends: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """:func:`parse_numbers` that also returns where each number stops (the byte after its last
    digit, or after the sign / dot when there is no digit). Same arguments (``first``: the bytes
    ``a[pos]`` when the caller has them; ``word_ends``: a byte offset at or after the end of each
    number, e.g. the next blank, when the caller knows one); returns ``(values (k,) float64, ends
    (k,) int64)``.

    One 8-byte word per number: XOR with ``'0'`` turns digits into 0..9 byte by byte (no borrow), the
    bytes that are not digits become an 8-bit mask, and two table lookups give the integer run and
    the fraction run after a dot (``106.093``; with ``word_ends`` also ``10.33097``, which ends at
    the word's edge). Only numbers running past the word read a second word."""
    if first is None:
        first = a.take(pos)
    neg = first == 45
    pos = pos + (neg | (first == 43))
    u = _u64_view(a)
    t1 = u[pos]  # (not u.take: that copies all of the unaligned u first, 0.3 ms a call)
    t1 ^= _ZEROS
    m8 = _nondigit_mask(t1)
    q1 = _CTZ8.take(m8)
    after = pos + q1
    hasdot = a.take(after) == 46
    # the digit run after the dot, inside the word (7 - q1 bytes; none when q1 >= 7)
    q1_256 = q1 << 8
    q2 = _FRACTION_RUN.take(q1_256 | m8)
    q2 *= hasdot
    unsure = _FRACTION_ROOM.take(q1) == q2  # the run reaches the end of the word
    if word_ends is not None:
        unsure &= word_ends > pos + 8
    unsure &= hasdot
    t2 = t1 >> _FRACTION_SHIFT.take(q1)
    if unsure.any():
        k = np.flatnonzero(unsure)
        t2k = u[after.take(k) + 1]
        t2k ^= _ZEROS
        t2[k] = t2k
        q2[k] = _CTZ8.take(_nondigit_mask(t2k))
    value = _parse8(t1, q1).view(np.int64).astype(np.float64)
    if hasdot.any():
        value += _parse8(t2, q2).view(np.int64).astype(np.float64) / _POW10.take(q2)
    end = after + hasdot
    end += q2
    bad = (q1 + q2 == 0) | (q1 == 8) | (q2 == 8)  # 8 digits: maybe more; the general path decides
    if bad.any():
        value[bad] = np.nan
        end[bad] = -1
    np.negative(value, out=value, where=neg)
    return value, end


def _nondigit_mask(t: np.ndarray) -> np.ndarray:
    """Bit k set when byte k of ``t`` (bytes XOR ``'0'``: digits are 0..9) is not a digit; (k,) int64."""
    flags = (((t & _LOW7) + _ADD) | t) & _HIGH
    flags >>= np.uint64(7)
    flags *= _GATHER_HIGH_BITS
    flags >>= np.uint64(56)
    return flags.view(np.int64)


# by q1 (integer digits, 0..8) and the non-digit mask: the digits after byte q1 inside the word
_FRACTION_ROOM = np.array([max(7 - q, 0) for q in range(9)], np.int64)
_FRACTION_RUN = np.array([min(_CTZ8_LIST[_m >> (_q + 1)], 7 - _q) if _q < 7 else 0
                          for _q in range(9) for _m in range(256)], np.int64)
_FRACTION_SHIFT = np.array([min(8 * (q + 1), 63) for q in range(9)], np.uint64)


# bytes that may end a word: end of line, blank, comment, padding
_WORD_END = np.zeros(256, bool)
_WORD_END[[0, 10, 13, 32, 40, 59]] = True


_TEXT_COMMANDS = np.array([command_key("M", 117), command_key("M", 118)], np.int32)  # messages: free text


def _tokenize_spaced(buf, a, nl, starts, ends, code_ends, fnb, want, sep, sep_lid, blanks):
    """:func:`tokenize` for G-code whose words are separated by single blanks (what slicers write):
    the words are found from the scan for separators (``sep``: the offsets of every newline, blank,
    ``;`` and ``(``, ``sep_lid`` their lines, ``blanks`` the indices of the blanks in ``sep``), and
    every number must end at a blank, a comment or the line end. None when a chunk does not look so
    (line numbers, packed words ``X1Y2``, 8-digit numbers, checksums): the byte-by-byte paths
    handle those."""
    n = nl.size
    N = len(buf)
    c0 = a.take(fnb)
    up0 = c0 & np.uint8(0xDF)
    if (up0 == 78).any():  # 'N' line numbers
        return None
    has_code = fnb < code_ends
    iscmd = ((up0 == 71) | (up0 == 77) | (up0 == 84)) & has_code & ((_CLASS.take(a.take(fnb + 1)) & _C_NUMSTART) != 0)
    cl = np.flatnonzero(iscmd)
    first = fnb.take(cl) + 1
    cv = a.take(first).astype(np.float64) - 48.0  # most commands have one digit: G0 G1 T0
    longer = ~_WORD_END.take(a.take(first + 1))
    if longer.any():
        more = np.flatnonzero(longer)
        cv[more], cend = _number_ends(a, first[more])
        if (cend < 0).any() or not _WORD_END[a[cend]].all():
            return None
    okc = (cv >= 0) & (cv < 65536)
    cmd = np.full(n, -1, np.int32)
    if not okc.all():
        cl, cv = cl[okc], cv[okc]
    cmd[cl] = (up0.take(cl).astype(np.int32) << 16) | cv.astype(np.int32)
    cmd[has_code & (cmd < 0)] = -2
    values = np.full((len(PARAMS), n), np.nan)
    L = sep.take(blanks)
    L += 1  # a word starts after a blank
    lid = sep_lid.take(blanks)
    wend = sep.take(blanks + 1)  # and ends at the next separator
    lo = np.where(cmd >= 0, fnb, N)  # words follow the command, before any comment
    inword = (L > lo.take(lid)) & (L < code_ends.take(lid))
    head = a.take(L)
    letter = (_CLASS.take(head) & _C_LETTER) != 0
    junk = inword & ~letter & ~_WORD_END.take(head)  # "*71", "5Y2": a line the blank scan cannot read word by word
    if junk.any() and not command_in(cmd[lid[junk]], _TEXT_COMMANDS).all():
        return None
    nxt = a.take(L + 1)
    keep = np.flatnonzero(inword & letter & ((_CLASS.take(nxt) & _C_NUMSTART) != 0))
    L, lid, head, wend = L.take(keep), lid.take(keep), head.take(keep), wend.take(keep)
    v, vend = _number_ends(a, L + 1, first=nxt.take(keep), word_ends=wend)
    if not np.array_equal(vend, wend) and ((vend < 0).any() or not _WORD_END.take(a.take(vend)).all()):
        return None
    flat = _letter_table(want).take(head).astype(np.int64)
    if (flat < 0).any():
        sel = flat >= 0
        flat, lid, v = flat[sel], lid[sel], v[sel]
    flat *= n
    flat += lid
    values.ravel()[flat] = v
    return Tokens(buf=buf, cmd=cmd, values=values, starts=starts, ends=ends, code_ends=code_ends)


def _tokenize_few(buf, a, nl, starts, ends, code_ends, fnb, want):
    """:func:`tokenize` for a few words: commands from the first byte of each line, then one
    byte comparison per wanted letter (faster than classifying every byte). None when a line
    starts with an ``N`` line number (the general path handles those)."""
    n = nl.size
    N = len(buf)
    c0 = a[np.minimum(fnb, N)]
    up0 = c0 & np.uint8(0xDF)
    if (up0 == 78).any():  # 'N'
        return None
    has_code = fnb < code_ends
    iscmd = ((up0 == 71) | (up0 == 77) | (up0 == 84)) & has_code & ((_CLASS[a[fnb + 1]] & _C_NUMSTART) != 0)
    cl = np.flatnonzero(iscmd)
    cv = parse_numbers(a, fnb[cl] + 1)
    okc = np.isfinite(cv) & (cv >= 0) & (cv < 65536)
    cmd = np.full(n, -1, np.int32)
    cl, cv = cl[okc], cv[okc]
    cmd[cl] = (up0[cl].astype(np.int32) << 16) | cv.astype(np.int32)
    extended = has_code & (cmd < 0)
    cmd[extended] = -2
    values = np.full((len(PARAMS), n), np.nan)
    body = a[:N]
    for letter in want:
        hits = [np.flatnonzero(body == ord(letter))]
        if letter.lower().encode() in buf:
            hits.append(np.flatnonzero(body == ord(letter.lower())))
        P = np.concatenate(hits) if len(hits) > 1 else hits[0]
        if P.size == 0:
            continue
        nxt = _CLASS[a[P + 1]]
        prv = _CLASS[a[np.maximum(P - 1, 0)]]
        ok = ((nxt & _C_NUMSTART) != 0) & (((prv & (_C_LETTER | _C_UNDER)) == 0) | (P == 0))
        if letter == "E":
            ok &= ~((body[P] == 101) & ((prv & _C_DIGIT) != 0) & (P > 0))
        P = P[ok]
        lid = np.searchsorted(nl, P)
        ok = (P < code_ends[lid]) & (P != fnb[lid]) & (cmd[lid] >= 0)
        P, lid = P[ok], lid[ok]
        values[PARAM_COLUMN[letter], lid] = parse_numbers(a, P + 1)
    return Tokens(buf=buf, cmd=cmd, values=values, starts=starts, ends=ends, code_ends=code_ends)


__all__ = ["PARAMS", "PARAM_COLUMN", "Tokens", "tokenize", "parse_numbers", "command_key", "command_name"]


def _iter_lines_debug(buf: bytes) -> Iterable[str]:  # pragma: no cover - debugging aid
    tok = tokenize(buf)
    for i in range(tok.n):
        yield f"{command_name(int(tok.cmd[i]))} {tok.values[:, i]}"
