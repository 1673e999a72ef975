"""Speed and memory of the G-code evaluator, side by side with the ``gcodeparser`` PyPI package.

Builds a ~100 MB G-code file in a temporary directory by repeating a real PrusaSlicer slice (made
here with prusa-slicer when available, else the test fixture), then measures, in rounds that run
every contender once (so a change in the machine's load hits them alike), the median of N rounds:

- ``slicerplug cost FILE --json`` as users run it: a fresh process, start-up and imports included,
  the full evaluation (tally + planner time): lines/s. Like an installed package, the child processes
  have a bytecode cache (``PYTHONPYCACHEPREFIX`` in the temporary directory, warmed by one run first;
  an editable install in a shell with ``PYTHONDONTWRITEBYTECODE=1`` recompiles our modules at every
  start, about 0.05 s: the extra row with that variable), and ``--no-time`` (filament only) once;
- ``gcodeparser.parse_gcode_lines`` iterating the same file in a fresh process (parsing only, no
  tally, no time): lines/s, and the ratio of the two (wall and CPU time);
- in-process ``evaluate_gcode`` with and without the planner (no start-up);
- peak RSS of a fresh process evaluating the 100 MB file and a 1 GB stream (the same bytes ten
  times, fed as an iterable) — memory must not grow with the input.

    python benchmarks/gcode_speed.py [--mb 100] [--stream-gb 1.0] [--repeat 3] [--skip-gcodeparser]

Needs ``pip install gcodeparser`` for the comparison (not a dependency of the package).
"""
from __future__ import annotations

import argparse
import gzip
import importlib.util
import json
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
FIXTURE = ROOT / "tests/data/gcode/prusa_sphere_support.gcode.gz"


def base_slice(tmp: Path) -> bytes:
    """A real slice: PrusaSlicer on a supported sphere, or the stored fixture."""
    if shutil.which("prusa-slicer"):
        from benchmarks.gcode_vs_slicers import make_models, slice_prusa

        models = make_models(tmp / "models")
        g = slice_prusa(models["sphere"], ["--layer-height", "0.2", "--support-material"], tmp / "base.gcode")
        return g.read_bytes()
    with gzip.open(FIXTURE, "rb") as fh:
        return fh.read()


