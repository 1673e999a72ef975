"""Batch runs over catalogs: every model of a folder or list, one result folder each, one catalog table.

``run_batch(inputs, OUT)`` decomposes and costs every model with :func:`process_model` (the task, one
per model) on a local process pool, or on a Dask distributed cluster when given ``scheduler=`` (an
address such as ``tcp://10.0.0.5:8786``) or ``client=``. Each model gets ``OUT/<model>/`` (the
``summary.json`` contract, parts, picture, ``cost.json``) and a done-marker ``OUT/<model>/result.json``
written last; the folder is built under a temp name and renamed into place, so a reader (and
``resume``) never sees half a result. A failure in one model becomes a ``failed`` row, never the end of
the run. At the end (also after an interruption) ``OUT/catalog.csv``, ``OUT/catalog.parquet`` (when
pyarrow is importable) and ``OUT/index.html`` are written from the rows.

With Dask, the workers must import slicerplug and see ``OUT`` and the inputs at the same paths (a shared
file system); see docs/batch.md.
"""
from __future__ import annotations

import csv
import html
import io
import os
import re
import shutil
import tempfile
import time
import uuid
from dataclasses import dataclass, field, replace
from pathlib import Path

from costmodel.errors import CostModelError

from .app import Options
from .errors import InputError, SlicerplugError
from .fileio import atomic_write_bytes, atomic_write_json, atomic_write_text
from .progress import Reporter, Silent
from .input.shape import SUPPORTED_SUFFIXES

DONE_MARKER = "result.json"
COLUMNS = ("model", "dimension", "status", "error", "part_count",
           "whole_support_filament_mm", "parts_support_filament_mm", "whole_filament_mm", "parts_filament_mm",
           "whole_time_s", "parts_time_s", "estimated_saving", "deficit_saving", "seconds", "input")
TIMING_COLUMNS = ("seconds",)
_COST_COLUMNS = COLUMNS[5:11]


@dataclass
class BatchReport:
    """Outcome of :func:`run_batch`: catalog ``rows`` in input order, which models were ``computed``
    in this run and which were ``reused`` from a previous one (``resume``), wall ``seconds``, and
    ``first_result_s`` (time from start to the first finished model, None if none finished)."""

    rows: list[dict]
    computed: list[str] = field(default_factory=list)
    reused: list[str] = field(default_factory=list)
    seconds: float = 0.0
    first_result_s: float | None = None

    def counts(self) -> dict[str, int]:
        out = {"ok": 0, "failed": 0, "skipped": 0}
        for r in self.rows:
            out[r["status"]] = out.get(r["status"], 0) + 1
        return out


# ---------------------------------------------------------------------------------------------- inputs

def discover_inputs(source: str | os.PathLike, *, exclude: str | os.PathLike | None = None) -> list[Path]:
    """Model files of ``source``: a folder (searched recursively, hidden entries and ``exclude`` left out,
    supported suffixes only), a list file (one path a line, relative to the list's folder, ``#``
    comments), or a single model file. Raises :class:`InputError` when nothing is found."""
    src = Path(source)
    if not src.exists():
        raise InputError(src, "not found (expected a folder of models or a list of paths)")
    if src.is_dir():
        ex = Path(exclude).resolve() if exclude is not None else None
        found = []
        for f in sorted(src.rglob("*")):
            rel = f.relative_to(src).parts
            if (f.is_file() and f.suffix.lower() in SUPPORTED_SUFFIXES and not any(s.startswith(".") for s in rel)
                    and not (ex is not None and (ex == f.resolve() or ex in f.resolve().parents))):
                found.append(f.resolve())
        if not found:
            raise InputError(src, f"no model files found (looked for {' '.join(SUPPORTED_SUFFIXES)})")
        return found
    if src.suffix.lower() in SUPPORTED_SUFFIXES:
        return [src.resolve()]
    try:
        text = src.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise InputError(src, "is neither a model file nor a text list of paths") from None
    paths = []
    for line in map(str.strip, text.splitlines()):
        if line and not line.startswith("#"):
            p = Path(line).expanduser()
            paths.append((p if p.is_absolute() else src.parent / p).resolve())
    if not paths:
        raise InputError(src, "the list names no model files")
    return paths


