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

import gzip
import io
import os
from dataclasses import dataclass
from typing import Iterable, Iterator

import numpy as np

from ..errors import GcodeError

PARAMS = "XYZEFIJRPST"
"""Words whose values are returned, in column order of :attr:`Tokens.values`."""
PARAM_COLUMN = {c: i for i, c in enumerate(PARAMS)}

_CMD_LETTERS = np.zeros(256, bool)
for _c in "GMTgmt":
    _CMD_LETTERS[ord(_c)] = True

_C_LETTER, _C_NUMSTART, _C_DIGIT, _C_UNDER = 1, 2, 4, 8
_CLASS = np.zeros(256, np.uint8)
for _b in range(256):
    _ch = chr(_b)
    if _ch.isascii() and _ch.isalpha():
        _CLASS[_b] |= _C_LETTER
    if _ch in "0123456789.-+":
        _CLASS[_b] |= _C_NUMSTART
    if _ch.isdigit() and _ch.isascii():
        _CLASS[_b] |= _C_DIGIT
    if _ch == "_":
        _CLASS[_b] |= _C_UNDER

_FEW_MAX = len(PARAMS)  # the per-letter path is faster than classifying every byte, even for all words
_PAD = 32  # bytes of padding after a chunk so fixed windows never run off the end
_CTZ16 = np.zeros(1 << 16, np.uint8)  # count of trailing one bits of a uint16, capped at 16
for _n in range(16, 0, -1):
    _CTZ16[(1 << _n) - 1:: 1 << (_n + 1)] = _n
_CTZ16_FIRST = np.full(1 << 16, 16, np.uint8)  # index of the lowest set bit, 16 if none
for _n in range(15, -1, -1):
    _CTZ16_FIRST[1 << _n:: 1 << (_n + 1)] = _n
_BYTEMASK = np.array([(1 << (8 * n)) - 1 if n < 8 else (1 << 64) - 1 for n in range(9)], np.uint64)
_POW10 = 10.0 ** np.arange(9)

CHUNK_BYTES = 1 << 20


@dataclass
class Tokens:
    """Words of one chunk of ``n`` lines.

    cmd : (n,) int32 — ``ord(letter) << 16 | number`` of the command (``G1`` -> ``71 << 16 | 1``);
        -1 for a blank or comment-only line, -2 for an extended (non letter+number) command.
    values : (len(PARAMS), n) float64 — value of each word of :data:`PARAMS` (NaN when absent);
        one row per word, so a word's column over many lines is contiguous.
    starts, ends : (n,) int64 — byte span of each line in ``buf`` (``ends`` excludes the newline).
    code_ends : (n,) int64 — where the code part of each line stops (first ``;`` or ``(``).
    """

    buf: bytes
    cmd: np.ndarray
    values: np.ndarray
    starts: np.ndarray
    ends: np.ndarray
    code_ends: np.ndarray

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


def command_name(key: int) -> str:
    if key < 0:
        return "?"
    return f"{chr(key >> 16)}{key & 0xFFFF}"


def _parse8(words: np.ndarray, ndig: np.ndarray) -> np.ndarray:
    """Integer value of the first ``ndig`` (0..8) decimal digits packed little-endian in ``words``.

    words : (k,) uint64 — bytes already reduced to digit values 0..9.
    ndig : (k,) int — number of leading bytes that are digits.
    """
    w = words & _BYTEMASK[ndig]
    w = w << ((np.uint64(8) - ndig.astype(np.uint64)) * np.uint64(8) & np.uint64(63))
    w = ((w & np.uint64(0x0F0F0F0F0F0F0F0F)) * np.uint64(2561)) >> np.uint64(8)
    w = ((w & np.uint64(0x00FF00FF00FF00FF)) * np.uint64(6553601)) >> np.uint64(16)
    w = ((w & np.uint64(0x0000FFFF0000FFFF)) * np.uint64(42949672960001)) >> np.uint64(32)
    return w


def _u64_view(a: np.ndarray) -> np.ndarray:
    """``v[i]`` = the 8 bytes ``a[i:i+8]`` as a little-endian uint64 (unaligned, no copy)."""
    return np.ndarray((a.size - 8,), dtype="<u8", buffer=a, offset=0, strides=(1,))


_ZEROS = np.uint64(0x3030303030303030)
_LOW7 = np.uint64(0x7F7F7F7F7F7F7F7F)
_ADD = np.uint64(0x7676767676767676)
_HIGH = np.uint64(0x8080808080808080)


def _digit_run(t: np.ndarray) -> np.ndarray:
    """Number of leading decimal digits (0..8) of words already reduced by ``'0'`` per byte.

    A byte is a digit when its value is < 10: ``(v & 0x7f) + 0x76`` sets the high bit of every
    byte >= 10 without carrying into the next byte; the lowest flagged byte is found from the float
    exponent of the isolated lowest set bit.
    """
    flags = (((t & _LOW7) + _ADD) | t) & _HIGH
    low = flags & (~flags + np.uint64(1))
    _, e = np.frexp(low.astype(np.float64))
    q = (e.astype(np.int64) >> 3) - 1
    return np.where(flags == 0, 8, q)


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
    a = np.frombuffer(buf + b"\0" * _PAD, np.uint8)
    body = a[: len(buf)]
    nl = np.flatnonzero(body == 10)
    n = nl.size
    starts = np.empty(n, np.int64)
    if n:
        starts[0] = 0
        starts[1:] = nl[:-1] + 1
    ends = nl.astype(np.int64)
    # strip \r
    cr = (ends > starts) & (a[np.maximum(ends - 1, 0)] == 13)
    ends = ends - cr
    code_ends = ends.copy()
    sc = np.flatnonzero((body == 59) | (body == 40))
    if sc.size:
        lid = np.searchsorted(nl, sc)
        firsts = np.ones(sc.size, bool)
        firsts[1:] = lid[1:] != lid[:-1]
        lid = lid[firsts]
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
    if n and len(want) <= _FEW_MAX:
        tok = _tokenize_few(buf, a, nl, starts, ends, code_ends, fnb, want)
        if tok is not None:
            return tok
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