def build_file(tmp: Path, mb: float) -> tuple[Path, bytes, bytes]:
    data = base_slice(tmp)
    cut = data.find(b"; filament used [mm]")
    body, trailer = (data[:cut], data[cut:]) if cut > 0 else (data, b"")
    reps = max(1, int(mb * 1e6 // len(body)))
    path = tmp / "big.gcode"
    with open(path, "wb") as fh:
        for _ in range(reps):
            fh.write(body)
        fh.write(trailer)
    return path, body, trailer


_CHILD = r"""
import json, sys, time
sys.path.insert(0, {root!r})
from costmodel.gcode import evaluate_gcode

def hwm_mb():  # this process's own peak RSS (VmHWM is reset by exec, unlike ru_maxrss)
    for line in open("/proc/self/status"):
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024

mode, path, reps = sys.argv[1], sys.argv[2], int(sys.argv[3])
base = hwm_mb()
t0 = time.perf_counter()
if mode == "file":
    c = evaluate_gcode(path)
else:
    def stream():  # the file read again and again in 1 MiB pieces: nothing held but one piece
        for _ in range(reps):
            with open(path, "rb") as fh:
                while True:
                    piece = fh.read(1 << 20)
                    if not piece:
                        break
                    yield piece
    c = evaluate_gcode(stream())
dt = time.perf_counter() - t0
print(json.dumps({{"rss_mb": hwm_mb(), "base_mb": base, "lines": c.lines, "moves": c.moves, "s": dt,
                  "layers": len(c.layers)}}))
"""


def child_rss(mode: str, path: Path, reps: int) -> dict:
    code = _CHILD.format(root=str(ROOT))
    res = subprocess.run([sys.executable, "-c", code, mode, str(path), str(reps)], capture_output=True,
                         text=True, check=True)
    return json.loads(res.stdout.strip().splitlines()[-1])


_GP_CHILD = r"""
import sys
from gcodeparser import parse_gcode_lines
n = 0
with open(sys.argv[1], "r", encoding="utf-8", errors="replace") as fh:
    for _ in parse_gcode_lines(fh):
        n += 1
print(n)
"""


def run_child(cmd: list[str], env: dict | None = None) -> tuple[float, float, str]:
    """Wall and CPU seconds (user + sys of the child) of one fresh process, and its stdout."""
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    w0 = time.perf_counter()
    res = subprocess.run(cmd, capture_output=True, text=True, check=True, cwd=str(ROOT), env=env)
    w = time.perf_counter() - w0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    return w, (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime), res.stdout


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mb", type=float, default=100.0, help="size of the test file (MB)")
    ap.add_argument("--stream-gb", type=float, default=1.0, help="size of the streamed input for the RSS test")
    ap.add_argument("--skip-gcodeparser", action="store_true")
    ap.add_argument("--repeat", type=int, default=3, help="rounds; medians are reported (the machine is shared)")
    args = ap.parse_args(argv)

    from costmodel.gcode import evaluate_gcode

    have_gp = not args.skip_gcodeparser and importlib.util.find_spec("gcodeparser") is not None
    if not args.skip_gcodeparser and not have_gp:
        print("gcodeparser not installed (pip install gcodeparser); skipping the comparison", file=sys.stderr)
    with tempfile.TemporaryDirectory(prefix="gcode_speed_") as tmpd:
        tmp = Path(tmpd)
        path, body, _ = build_file(tmp, args.mb)
        size = path.stat().st_size
        with open(path, "rb") as fh:
            nlines = sum(chunk.count(b"\n") for chunk in iter(lambda: fh.read(1 << 24), b""))
        runs: dict[str, list[tuple[float, float]]] = {}
        load = []
        cli = [sys.executable, "-m", "slicerplug", "cost", str(path), "--json"]
        env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
        env["PYTHONPYCACHEPREFIX"] = str(tmp / "pycache")  # compiled once, like an installed package
        tiny = tmp / "tiny.gcode"
        tiny.write_bytes(body[:4096].rsplit(b"\n", 1)[0] + b"\n")
        run_child(cli[:4] + [str(tiny), "--json"], env)  # warm the bytecode cache
        if have_gp:
            run_child([sys.executable, "-c", _GP_CHILD, str(tiny)], env)
        doc = None
        for r in range(args.repeat):
            load.append(os.getloadavg()[0])
            w, c, out = run_child(cli, env)
            runs.setdefault("cli", []).append((w, c))
            doc = json.loads(out)
            if have_gp:
                w, c, _out = run_child([sys.executable, "-c", _GP_CHILD, str(path)], env)
                runs.setdefault("gp", []).append((w, c))
            if r == 0:
                plain = {k: v for k, v in env.items() if k != "PYTHONPYCACHEPREFIX"}
                plain["PYTHONDONTWRITEBYTECODE"] = "1"  # numpy's and the stdlib's own caches still serve
                runs["cli_nocache"] = [run_child(cli, plain)[:2]]
                runs["cli_notime"] = [run_child(cli + ["--no-time"], env)[:2]]
            for key, planner in (("full", True), ("tally", False)):
                w0, c0 = time.perf_counter(), time.process_time()
                cost = evaluate_gcode(path, planner=planner)
                runs.setdefault(key, []).append((time.perf_counter() - w0, time.process_time() - c0))
        reps_stream = max(1, round(args.stream_gb * 1e9 / size))
        rss_file = child_rss("file", path, 1)
        rss_stream = child_rss("stream", path, reps_stream)

    def med(key, i):
        return statistics.median(r[i] for r in runs[key])

    print(f"File: {size / 1e6:.0f} MB, {nlines:,} lines, {doc['moves']:,} moves (a real PrusaSlicer 2.5 slice repeated);"
          f" machine: {os.cpu_count()} cores, load average {min(load):.1f}-{max(load):.1f} at the start of the"
          f" rounds, {os.getloadavg()[0]:.1f} at the end; medians of {args.repeat} rounds\n")
    print("| run | wall s | CPU s | throughput (wall) | throughput (CPU) |")
    print("|---|---:|---:|---:|---:|")
    names = {"cli": "`slicerplug cost FILE --json` (fresh process: start-up + tally + planner time)",
             "cli_nocache": "the same with `PYTHONDONTWRITEBYTECODE=1` (our modules compiled at every start; first round only)",
             "cli_notime": "`slicerplug cost FILE --json --no-time` (filament only; first round only)",
             "gp": "gcodeparser 0.3.0, fresh process: parse only",
             "full": "in-process `evaluate_gcode(path)` (tally + planner time)",
             "tally": "in-process `evaluate_gcode(path, planner=False)` (parse + tally)"}
    for key in ("cli", "cli_nocache", "cli_notime", "gp", "full", "tally"):
        if key in runs:
            w, c = med(key, 0), med(key, 1)
            print(f"| {names[key]} | {w:.2f} | {c:.2f} | {nlines / w / 1e6:.2f} M lines/s | {nlines / c / 1e6:.2f} M lines/s |")
    if "gp" in runs:
        print(f"\n`slicerplug cost --json` vs gcodeparser (same file, same rounds): {med('gp', 0) / med('cli', 0):.1f}x wall,"
              f" {med('gp', 1) / med('cli', 1):.1f}x CPU; per round (wall): "
              + ", ".join(f"{g[0] / c[0]:.1f}x" for g, c in zip(runs["gp"], runs["cli"])))
    w = med("cli", 0)
    print(f"\n`slicerplug cost --json` end to end: {nlines / w / 1e6:.2f} M lines/s wall (median), per round: "
          + ", ".join(f"{nlines / r[0] / 1e6:.2f}" for r in runs["cli"]) + " (target >= 1 M lines/s)")
    print(f"\nplanner time of the file: {doc['time_s']:.3f} s over {doc['moves']:,} moves")
    print("\n| input (full evaluation, fresh process) | lines | layers in the result | peak RSS MB (after imports) |")
    print("|---|---:|---:|---:|")
    print(f"| file, {size / 1e6:.0f} MB | {rss_file['lines']:,} | {rss_file['layers']:,} | {rss_file['rss_mb']:.0f}"
          f" ({rss_file['base_mb']:.0f}) |")
    print(f"| stream of {reps_stream * size / 1e9:.2f} GB (iterable of 1 MiB pieces) | {rss_stream['lines']:,} |"
          f" {rss_stream['layers']:,} | {rss_stream['rss_mb']:.0f} ({rss_stream['base_mb']:.0f}) |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
