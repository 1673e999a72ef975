"""Post-processing for PrusaSlicer, SuperSlicer and OrcaSlicer (and the Cura script's back end).

The slicer runs ``slicerplug postprocess GCODE`` after writing ``GCODE`` (in the GUI a temporary
``*.gcode.pp``), with its configuration in ``SLIC3R_<KEY>`` environment variables and the final name in
``SLIC3R_PP_OUTPUT_NAME``. :func:`postprocess_gcode` evaluates the file, builds our comment block
(:mod:`slicerplug.integrations.gcode_block`) and writes it in with :func:`write_block`, which never
changes a toolpath byte and never leaves a half-written file: it writes a sibling temp file, fsyncs
it and renames it over the original.

>>> result = postprocess_gcode("out.gcode", model="model.stl")     # doctest: +SKIP
>>> result.cost["per_feature"]["support"]["filament_mm"]            # doctest: +SKIP
"""
from __future__ import annotations

import contextlib
import os
import stat
import tempfile
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

from . import gcode_block

SUPPORT_SHARE_MIN = 0.10
"""Support filament share from which the decomposition saving is predicted."""
MODEL_SUFFIXES = (".stl", ".3mf", ".obj", ".ply", ".off")
GCODE_SUFFIXES = (".gcode", ".gco", ".g", ".ngc")
_TMP_TAG = ".slicerplug-"
_COPY_CHUNK = 1 << 20
_TEST_DELAY_ENV = "_SLICERPLUG_TEST_WRITE_DELAY_S"  # test hook only: sleep after each copied MiB


@dataclass
class PostprocessResult:
    """What :func:`postprocess_gcode` did. ``cost`` is :meth:`GcodeCost.to_dict`; ``saving`` the
    predicted decomposition (``None`` if not predicted); ``notes`` lines also written in the block."""

    path: Path
    final_name: Path
    block: bytes
    cost: dict
    saving: dict | None = None
    notes: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)


def final_output_name(gcode_path: str | os.PathLike, *, env: dict | None = None) -> Path:
    """Name the slicer will give the G-code: ``SLIC3R_PP_OUTPUT_NAME``, else the path without ``.pp``."""
    env = os.environ if env is None else env
    name = env.get("SLIC3R_PP_OUTPUT_NAME")
    if name:
        return Path(name)
    p = Path(gcode_path)
    return p.with_suffix("") if p.suffix.lower() == ".pp" else p


def _stem(path: Path) -> str:
    name = path.name
    low = name.lower()
    for suf in (".pp",) + tuple(s + ".gz" for s in GCODE_SUFFIXES) + GCODE_SUFFIXES:
        if low.endswith(suf):
            name, low = name[: -len(suf)], low[: -len(suf)]
    return name


def find_model(gcode_path: str | os.PathLike, *, env: dict | None = None) -> Path | None:
    """The source model of a G-code file, if it can be found.

    PrusaSlicer 2.5 exports no input path to post-processing scripts, so this looks at
    ``SLIC3R_INPUT_FILENAME`` / ``SLIC3R_INPUT_FILE`` (set by some forks or by the user) and then for a
    model with the G-code's base name (``.stl .3mf .obj .ply .off``) beside the final output and beside
    the G-code.
    """
    env = os.environ if env is None else env
    for key in ("SLIC3R_INPUT_FILENAME", "SLIC3R_INPUT_FILE"):
        val = env.get(key)
        if val and Path(val).is_file() and Path(val).suffix.lower() in MODEL_SUFFIXES:
            return Path(val)
    gpath = Path(gcode_path)
    final = final_output_name(gpath, env=env)
    dirs = []
    for d in (final.parent, gpath.parent):
        if d not in dirs:
            dirs.append(d)
    for stem in dict.fromkeys((_stem(final), _stem(gpath))):
        for d in dirs:
            for suf in MODEL_SUFFIXES:
                for cand in (d / (stem + suf), d / (stem + suf.upper())):
                    if cand.is_file():
                        return cand
    return None


def _pid_alive(pid: int) -> bool:
    if os.name != "posix":
        return True  # cannot tell cheaply: keep the file
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _remove_stale_temps(path: Path) -> None:
    """Remove temp files left by a post-processor that was killed (its pid no longer runs)."""
    prefix = f".{path.name}{_TMP_TAG}"
    with contextlib.suppress(OSError):
        for entry in os.scandir(path.parent):
            if not (entry.name.startswith(prefix) and entry.name.endswith(".tmp")):
                continue
            pid_text = entry.name[len(prefix):].split("-", 1)[0]
            if pid_text.isdigit() and not _pid_alive(int(pid_text)):
                with contextlib.suppress(OSError):
                    os.unlink(entry.path)


