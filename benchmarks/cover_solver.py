"""The CP-SAT exact cover (§4.4): the current formulation vs the direct one, side by side, same answers.

Direct (what :mod:`slicerplug.decompose.cover` did until 3784699): for every part count ``l = 1..max``
one model ``sum_{c ∋ b} x_c == 1`` (linear), ``sum x_c == l``, minimise the waste. Current: one solve for
the fewest part count (part counts below it are not tried), that cover as the hint at its part count,
``AddExactlyOne`` per block, stop at a zero-waste cover.

The cover problems are captured from real runs of the pipeline (every ``solve_covers`` call of
``decompose`` on each shape, the BSP covers' included since 3bade85, default settings unless
``--samples``), then each is solved by both, in turn, with the same time limit and seed; the
per-part-count wastes must agree (the current one may stop early after a zero-waste cover: part counts
beyond it are not compared).

    nice python benchmarks/cover_solver.py [--shapes examples/house.geojson,/tmp/spool.stl] [--samples N]

``--against defaults``: instead of the direct formulation, the current one with CP-SAT's default search
parameters (what :func:`slicerplug.decompose.cover._solve` used until 5f8659b: no ``linearization_level``,
presolve probing on) against the current parameters, on the same captured problems; "same covers" counts
problems whose covers (part counts, wastes and chosen candidates) are identical, "same wastes" those with
the same least waste per part count, "lower" those where the current parameters proved a lower waste.

    python benchmarks/cover_solver.py --against defaults --shapes meshes/extruder_idler.obj,meshes/frog_legs.obj

``--against hint``: the same comparison against the current code without the split hint (each part
count's solve started from the last optimum with one part split in two, :func:`cover._split_hint`, added
in 3bade85).

    R=/tmp/slicerplug-real-slicer/runs  # the real-slicer benchmark's scaled meshes
    python benchmarks/cover_solver.py --against hint --shapes $R/extruder_idler/extruder_idler.stl,examples/mushroom.stl
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

DATA = HERE.parents[1] / "shared" / "data"
SHAPES = ("examples/house.geojson", "examples/ibeam.wkt", "examples/mushroom.stl", "paperlike:lamp",
          "paperlike:table_with_legs", "meshes/cow.obj", "meshes/spice_bracket.stl")


def _reference(members, waste, *, max_parts, mode, time_limit_s, seed, first_only):
    """The direct formulation: one CP-SAT model per part count (no bound, no hint, linear constraints)."""
    from ortools.sat.python import cp_model

    from slicerplug.decompose.cover import CoverMode

    p, B = members.shape
    by_block = [np.flatnonzero(members[:, b]) for b in range(B)]
    out = {}
    for l in range(1, min(max_parts, B) + 1):
        model = cp_model.CpModel()
        x = [model.NewBoolVar(f"x{c}") for c in range(p)]
        for b in range(B):
            terms = [x[c] for c in by_block[b]]
            model.Add(sum(terms) == 1) if mode is CoverMode.EXACT else model.Add(sum(terms) >= 1)
        model.Add(sum(x) == l)
        model.Minimize(sum(int(w) * v for w, v in zip(waste, x)))
        solver = cp_model.CpSolver()
        solver.parameters.max_time_in_seconds = float(time_limit_s)
        solver.parameters.num_workers = 1
        solver.parameters.random_seed = int(seed)
        status = solver.Solve(model)
        if status in (cp_model.OPTIMAL, cp_model.FEASIBLE):
            out[l] = int(sum(int(waste[c]) for c in range(p) if solver.Value(x[c])))
            if first_only:
                break
    return out


def _default_params_solve(model, *, time_limit_s: float, seed: int):
    """cover._solve as it was until 5f8659b: CP-SAT's default search parameters."""
    from ortools.sat.python import cp_model

    from slicerplug.decompose.cover import WALL_CAP

    solver = cp_model.CpSolver()
    solver.parameters.max_deterministic_time = float(time_limit_s)
    solver.parameters.max_time_in_seconds = WALL_CAP * float(time_limit_s)
    solver.parameters.num_workers = 1
    solver.parameters.random_seed = int(seed)
    return solver, solver.Solve(model)


def _no_split_hint(chosen, bits, waste):
    """cover._split_hint as if it did not exist (until 3bade85): no hint beyond the fewest parts' cover."""
    return None


BEFORE = {"defaults": ("defaults", "_solve", _default_params_solve),  # --against: (column, cover's name, stand-in)
          "hint": ("no split hint", "_split_hint", _no_split_hint)}


