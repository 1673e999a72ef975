"""One way through: every surface decomposes a model through :func:`slicerplug.app.decompose_model`.

One mesh (a capsule lying along x: printed whole it needs support under its whole length) goes through
the five doors — ``decompose``, ``batch``, ``report MODEL``, ``postprocess --decompose`` and
``verify MODEL`` — with the same pipeline options; every door must answer the same parts, source and
saving. Before the application core, ``batch`` answered 1 part (unranked) where ``decompose`` answered 2.
"""
from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import trimesh
from gcode_samples import prusa_style as _gcode

from slicerplug.cli import attach_negative_vectors, main

OPTS = ["--samples", "2000", "--max-parts", "3", "--time-limit", "2", "--connectors", "none"]


def _key(doc: dict) -> tuple:
    parts = sorted((tuple(np.round(p["up"], 3)), round(p["size"], 1)) for p in doc["parts"])
    return doc["part_count"], doc.get("source"), round(doc["estimated_saving"], 4), tuple(parts)


@pytest.fixture(scope="module")
def doors(tmp_path_factory):
    root = tmp_path_factory.mktemp("doors")
    catalog = root / "catalog"
    catalog.mkdir()
    model = catalog / "capsule.stl"
    capsule = trimesh.creation.capsule(height=36.0, radius=7.0, count=[24, 24])
    capsule.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
    capsule.export(model)
    found = {}
    assert main(["decompose", str(model), "-o", str(root / "decompose"), "--quiet", *OPTS]) == 0
    found["decompose"] = root / "decompose" / "summary.json"
    assert main(["batch", str(catalog), "-o", str(root / "batch"), "--workers", "1", "--quiet", "--no-picture",
                 *OPTS]) == 0
    found["batch"] = root / "batch" / "capsule" / "summary.json"
    assert main(["report", str(model), "-o", str(root / "report.html"), "--out", str(root / "report"),
                 "--no-thumbnails", "--decompositions", "1", "--quiet", *OPTS]) == 0
    found["report"] = root / "report" / "summary.json"
    gcode = root / "capsule.gcode"
    gcode.write_text(_gcode(2.0, 3.0))
    assert main(["postprocess", "--model", str(model), "--decompose", "--quiet", *OPTS, str(gcode)]) == 0
    found["postprocess"] = root / "capsule.slicerplug-parts" / "summary.json"
    if shutil.which("prusa-slicer"):
        assert main(["verify", str(model), "-o", str(root / "verify"), "--slicer", "prusaslicer", "--json",
                     *OPTS]) in (0, 1)
        found["verify"] = root / "verify" / "summary.json"
    return {door: json.loads(path.read_text()) for door, path in found.items()}


def test_every_door_gives_the_same_answer(doors):
    reference = _key(doors["decompose"])
    assert reference[0] >= 2 and reference[2] > 0.5  # a real decomposition, ranked by the cost model
    assert "ranking" in doors["decompose"]
    for door, doc in doors.items():
        assert _key(doc) == reference, door


def test_the_best_is_exported_once_and_only_it(doors, tmp_path_factory):
    """Ranking orders the alternatives in memory; the folder holds the best's files and nothing stale."""
    doc = doors["decompose"]
    folder = Path(doc["input"]).parent.parent / "decompose"
    files = sorted(p.name for p in folder.glob("part_*.stl"))
    assert files == sorted(p["file"] for p in doc["parts"] if p.get("file"))
    assert all("file" not in p for a in doc["alternatives"] for p in a["parts"])
    assert {"cost", "saving_per_part"} <= set(doc) and all("cost" in a for a in doc["alternatives"])


def test_verify_door_ran_with_a_real_slicer(doors):
    if "verify" not in doors:
        pytest.skip("PrusaSlicer is not installed (prusa-slicer not on PATH)")
    assert doors["verify"]["part_count"] == doors["decompose"]["part_count"]


@pytest.mark.parametrize("argv, expected", [
    (["estimate", "m.stl", "--up", "-1,0,0"], ["estimate", "m.stl", "--up=-1,0,0"]),
    (["estimate", "m.stl", "--up", "-0.5,-.5,1e-3", "--json"], ["estimate", "m.stl", "--up=-0.5,-.5,1e-3", "--json"]),
    (["estimate", "m.stl", "--up", "0,-1,0"], ["estimate", "m.stl", "--up", "0,-1,0"]),
    (["decompose", "m.stl", "--seed", "-1"], ["decompose", "m.stl", "--seed", "-1"]),
])
def test_vectors_with_a_leading_minus(argv, expected):
    assert attach_negative_vectors(argv) == expected