def model_names(paths: list[Path]) -> list[str]:
    """One folder-safe, unique name per path: the file stem; ``stem_ext`` and then ``stem_ext_2`` … when
    stems collide."""
    def clean(s: str) -> str:
        return re.sub(r"[^A-Za-z0-9._-]+", "_", s).strip("._") or "model"

    stems = [clean(Path(p).stem) for p in paths]
    names, used = [], set()
    for p, stem in zip(paths, stems):
        name = stem if stems.count(stem) == 1 else f"{stem}_{clean(Path(p).suffix)}"
        base, i = name, 2
        while name.lower() in used:
            name, i = f"{base}_{i}", i + 1
        used.add(name.lower())
        names.append(name)
    return names


# ------------------------------------------------------------------------------------------------ task

def empty_row(model: str, input_path, *, status: str = "failed", error: str = "") -> dict:
    row = dict.fromkeys(COLUMNS)
    row.update(model=model, status=status, error=error, input=str(input_path))
    return row


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return text[0] if text else type(exc).__name__


def process_model(input_path: str | os.PathLike, out_root: str | os.PathLike, model: str, *,
                  options: Options = Options()) -> dict:
    """The per-model task: decompose ``input_path`` and cost it into ``out_root/model/``; returns its row.

    Never raises for a bad model (the row says ``failed`` and why); the folder appears complete or not
    at all, its ``result.json`` (the row) written last.
    """
    t0 = time.perf_counter()
    out_root = Path(out_root)
    out_root.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix=f".{model}.", suffix=".work", dir=out_root))
    os.chmod(work, 0o755)  # mkdtemp makes it private; the published folder should read like any other
    row = empty_row(model, input_path)
    failure = None
    try:
        try:
            row.update(_process_impl(Path(input_path), work, options, t0))
            row["status"] = "ok"
        except (SlicerplugError, CostModelError, ValueError, OSError) as exc:
            row["error"], failure = _one_line(exc), exc
        except Exception as exc:  # noqa: BLE001 - one model's bug must not end a catalog run
            row["error"], failure = f"internal error: {type(exc).__name__}: {_one_line(exc)}", exc
        if failure is not None:  # the whole story beside the one-line error
            import traceback

            atomic_write_text(work / "error.txt", "".join(traceback.format_exception(failure)))
        row["seconds"] = round(time.perf_counter() - t0, 3)
        atomic_write_json(work / DONE_MARKER, {"row": row, "options": options.fingerprint()})
        _publish(work, out_root / model)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return row


def _process_impl(path: Path, work: Path, options: Options, t0: float) -> dict:
    from .app import decompose_model
    from .input.shape import load_shape

    shape = load_shape(path)
    # the parts are costed below: always exported, whatever the options say
    doc = decompose_model(shape, work, replace(options, export=True)).to_summary()
    row = {"dimension": shape.dimension, "part_count": doc["part_count"],
           "estimated_saving": doc.get("estimated_saving"), "deficit_saving": doc.get("deficit_saving")}
    if shape.dimension == 3:
        row.update(_cost_columns(shape.mesh, doc, work, options.profile))
    return row


def _cost_columns(mesh, doc: dict, folder: Path, profile) -> dict:
    """Whole (best orientation) vs exported parts (print frame) by the cost model; writes cost.json."""
    import trimesh

    from costmodel.mesh.cost import compare

    # a part the planar cuts left without volume has "file": None ("missing"): nothing to print
    parts = [trimesh.load(str(folder / p["file"]), force="mesh", process=False) for p in doc["parts"] if p.get("file")]
    if not parts:
        raise InputError(doc.get("input", folder.name), "the export wrote no part files")
    cmp = compare(mesh, parts, profile)
    atomic_write_json(folder / "cost.json", cmp.to_dict())
    return {"whole_support_filament_mm": round(cmp.whole.support_filament_mm, 3),
            "parts_support_filament_mm": round(cmp.parts_support_filament_mm, 3),
            "whole_filament_mm": round(cmp.whole.filament_mm, 3),
            "parts_filament_mm": round(cmp.parts_filament_mm, 3),
            "whole_time_s": round(cmp.whole.time_s, 2), "parts_time_s": round(cmp.parts_time_s, 2),
            "estimated_saving": round(cmp.saving, 6)}