def _against_before(specs, samples, against: str) -> None:
    from slicerplug.decompose import cover
    from slicerplug.decompose.cover import solve_covers

    label, name, before = BEFORE[against]
    print(f"| shape | problems | largest (candidates × blocks) | {label} s | current s | ratio | same covers | same wastes | lower |")
    print("|---|---|---|---|---|---|---|---|---|")
    tot = np.zeros(6)
    for spec in specs:
        probs = _capture(_shape(spec), samples)
        secs = [0.0, 0.0]
        same = wastes = lower = 0
        for members, waste, kw in probs:
            got = []
            for k, fn in enumerate((before, getattr(cover, name))):
                real = getattr(cover, name)
                setattr(cover, name, fn)
                try:
                    t = time.perf_counter()
                    res = solve_covers(members, waste, **kw)
                    secs[k] += time.perf_counter() - t
                finally:
                    setattr(cover, name, real)
                got.append([(c.part_count, c.waste, c.chosen.tolist()) for c in res])
            old, new = got
            same += old == new
            w_old, w_new = dict(c[:2] for c in old), dict(c[:2] for c in new)
            wastes += w_old == w_new
            lower += w_old.keys() == w_new.keys() and all(w_new[l] <= w_old[l] for l in w_new) and w_old != w_new
        big = max(probs, key=lambda p: p[0].size, default=None)
        shape_txt = "–" if big is None else f"{big[0].shape[0]} × {big[0].shape[1]}"
        print(f"| {spec} | {len(probs)} | {shape_txt} | {secs[0]:.1f} | {secs[1]:.1f} | {secs[0] / max(secs[1], 1e-9):.1f} | "
              f"{same}/{len(probs)} | {wastes}/{len(probs)} | {lower} |", flush=True)
        tot += [len(probs), secs[0], secs[1], same, wastes, lower]
    n = int(tot[0])
    print(f"| all | {n} | | {tot[1]:.1f} | {tot[2]:.1f} | {tot[1] / max(tot[2], 1e-9):.1f} | {int(tot[3])}/{n} | "
          f"{int(tot[4])}/{n} | {int(tot[5])} |")


def _shape(spec: str):
    from slicerplug.input.shape import load_shape, shape_from_mesh

    if spec.startswith("paperlike:"):
        from slicerplug.testing import paperlike

        name = spec.split(":", 1)[1]
        return shape_from_mesh(getattr(paperlike, name)(), name=name)
    if spec.startswith("meshes/"):
        sys.path.insert(0, str(HERE))
        from planar_cut_baseline import scaled

        return shape_from_mesh(scaled(DATA / spec), name=spec)
    return load_shape(HERE.parent / spec if not Path(spec).is_absolute() else spec)


def _capture(shape, samples):
    from slicerplug.app import slope_params
    from slicerplug.decompose import bsp, pipeline
    from slicerplug.decompose.pipeline import Params, decompose

    captured = []
    real = pipeline.solve_covers

    def spy(members, waste, **kw):
        captured.append((np.array(members, dtype=bool), np.array(waste, dtype=np.int64), kw))
        return real(members, waste, **kw)

    pipeline.solve_covers = bsp.solve_covers = spy  # the paper's covers and the BSP covers
    try:
        decompose(shape, slope_params(Params(samples=samples), shape.dimension))
    finally:
        pipeline.solve_covers = bsp.solve_covers = real
    return captured


def main() -> None:
    from slicerplug.decompose.cover import CoverMode, solve_covers

    ap = argparse.ArgumentParser()
    ap.add_argument("--shapes", default=",".join(SHAPES))
    ap.add_argument("--samples", type=int, default=None)
    ap.add_argument("--against", choices=("direct", *BEFORE), default="direct",
                    help="compare with the direct formulation (default), CP-SAT's default parameters, or no "
                         "split hint")
    args = ap.parse_args()
    if args.against in BEFORE:
        _against_before(args.shapes.split(","), args.samples, args.against)
        return
    print("| shape | problems | largest (candidates × blocks) | direct s | current s | ratio | same wastes |")
    print("|---|---|---|---|---|---|---|")
    tot = [0.0, 0.0, 0, 0]
    for spec in args.shapes.split(","):
        probs = _capture(_shape(spec), args.samples)
        t_ref = t_cur = 0.0
        same = 0
        for members, waste, kw in probs:
            kw = dict(kw)
            kw.setdefault("mode", CoverMode.EXACT)
            kw["mode"] = CoverMode.parse(kw["mode"], what="mode")
            t = time.perf_counter()
            ref = _reference(members, waste, max_parts=kw["max_parts"], mode=kw["mode"],
                             time_limit_s=kw.get("time_limit_s", 10.0), seed=kw.get("seed", 0),
                             first_only=kw.get("first_only", False)) if members.any(axis=0).all() else {}
            t_ref += time.perf_counter() - t
            t = time.perf_counter()
            cur = {c.part_count: c.waste for c in solve_covers(members, waste, **kw)}
            t_cur += time.perf_counter() - t
            stopped = min(cur.values(), default=1) == 0
            ok = all(ref.get(l) == w for l, w in cur.items()) and all(
                l in cur or (stopped and l > max(cur)) for l in ref)
            same += ok
        big = max(probs, key=lambda p: p[0].size, default=None)
        shape_txt = "–" if big is None else f"{big[0].shape[0]} × {big[0].shape[1]}"
        print(f"| {spec} | {len(probs)} | {shape_txt} | {t_ref:.1f} | {t_cur:.1f} | "
              f"{t_ref / max(t_cur, 1e-9):.1f} | {same}/{len(probs)} |", flush=True)
        tot = [tot[0] + t_ref, tot[1] + t_cur, tot[2] + same, tot[3] + len(probs)]
    print(f"| all | {tot[3]} | | {tot[0]:.1f} | {tot[1]:.1f} | {tot[0] / max(tot[1], 1e-9):.1f} | {tot[2]}/{tot[3]} |")


if __name__ == "__main__":
    main()
