"""Reading G-code in chunks of whole lines from a path (``.gz`` too), bytes, a stream or an
iterable of lines, with the checks that reject binary input before any parsing."""
from __future__ import annotations

import gzip
import io
import os
from typing import Iterator

import numpy as np

from ..errors import GcodeError

CHUNK_BYTES = 1 << 20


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


def keep_freed_memory() -> bool:
    """Ask glibc's allocator to keep freed memory for reuse (for a command-line process).

    The evaluator's numpy temporaries are 0.1–4 MB each; by default glibc serves blocks above its
    mmap threshold with fresh pages and returns freed heap tops to the system, so every chunk faults
    its arrays in again (about 90 k page faults and 0.2 s of kernel time on a 100 MB file). Raising
    the mmap and trim thresholds to 32 MiB keeps the chunk's working set mapped (a few MB more
    peak RSS). Process-wide, so it is the caller's choice (``slicerplug cost`` makes it); returns
    whether it took effect (False off glibc)."""
    try:
        import ctypes

        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):
        return False
    m_trim_threshold, m_mmap_threshold = -1, -3
    return bool(mallopt(m_mmap_threshold, 1 << 25)) and bool(mallopt(m_trim_threshold, 1 << 25))


def source_name(source) -> str:
    if isinstance(source, (str, os.PathLike)):
        return os.fspath(source)
    return getattr(source, "name", "<lines>")


__all__ = ["CHUNK_BYTES", "MAX_LINE_BYTES", "iter_chunks", "keep_freed_memory", "source_name"]