def _publish(work: Path, final: Path) -> None:
    """Rename the finished ``work`` folder to ``final`` (an older ``final`` is moved aside, then removed)."""
    for _attempt in range(5):
        trash = None
        if final.exists():
            trash = final.with_name(f".{final.name}.{uuid.uuid4().hex[:8]}.old")
            try:
                os.rename(final, trash)
            except FileNotFoundError:  # another attempt of the same model moved it first
                trash = None
        try:
            os.rename(work, final)
        except OSError:  # a concurrent attempt published in between: go round again
            continue
        finally:
            if trash is not None:
                shutil.rmtree(trash, ignore_errors=True)
        return
    raise OSError(f"{final}: could not move the finished result into place")


def read_done(out_root: str | os.PathLike, model: str) -> dict | None:
    """The done-marker of ``out_root/model`` (``{"row": ..., "options": ...}``) or None."""
    import json

    p = Path(out_root) / model / DONE_MARKER
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return doc if isinstance(doc, dict) and isinstance(doc.get("row"), dict) else None


# ----------------------------------------------------------------------------------------------- runs

def run_batch(inputs, out_dir: str | os.PathLike, *, options: Options = Options(),
              workers: int | None = None, scheduler: str | None = None, client=None, resume: bool = False,
              retries: int = 2, progress: Reporter | None = None) -> BatchReport:
    """Run :func:`process_model` for every path of ``inputs`` (list of paths, or a folder / list file
    for :func:`discover_inputs`) into ``out_dir``; write the catalog; return a :class:`BatchReport`.

    ``workers`` : local process count (default: CPU count). ``scheduler`` / ``client`` : run on that
    Dask cluster instead. ``resume`` : keep models whose done-marker says ``ok`` for the same input and
    options. ``retries`` : how often a task lost with its worker (or raising) is tried again.
    """
    out = Path(out_dir).resolve()
    paths = discover_inputs(inputs, exclude=out) if isinstance(inputs, (str, os.PathLike)) else \
        [Path(p).resolve() for p in inputs]
    if workers is not None and workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    if retries < 0:
        raise ValueError(f"retries must be >= 0, got {retries}")
    return _run_batch_impl(paths, out, options=options, workers=workers, scheduler=scheduler, client=client,
                           resume=resume, retries=retries, progress=progress or Silent())


def _run_batch_impl(paths, out: Path, *, options, workers, scheduler, client, resume, retries, progress):
    t0 = time.perf_counter()
    out.mkdir(parents=True, exist_ok=True)
    jobs = list(zip(model_names(paths), paths))
    report = BatchReport(rows=[])
    rows: dict[str, dict] = {}
    todo = []
    fp = options.fingerprint()
    for model, path in jobs:
        if path.suffix.lower() not in SUPPORTED_SUFFIXES:
            kind = f"'{path.suffix}'" if path.suffix else "(none)"
            rows[model] = empty_row(model, path, status="skipped", error=f"{path.name}: unsupported file type {kind}")
            continue
        done = read_done(out, model) if resume else None
        if done and done["row"].get("status") == "ok" and done["row"].get("input") == str(path) \
                and done.get("options") == fp:
            rows[model] = done["row"]
            report.reused.append(model)
        else:
            todo.append((model, path))
    progress.stage(f"batch: {len(todo)} model(s) to run, {len(report.reused)} done before")
    try:
        for row in _execute(todo, out, options, workers=workers, scheduler=scheduler, client=client,
                            retries=retries):
            if report.first_result_s is None:
                report.first_result_s = time.perf_counter() - t0
            rows[row["model"]] = row
            report.computed.append(row["model"])
            progress.advance(len(report.computed), len(todo), row["model"])
        _sweep(out, report.computed)
    finally:
        report.rows = [rows[m] for m, _ in jobs if m in rows]
        report.seconds = time.perf_counter() - t0
        write_catalog(out, report.rows)
        progress.close()
    return report