# --------------------------------------------------------------------------------------- reading
def _open_source(source) -> tuple[Iterator[bytes], str]:
    """An iterator of raw byte pieces and a display name for ``source``."""
    if isinstance(source, (str, os.PathLike)):
        name = os.fspath(source)
        try:
            fh = open(name, "rb")
        except OSError as exc:
            raise GcodeError(f"{name}: cannot read G-code ({exc.strerror or exc})") from None
        head = fh.read(2)
        fh.seek(0)
        if head == b"\x1f\x8b":
            fh = gzip.GzipFile(fileobj=fh)

        def gen(fh=fh):
            with fh:
                while True:
                    try:
                        piece = fh.read(CHUNK_BYTES)
                    except (OSError, EOFError, gzip.BadGzipFile) as exc:
                        raise GcodeError(f"{name}: cannot read G-code ({exc})") from None
                    if not piece:
                        return
                    yield piece

        return gen(), name
    if isinstance(source, (bytes, bytearray, memoryview)):
        data = bytes(source)
        return iter([data[i:i + CHUNK_BYTES] for i in range(0, len(data), CHUNK_BYTES)] or [b""]), "<bytes>"
    if isinstance(source, io.IOBase) or hasattr(source, "read"):
        name = getattr(source, "name", "<stream>")

        def gen_stream():
            while True:
                piece = source.read(CHUNK_BYTES)
                if not piece:
                    return
                yield piece.encode("utf-8", "replace") if isinstance(piece, str) else bytes(piece)

        return gen_stream(), str(name)
    try:
        it = iter(source)
    except TypeError:
        raise GcodeError(f"{source!r}: not a path, bytes or an iterable of lines") from None

    def gen_iter():
        for piece in it:
            if isinstance(piece, str):
                piece = piece.encode("utf-8", "replace")
            elif not isinstance(piece, (bytes, bytearray, memoryview)):
                raise GcodeError(f"<lines>: expected str or bytes lines, got {type(piece).__name__}")
            yield bytes(piece)

    return gen_iter(), "<lines>"


def _looks_binary(piece: bytes) -> str | None:
    """Why ``piece`` (the first bytes of a file) is not text G-code, or None."""
    if piece.startswith(b"GCDE"):
        return "binary G-code (.bgcode) is not supported; export ASCII G-code"
    sample = piece[:65536]
    if not sample:
        return None
    arr = np.frombuffer(sample, np.uint8)
    if np.count_nonzero(arr == 0):
        return "binary data (NUL bytes), not G-code"
    ctrl = (arr < 32) & (arr != 9) & (arr != 10) & (arr != 13)
    if ctrl.mean() > 0.01:
        return "binary data, not G-code"
    return None


MAX_LINE_BYTES = 1 << 16


def iter_chunks(source, *, chunk_bytes: int = CHUNK_BYTES, status: dict | None = None
                ) -> Iterator[tuple[bytes, str]]:
    """Chunks of whole lines (each ending with ``\\n``) from ``source``, and its display name.

    Memory is bounded by ``chunk_bytes`` plus one line; a line longer than 64 KiB is cut (its rest
    becomes new lines — such a line is garbage for G-code anyway). ``status["unterminated"]`` is
    set when the last line has no newline (a cut file).
    """
    pieces, name = _open_source(source)
    carry = b""
    checked = False
    pending: list[bytes] = []
    pending_len = 0
    for piece in pieces:
        if not checked and piece:
            why = _looks_binary(piece)
            if why:
                raise GcodeError(f"{name}: {why}")
            checked = True
        pending.append(piece)
        pending_len += len(piece)
        if pending_len < chunk_bytes:
            continue
        data = carry + b"".join(pending)
        pending, pending_len = [], 0
        cut = data.rfind(b"\n")
        if cut < 0:
            if len(data) > MAX_LINE_BYTES:
                yield data + b"\n", name
                carry = b""
            else:
                carry = data
            continue
        yield data[: cut + 1], name
        carry = data[cut + 1:]
        if len(carry) > MAX_LINE_BYTES:
            yield carry + b"\n", name
            carry = b""
    data = carry + b"".join(pending)
    if data:
        if not checked:
            why = _looks_binary(data)
            if why:
                raise GcodeError(f"{name}: {why}")
        if not data.endswith(b"\n"):
            data += b"\n"
            if status is not None:
                status["unterminated"] = True
        yield data, name


def source_name(source) -> str:
    if isinstance(source, (str, os.PathLike)):
        return os.fspath(source)
    return getattr(source, "name", "<lines>")


__all__ = ["PARAMS", "PARAM_COLUMN", "Tokens", "tokenize", "parse_numbers", "iter_chunks", "command_key",
           "command_name", "CHUNK_BYTES"]


def _iter_lines_debug(buf: bytes) -> Iterable[str]:  # pragma: no cover - debugging aid
    tok = tokenize(buf)
    for i in range(tok.n):
        yield f"{command_name(int(tok.cmd[i]))} {tok.values[:, i]}"
