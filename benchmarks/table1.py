"""The paper's Table 1 beside ours (issue 13 item 6): cells, blocks, candidates, seconds per stage, and the
estimated (eq. 5) and real savings of the paper's best cover, per model.

Table 1 lists Inuksuk, Duck, Lamp, Helix, Hands, Genus-3 and Desk. We have the duck (``duck.ply`` of
``../shared/data/meshes``); the others are stand-ins built by :mod:`slicerplug.testing.paperlike` (a figure
with arms for the Inuksuk / hands, a table with legs for the desk, a lamp, a helix, a genus-3 solid:
the same kind of shape, not the paper's mesh). Fertility, bunny and armadillo (data meshes the paper's
later work uses) are run too, without a paper row. Data meshes are scaled to 80 mm.

Each model goes through :func:`slicerplug.app.decompose_model` at the defaults (ranking and export
included); the row reports ``counts`` (the paper's #c, #b, #p at the k of the best cover), ``timing_s``
per stage, and of the best paper cover (``source`` ``cover``, the highest eq. 6 score) its part count, its
eq. 5 saving and the cost model's real support saving; then what the product answered.

    nice python benchmarks/table1.py [--models duck.ply,lamp] [--out /tmp/table1.json]
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

DATA = HERE.parents[1] / "shared" / "data" / "meshes"
# model -> (paper row name, #c, #b, #p, minutes, est. saving, real saving)
PAPER = {
    "figure_with_arms": ("Inuksuk", 57, 6, 243, 10, 0.97, 0.99),
    "duck.ply": ("Duck", 338, 11, 860, 15, 0.95, 0.92),
    "lamp": ("Lamp", 326, 9, 524, 10, 0.98, 0.96),
    "helix": ("Helix", 1072, 13, 552, 16, 0.81, 0.86),
    "genus3": ("Genus-3", 56, 5, 60, 10, 0.72, 0.95),
    "table_with_legs": ("Desk", 64, 7, 141, 8, 0.88, 0.97),
}
MODELS = ("figure_with_arms", "duck.ply", "lamp", "helix", "genus3", "table_with_legs",
          "fertility.off", "stanford-bunny.obj", "armadillo.obj")


def _mesh(name: str):
    import trimesh

    from slicerplug.testing import paperlike

    if hasattr(paperlike, name):
        return getattr(paperlike, name)()
    mesh = trimesh.load(DATA / name, force="mesh")
    mesh.apply_scale(80.0 / max(mesh.extents))
    return mesh


def _row(name: str) -> dict:
    from slicerplug.app import Options, decompose_model
    from slicerplug.input.shape import shape_from_mesh

    shape = shape_from_mesh(_mesh(name), name=name)
    with tempfile.TemporaryDirectory() as tmp:
        t = time.perf_counter()
        doc = decompose_model(shape, tmp, Options(picture=False)).to_summary()
        wall = time.perf_counter() - t
    covers = [a for a in doc["alternatives"] if a.get("source") == "cover"]
    best = max(covers, key=lambda a: a.get("pd_score") or 0.0, default=None)
    return {"counts": doc["counts"], "timing_s": doc["timing_s"], "wall_s": round(wall, 1),
            "cover": None if best is None else {"parts": best["part_count"], "est": best.get("deficit_saving"),
                                                 "real": best.get("estimated_saving")},
            "answer": {"parts": doc["part_count"], "source": doc.get("source"), "real": doc.get("estimated_saving")}}


def _pct(x) -> str:
    return "–" if x is None else f"{100 * x:.0f} %"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--models", default=",".join(MODELS))
    ap.add_argument("--out", default="/tmp/table1.json")
    args = ap.parse_args()
    rows = {}
    for name in args.models.split(","):
        rows[name] = _row(name)
        Path(args.out).write_text(json.dumps(rows, indent=1))
        print(name, json.dumps(rows[name]), flush=True)
    print("| model (paper row) | #c | #b | #p | cells s | candidates+covers s | engine s | end to end s "
          "| best paper cover: parts, est. (real) | the answer: parts, source, real | paper: #c #b #p, time, est. (real) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for name, r in rows.items():
        c, t, cv, a = r["counts"], r["timing_s"], r["cover"], r["answer"]
        p = PAPER.get(name)
        paper = "–" if p is None else f"{p[1]} {p[2]} {p[3]}, {p[4]} min, {_pct(p[5])} ({_pct(p[6])})"
        label = name if p is None else f"{name} ({p[0]}{'' if name.endswith('.ply') else ', stand-in'})"
        cover = "none" if cv is None else f"{cv['parts']}, {_pct(cv['est'])} ({_pct(cv['real'])})"
        print(f"| {label} | {c['cells']} | {c['blocks']} | {c['candidates']} | {t['cells']:.1f} | "
              f"{t['candidates_covers']:.1f} | {t['total']:.1f} | {t.get('end_to_end', r['wall_s']):.1f} | {cover} | "
              f"{a['parts']}, {a['source']}, {_pct(a['real'])} | {paper} |")


if __name__ == "__main__":
    main()