def _sweep(out: Path, models) -> None:
    """Remove temp folders that attempts of ``models`` left behind (a worker killed mid-task)."""
    for m in models:
        for pattern in (f".{m}.*.work", f"..{m}.*.tmp", f".{m}.*.old"):
            for p in out.glob(pattern):
                shutil.rmtree(p, ignore_errors=True)


def _execute(todo, out: Path, options, *, workers, scheduler, client, retries):
    """Yield each model's row as it finishes (local pool or Dask)."""
    if not todo:
        return
    if scheduler is not None or client is not None:
        yield from _execute_dask(todo, out, options, scheduler=scheduler, client=client, retries=retries)
    else:
        yield from _execute_local(todo, out, options, workers=workers or os.cpu_count() or 1, retries=retries)


def _execute_local(todo, out: Path, options, *, workers: int, retries: int):
    """At most ``workers`` models in flight (so an interruption stops after the running ones); a dead
    worker process breaks the pool: the models it held are tried again in a new pool, ``retries`` times."""
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool

    queue = list(todo)
    lost: dict[str, int] = {}
    ctx = multiprocessing.get_context("spawn")  # no fork under the progress thread
    while queue:
        pool = ProcessPoolExecutor(max_workers=min(workers, len(queue)), mp_context=ctx)
        running: dict = {}
        try:
            while queue or running:
                while queue and len(running) < workers:
                    m, p = queue[0]
                    running[pool.submit(process_model, str(p), str(out), m, options=options)] = (m, p)
                    queue.pop(0)
                finished, _ = wait(running, return_when=FIRST_COMPLETED)
                for fut in finished:
                    m, p = running.pop(fut)
                    try:
                        row = fut.result()
                    except BrokenProcessPool:
                        lost[m] = lost.get(m, 0) + 1
                        if lost[m] > retries:
                            row = empty_row(m, p, error=f"worker process died {lost[m]} time(s) on this model")
                        else:
                            queue.append((m, p))
                            continue
                    yield row
                if any(isinstance(f.exception(), BrokenProcessPool) for f in running if f.done()):
                    break
        except BrokenProcessPool:  # submit() on a broken pool
            pass
        finally:
            pool.shutdown(wait=True, cancel_futures=True)
        queue.extend(running.values())  # models the broken pool still held
        running.clear()


def _execute_dask(todo, out: Path, options, *, scheduler, client, retries):
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise SlicerplugError("a Dask scheduler needs Dask: pip install 'slicerplug[dask]'") from None

    own = client is None
    if own:
        client = Client(scheduler, timeout="30s")
    try:
        token = uuid.uuid4().hex[:8]
        futs, jobs = [], {}
        for m, p in todo:
            fut = client.submit(process_model, str(p), str(out), m, options=options, key=f"slicerplug-{m}-{token}",
                                retries=retries, pure=False)
            futs.append(fut)
            jobs[fut.key] = (m, p)
        for fut in as_completed(futs):
            m, p = jobs[fut.key]
            try:
                row = fut.result()
            except Exception as exc:  # noqa: BLE001 - KilledWorker, lost scheduler data: that model fails
                row = empty_row(m, p, error=f"task lost on the cluster: {type(exc).__name__}: {_one_line(exc)}")
            fut.release()
            yield row
    finally:
        if own:
            client.close()


# -------------------------------------------------------------------------------------------- catalog

def catalog_csv(rows: list[dict]) -> str:
    """CSV text of ``rows`` with :data:`COLUMNS` (empty cells for missing values)."""
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=COLUMNS, extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in COLUMNS})
    return buf.getvalue()