def write_block(path: str | os.PathLike, lines: list[str]) -> bytes:
    """Put our comment block made of ``lines`` into the G-code file ``path``; returns the block.

    Only comment lines are added (or our previous block replaced); every other byte, line endings
    included, is copied unchanged. Streams the file (memory bounded by
    :data:`gcode_block.HEAD_BYTES`). Writes ``.NAME.slicerplug-PID-XXXX.tmp`` beside ``path``, fsyncs it
    and ``os.replace``-s it over ``path``: killed at any moment, ``path`` holds either the old or the
    new content. Raises :class:`OSError` or :class:`gcode_block.BlockError`; ``path`` is then untouched.
    """
    path = Path(path)
    _remove_stale_temps(path)
    delay = float(os.environ.get(_TEST_DELAY_ENV) or 0.0)
    with open(path, "rb") as src:
        st = os.fstat(src.fileno())
        head = src.read(gcode_block.HEAD_BYTES)
        block = gcode_block.format_block(lines, newline=gcode_block.detect_newline(head))
        start, stop = gcode_block.splice(head, block)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}{_TMP_TAG}{os.getpid()}-", suffix=".tmp", dir=path.parent)
        try:
            with os.fdopen(fd, "wb") as dst:
                dst.write(head[:start])
                dst.write(block)
                dst.write(head[stop:])
                while True:
                    buf = src.read(_COPY_CHUNK)
                    if not buf:
                        break
                    dst.write(buf)
                    if delay:
                        dst.flush()
                        time.sleep(delay)
                dst.flush()
                os.fsync(dst.fileno())
                written = dst.tell()
            expected = st.st_size - (stop - start) + len(block)
            if written != expected:
                raise OSError(f"{path}: copied {written} bytes, expected {expected} (file changed while reading?)")
            with contextlib.suppress(OSError):
                os.chmod(tmp, stat.S_IMODE(st.st_mode))
            src.close()  # Windows cannot replace an open file
            os.replace(tmp, path)
        except BaseException:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
            raise
    if os.name == "posix":  # make the rename itself durable
        with contextlib.suppress(OSError):
            dfd = os.open(path.parent, os.O_RDONLY)
            try:
                os.fsync(dfd)
            finally:
                os.close(dfd)
    return block


def _write_report(result_dir: Path, model: Path, gcode: Path, html: Path, *, profile) -> str | None:
    """The HTML report of ``result_dir`` (with the whole model's G-code measured); returns why not on failure."""
    from costmodel.errors import CostModelError
    from slicerplug.errors import SlicerplugError
    from slicerplug.report import write_report

    try:
        write_report(result_dir / "summary.json", html, profiles=[profile], model=model, gcode=gcode)
    except (SlicerplugError, CostModelError, OSError, ValueError) as exc:
        return f"HTML report not written: {' '.join(str(exc).split()) or type(exc).__name__}"
    return None


def output_dir(gcode_path: Path, final: Path, model: Path, *, env: dict) -> Path:
    """Where parts and the report go: beside the final G-code; beside the model when the slicer
    uploads to a print host (``SLIC3R_PP_HOST`` other than ``File``: the G-code lives nowhere local)."""
    host = env.get("SLIC3R_PP_HOST")
    if host and host != "File":
        return model.parent
    if final.is_absolute() or final.parent != Path("."):
        return final.parent
    return gcode_path.parent


def _predict_saving(model: Path, gcode: Path, final: Path, *, decompose: bool, report: bool, profile,
                    env: dict, options=None) -> tuple[dict, list[str]]:
    """Decompose ``model``; with ``decompose`` the parts are exported into :func:`output_dir`."""
    notes: list[str] = []
    stem = _stem(final)
    saving: dict = {"model": model.name}
    from slicerplug.app import Options, decompose_model

    # the same run as `slicerplug decompose` (cost-model ranking included), so the saving written into the
    # G-code is the one the command line reports; the parts are kept only when asked for
    options = replace(options or Options(), profile=profile, picture=report, export=True)
    if decompose or report:
        where = output_dir(gcode, final, model, env=env)
        out_dir = where / f"{stem}.slicerplug-parts"
        best = decompose_model(model, out_dir, options).best
        saving.update(part_count=best.part_count, estimated_saving=best.estimated_saving, source=best.source)
        if decompose:
            saving["parts_dir"] = str(out_dir)
        if report:
            html = where / f"{stem}.slicerplug.html"
            why = _write_report(out_dir, model, gcode, html, profile=profile)
            if why:
                notes.append(why)
            else:
                saving["report"] = str(html)
    else:
        import tempfile

        with tempfile.TemporaryDirectory(prefix="slicerplug-postprocess-") as tmp:
            best = decompose_model(model, Path(tmp) / "parts", options).best
        saving.update(part_count=best.part_count, estimated_saving=best.estimated_saving, source=best.source)
    return saving, notes