def test_estimate_takes_a_negative_up_vector(tmp_path, capsys):
    box = tmp_path / "box.stl"
    trimesh.creation.box(extents=(20, 10, 5)).export(box)
    assert main(["estimate", str(box), "--up", "-1,0,0", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["up"] == pytest.approx([-1.0, 0.0, 0.0])


def test_ranking_in_processes_matches_in_process(tmp_path, monkeypatch):
    """``--jobs``: alternatives cut and costed in worker processes give the in-process ranking exactly
    (one decomposition, ranked twice)."""
    from slicerplug.app import slope_params, write_result
    from slicerplug.decompose.pipeline import Params, decompose
    from slicerplug.input.shape import load_shape
    from slicerplug.result import ranking

    model = tmp_path / "capsule.stl"
    capsule = trimesh.creation.capsule(height=36.0, radius=7.0, count=[16, 16])
    capsule.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
    capsule.export(model)
    params = slope_params(Params(samples=2000, max_parts=3, time_limit_s=2), 3)
    decomp = decompose(load_shape(model), params)
    kw = dict(params=params, connectors="none", picture=False, rank="fewest_parts")
    one = write_result(decomp, tmp_path / "one", jobs=1, **kw)
    calls = []
    real = ranking._worth_processes
    monkeypatch.setattr(ranking, "PROCESS_MIN_VOXELS", 0.0)
    monkeypatch.setattr(ranking, "_worth_processes", lambda *a: calls.append(real(*a)) or calls[-1])
    two = write_result(decomp, tmp_path / "two", jobs=2, **kw)
    assert calls == [True]  # the worker processes did run
    assert len(one.alternatives) >= 2
    assert [a.cost for a in one.alternatives] == [a.cost for a in two.alternatives]
    assert one.ranking == two.ranking
    # workers started before the engine (the whole costed beside it): the same ranking again
    from costmodel.profiles import load_profile

    with ranking.RankingWorkers(decomp.shape.mesh, load_profile(None), jobs=2) as workers:
        early = write_result(decomp, tmp_path / "early", workers=workers, **kw)
        assert workers.whole() is not None  # the whole came from its worker
    assert [a.cost for a in one.alternatives] == [a.cost for a in early.alternatives]
    assert one.ranking == early.ranking


def test_a_2d_run_imports_no_plotting_or_mesh_library(tmp_path):
    """A 2D decompose is about a second's work: it draws its picture with Pillow and never imports
    matplotlib (0.6 s to import, 0.5 s per figure) or trimesh (3D input only)."""
    import subprocess
    import sys

    poly = tmp_path / "ell.wkt"
    poly.write_text("POLYGON ((0 0, 30 0, 30 8, 8 8, 8 30, 0 30, 0 0))")
    code = ("import sys; from slicerplug.cli import main; "
            f"rc = main(['decompose', {str(poly)!r}, '-o', {str(tmp_path / 'out')!r}, '--quiet']); "
            "print(rc, sorted(m for m in ('matplotlib', 'trimesh') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["0", "[]"]
    assert (tmp_path / "out" / "decomposition.png").stat().st_size > 1000


def test_the_command_line_is_built_without_the_engine():
    """``slicerplug --help`` / ``--version`` build every sub-command's parser, defaults included, without
    importing the decomposition engine or its solvers (1.8 s before, 0.45 s without)."""
    import subprocess
    import sys

    heavy = ("slicerplug.decompose.pipeline", "ortools", "sklearn", "scipy.sparse.linalg", "trimesh")
    code = ("import sys; from slicerplug.cli import build_parser; build_parser(); "
            f"print(sorted(m for m in {heavy!r} if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["[]"]


def test_ranking_workers_start_only_where_they_pay(monkeypatch):
    """The early workers start for two or more jobs on a whole big enough to repay a process start."""
    from costmodel.profiles import load_profile
    from slicerplug.result import ranking

    box = trimesh.creation.box(extents=(10.0, 10.0, 10.0))
    assert ranking.RankingWorkers.start(box, None, jobs=1) is None
    assert ranking.RankingWorkers.start(box, None, jobs=2) is None  # 10 mm: in-process is faster
    monkeypatch.setattr(ranking, "EARLY_MIN_VOXELS", 0.0)
    workers = ranking.RankingWorkers.start(box, None, jobs=2)
    with workers:
        here = ranking._whole_cost(box.vertices, box.faces, load_profile(None))
        assert workers.whole().to_dict(layers=False) == here.to_dict(layers=False)
