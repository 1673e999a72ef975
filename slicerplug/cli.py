"""The ``slicerplug`` command.

Each sub-command lives in its own module under :mod:`slicerplug.commands`, exposing
``register(subparsers)`` which adds its parser and sets ``func`` to a ``run(args) -> int``.
Modules are discovered, so adding a command never touches this file. Only the module of the command
being run is imported (all of them for ``--help`` or an unknown command), so ``slicerplug cost`` does not
pay for importing the decomposition engine.
"""
from __future__ import annotations

import argparse
import importlib
import pkgutil
import re
import sys

from costmodel.errors import CostModelError

from . import __version__, commands
from .errors import SlicerplugError


def _command_modules() -> list[str]:
    return sorted(m.name for m in pkgutil.iter_modules(commands.__path__) if not m.name.startswith("_"))


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The parser with every sub-command, or only ``command``'s when it names one."""
    parser = argparse.ArgumentParser(
        prog="slicerplug",
        description="Cut models into parts that print without support, and prove the saving.",
    )
    parser.add_argument("--version", action="version", version=f"slicerplug {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    names = _command_modules()
    wanted = (command or "").replace("-", "_")
    for name in [wanted] if wanted in names else names:
        importlib.import_module(f"{commands.__name__}.{name}").register(sub)
    return parser


_NEGATIVE_VECTOR = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?(,\s*-?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?)+$")


def attach_negative_vectors(argv: list[str]) -> list[str]:
    """``--up -1,0,0`` as users type it: argparse reads ``-1,0,0`` as an option, so a comma-separated
    vector with a leading minus is attached to the long option before it (``--up=-1,0,0``)."""
    out: list[str] = []
    for tok in argv:
        prev = out[-1] if out else ""
        if _NEGATIVE_VECTOR.match(tok) and prev.startswith("--") and "=" not in prev:
            out[-1] = f"{prev}={tok}"
        else:
            out.append(tok)
    return out


def main(argv: list[str] | None = None) -> int:
    argv = attach_negative_vectors(sys.argv[1:] if argv is None else list(argv))
    parser = build_parser(argv[0] if argv and not argv[0].startswith("-") else None)
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help(sys.stderr)
        return 2
    try:
        return int(args.func(args) or 0)
    except (SlicerplugError, CostModelError, ValueError, OSError) as exc:
        # ValueError covers enum option errors; OSError a missing or unreadable file.
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        if isinstance(exc, OSError) and getattr(exc, "filename", None) and exc.filename not in msg:
            msg = f"{exc.filename}: {msg}"
        print(f"slicerplug: error: {msg}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("slicerplug: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