def postprocess_gcode(gcode_path: str | os.PathLike, *, model: str | os.PathLike | None = None,
                      decompose: bool = False, report: bool = False, profile=None, env: dict | None = None,
                      strict: bool = False, options=None) -> PostprocessResult:
    """Evaluate ``gcode_path`` and write our cost block into it (see the module docstring).

    ``model``: the source model (else :func:`find_model`). The decomposition saving is predicted only
    when support is at least :data:`SUPPORT_SHARE_MIN` of the filament and a model is known;
    ``decompose`` also exports the parts into ``<final stem>.slicerplug-parts/`` beside the final
    output, ``report`` writes ``<final stem>.slicerplug.html`` there (the report of ``profile``). The
    prediction is :func:`slicerplug.app.decompose_model` with ``options`` (an :class:`slicerplug.app.Options`;
    None: the defaults), as ``slicerplug decompose``. A failing prediction becomes a
    note in the block (and a warning), unless ``strict``, when it raises. Raises
    :class:`costmodel.errors.GcodeError` for input that is not G-code, :class:`OSError` for file errors;
    the file is untouched whenever this raises.
    """
    path = Path(gcode_path)
    if not path.is_file():
        raise FileNotFoundError(2, "G-code file not found", str(path))
    if profile is not None:
        from costmodel.profiles import PrinterProfile

        if not isinstance(profile, PrinterProfile):
            raise TypeError(f"profile must be a PrinterProfile, got {type(profile).__name__}")
    return _postprocess_impl(path, model=None if model is None else Path(model), decompose=bool(decompose),
                             report=bool(report), profile=profile, env=os.environ if env is None else env,
                             strict=bool(strict), options=options)


def _postprocess_impl(path: Path, *, model, decompose, report, profile, env, strict, options) -> PostprocessResult:
    from costmodel.errors import CostModelError, GcodeError
    from costmodel.gcode import evaluate_gcode

    from slicerplug import __version__
    from slicerplug.errors import SlicerplugError

    final = final_output_name(path, env=env)
    cost_obj = evaluate_gcode(path, profile=profile)
    if cost_obj.moves == 0 and cost_obj.filament_mm == 0:
        raise GcodeError(f"{path}: no moves or extrusion found; is this G-code?")
    cost = cost_obj.to_dict()
    notes: list[str] = []
    warnings: list[str] = []
    saving = None
    total = cost["filament_mm"]
    share = cost["support_filament_mm"] / total if total > 0 else 0.0
    if model is not None and not model.is_file():
        raise FileNotFoundError(2, "model file not found", str(model))
    src_model = model or find_model(path, env=env)
    if share >= SUPPORT_SHARE_MIN:
        if src_model is None:
            notes.append(f"support is {share:.0%} of the filament; pass --model MODEL to predict the saving "
                         "of decomposing it")
        else:
            try:
                saving, extra = _predict_saving(src_model, path, final, decompose=decompose, report=report,
                                                profile=profile, env=env, options=options)
                notes += extra
            except (SlicerplugError, CostModelError, ValueError, OSError, RuntimeError) as exc:
                if strict:
                    raise
                msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
                notes.append(f"decomposition of {src_model.name} failed: {msg}")
                warnings.append(f"decomposition of {src_model} failed: {msg}")
    elif src_model is not None and (decompose or report):
        notes.append(f"support is only {share:.0%} of the filament: decomposition skipped")
    lines = gcode_block.cost_lines(cost, name=final.name, version=__version__, saving=saving)
    lines[-1:-1] = notes
    block = write_block(path, lines)
    return PostprocessResult(path=path, final_name=final, block=block, cost=cost, saving=saving, notes=notes,
                             warnings=warnings)