def read_catalog(path: str | os.PathLike) -> list[dict]:
    """Rows of a ``catalog.csv`` as dicts of strings."""
    with open(path, newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


def write_catalog(out_dir: str | os.PathLike, rows: list[dict]) -> list[Path]:
    """Write ``catalog.csv``, ``catalog.parquet`` (pyarrow importable) and ``index.html``; return the paths."""
    out = Path(out_dir)
    written = [out / "catalog.csv", out / "index.html"]
    atomic_write_text(written[0], catalog_csv(rows))
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        pass
    else:
        table = pa.Table.from_pylist([{k: r.get(k) for k in COLUMNS} for r in rows], schema=_arrow_schema(pa))
        buf = pa.BufferOutputStream()
        pq.write_table(table, buf)
        atomic_write_bytes(out / "catalog.parquet", buf.getvalue().to_pybytes())
        written.append(out / "catalog.parquet")
    atomic_write_text(written[1], index_html(rows, out))
    return written


def _arrow_schema(pa):
    types = {"model": pa.string(), "dimension": pa.int8(), "status": pa.string(), "error": pa.string(),
             "part_count": pa.int32(), "input": pa.string()}
    return pa.schema([(c, types.get(c, pa.float64())) for c in COLUMNS])


def _fmt(v, kind: str = "") -> str:
    if v is None or v == "":
        return ""
    if kind == "pct":
        return f"{float(v):.1%}"
    if isinstance(v, float):
        return f"{v:,.1f}"
    return html.escape(str(v))


def index_html(rows: list[dict], out: Path) -> str:
    """A self-contained HTML page (inline CSS and sort script, relative links): totals and one row per model."""
    ok = [r for r in rows if r["status"] == "ok"]
    failed = sum(r["status"] == "failed" for r in rows)
    sw = sum(r["whole_support_filament_mm"] or 0 for r in ok)
    sp = sum(r["parts_support_filament_mm"] or 0 for r in ok if r["whole_support_filament_mm"] is not None)
    total = f"{1 - sp / sw:.1%}" if sw > 0 else "n/a"
    head = "".join(f"<th onclick='s({i})'>{html.escape(c)}</th>" for i, c in enumerate(("picture",) + COLUMNS[:-1]))
    body = []
    for r in rows:
        m = html.escape(r["model"])
        pic = out / r["model"] / "decomposition.png"
        img = f"<a href='{m}/summary.json'><img src='{m}/decomposition.png' loading='lazy'></a>" if pic.exists() else ""
        cells = [img] + [_fmt(r.get(c), "pct" if c.endswith("saving") else "") for c in COLUMNS[:-1]]
        cells[3] = f"<span class='{html.escape(r['status'])}'>{cells[3]}</span>"
        body.append("<tr>" + "".join(f"<td>{c}</td>" for c in cells) + "</tr>")
    return f"""<!doctype html><html><head><meta charset="utf-8"><title>slicerplug batch</title>
<style>body{{font:14px sans-serif;margin:1.5em}}table{{border-collapse:collapse}}td,th{{border:1px solid #ccc;
padding:3px 6px;text-align:right}}th{{cursor:pointer;background:#eee}}td:nth-child(2),td:nth-child(5){{text-align:left}}
img{{height:64px}}.ok{{color:#070}}.failed{{color:#b00}}.skipped{{color:#888}}</style></head><body>
<h1>slicerplug batch: {len(rows)} model(s)</h1>
<p>{len(ok)} ok, {failed} failed, {len(rows) - len(ok) - failed} skipped. Support filament of the 3D models
(cost model): whole {sw:,.0f} mm, parts {sp:,.0f} mm, saving {total}.
Table: <a href="catalog.csv">catalog.csv</a>. Click a heading to sort.</p>
<table id="t"><thead><tr>{head}</tr></thead><tbody>
{chr(10).join(body)}
</tbody></table>
<script>function s(i){{const b=document.querySelector('#t tbody'),r=[...b.rows],k=x=>x.cells[i].innerText,
n=v=>parseFloat(v.replace(/[,%]/g,''));const d=b.dataset.c==i?-1:1;b.dataset.c=d>0?i:'';
r.sort((a,c)=>{{const x=n(k(a)),y=n(k(c));return d*(isNaN(x)||isNaN(y)?k(a).localeCompare(k(c)):x-y)}});
r.forEach(x=>b.appendChild(x))}}</script></body></html>
"""
