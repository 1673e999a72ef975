"""Batch runs: local pool vs Dask LocalCluster, a worker killed mid-run, interrupt and resume, catalog."""
from __future__ import annotations

import os
import signal
import threading
import time
from pathlib import Path

import pytest

from slicerplug.app import Options
from slicerplug.batch import (COLUMNS, TIMING_COLUMNS, discover_inputs, model_names,
                              process_model, read_catalog, read_done, run_batch)
from slicerplug.cli import main
from slicerplug.decompose.pipeline import Params

OPTIONS = Options(params=Params(samples=1000, max_parts=3), picture=False)
I_WKT = "POLYGON ((0 0, 30 0, 30 5, 18 5, 18 25, 30 25, 30 30, 0 30, 0 25, 12 25, 12 5, 0 5, 0 0))"
L_WKT = "POLYGON ((0 0, 40 0, 40 10, 10 10, 10 40, 0 40, 0 0))"
U_WKT = "POLYGON ((0 0, 30 0, 30 20, 22 20, 22 8, 8 8, 8 20, 0 20, 0 0))"


def _t_mesh():
    import trimesh

    cap = trimesh.creation.box((30, 6, 4))
    cap.apply_translation((0, 0, 22))
    stem = trimesh.creation.box((6, 6, 20))
    stem.apply_translation((0, 0, 10))
    return trimesh.boolean.union([cap, stem], engine="manifold")


@pytest.fixture(scope="module")
def catalog_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("models")
    (d / "I.wkt").write_text(I_WKT)
    (d / "L.wkt").write_text(L_WKT)
    (d / "U.wkt").write_text(U_WKT)
    (d / "bad.wkt").write_text("this is not WKT")
    _t_mesh().export(d / "T.stl")
    (d / "README.txt").write_text("not a model: ignored by folder discovery")
    return d


@pytest.fixture(scope="module")
def local_run(catalog_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("local")
    report = run_batch(catalog_dir, out, options=OPTIONS, workers=2)
    return out, report


@pytest.fixture(scope="module")
def client():
    distributed = pytest.importorskip("distributed")
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                       dashboard_address=None)
    c = distributed.Client(cluster)
    yield c
    c.close()
    cluster.close()


def _comparable(out: Path) -> list[dict]:
    return [{k: v for k, v in r.items() if k not in TIMING_COLUMNS} for r in read_catalog(out / "catalog.csv")]


def test_discover_folder_and_list(tmp_path, catalog_dir):
    found = discover_inputs(catalog_dir)
    assert [p.name for p in found] == ["I.wkt", "L.wkt", "T.stl", "U.wkt", "bad.wkt"]
    lst = tmp_path / "list.txt"
    lst.write_text(f"# a comment\n{catalog_dir / 'I.wkt'}\n\n../{tmp_path.name}/a/x.stl\n{tmp_path}/b/x.stl\n")
    paths = discover_inputs(lst)
    assert paths == [catalog_dir / "I.wkt", tmp_path / "a" / "x.stl", tmp_path / "b" / "x.stl"]
    assert model_names(paths) == ["I", "x_stl", "x_stl_2"]
    assert model_names([Path("a/m.stl"), Path("m.obj"), Path("we ird#.wkt")]) == ["m_stl", "m_obj", "we_ird"]
    (tmp_path / "empty").mkdir()
    with pytest.raises(ValueError, match="no model files"):
        discover_inputs(tmp_path / "empty")


def test_failure_is_a_row_and_leaves_no_temp(tmp_path, catalog_dir):
    row = process_model(catalog_dir / "bad.wkt", tmp_path, "bad", options=OPTIONS)
    assert row["status"] == "failed" and "bad.wkt" in row["error"] and "\n" not in row["error"]
    assert read_done(tmp_path, "bad")["row"] == row
    assert "Traceback" in (tmp_path / "bad" / "error.txt").read_text()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad"]  # no .work / .tmp left behind


def test_local_run_catalog(local_run, catalog_dir):
    out, report = local_run
    rows = {r["model"]: r for r in read_catalog(out / "catalog.csv")}
    assert list(read_catalog(out / "catalog.csv")[0]) == list(COLUMNS)
    assert sorted(rows) == ["I", "L", "T", "U", "bad"]
    assert {m: r["status"] for m, r in rows.items()} == {"I": "ok", "L": "ok", "T": "ok", "U": "ok", "bad": "failed"}
    assert "bad.wkt" in rows["bad"]["error"]
    # The I needs two parts in 2D (no direction prints both flanges without overhang); an L needs one.
    assert int(rows["I"]["part_count"]) == 2 and int(rows["L"]["part_count"]) == 1
    assert rows["I"]["whole_filament_mm"] == ""  # 2D: no cost-model figures
    t = rows["T"]
    assert t["dimension"] == "3" and int(t["part_count"]) >= 1
    for c in ("whole_filament_mm", "parts_filament_mm", "whole_time_s", "parts_time_s"):
        assert float(t[c]) > 0
    # The T's material is ~1440 mm^3 (cap 720 + stem 720); filament of 1.75 mm: ~600 mm at full infill,
    # much less at the profile's infill but never more than that plus support.
    assert 50 < float(t["whole_filament_mm"]) < 600 + float(t["whole_support_filament_mm"])
    assert (out / "T" / "summary.json").exists() and (out / "T" / "cost.json").exists()
    assert (out / "T" / "part_01.stl").exists()
    assert report.counts() == {"ok": 4, "failed": 1, "skipped": 0} and report.first_result_s is not None
    page = (out / "index.html").read_text()
    assert "<table" in page and page.count("<tr>") == 1 + 5 and "http" not in page  # self-contained
    assert not [p for p in out.iterdir() if p.name.startswith(".")]


def test_dask_cluster_equals_local(local_run, catalog_dir, client, tmp_path):
    out_local, _ = local_run
    report = run_batch(catalog_dir, tmp_path, options=OPTIONS, client=client)
    assert report.computed and not report.reused
    assert _comparable(tmp_path) == _comparable(out_local)


def test_dask_worker_killed_mid_run_loses_nothing(local_run, catalog_dir, client, tmp_path):
    out_local, _ = local_run
    killed = {}

    def killer():
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and not killed:
            started = [p.name for p in tmp_path.glob(".T.*.work")]  # the 3D model, the slowest task
            if started:
                for addr, keys in client.processing().items():
                    if any("slicerplug-T-" in str(k) for k in keys):
                        pid = client.run(os.getpid, workers=[addr])[addr]
                        os.kill(pid, signal.SIGKILL)
                        killed.update(addr=addr, pid=pid)
                        return
            time.sleep(0.05)

    th = threading.Thread(target=killer, daemon=True)
    th.start()
    report = run_batch(catalog_dir, tmp_path, options=OPTIONS, client=client, retries=2)
    th.join(5)
    assert killed, "the worker running the 3D model was not caught mid-run"
    assert report.counts() == {"ok": 4, "failed": 1, "skipped": 0}
    assert _comparable(tmp_path) == _comparable(out_local)
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # the dead attempt's temp is gone


class _Interrupt:
    """A progress reporter that interrupts the run (like Ctrl-C) after ``after`` finished models."""

    def __init__(self, after: int):
        self.after = after

    def stage(self, name):
        pass

    def advance(self, done, total, what=""):
        if done >= self.after:
            raise KeyboardInterrupt

    def close(self):
        pass


def test_interrupt_then_resume_recomputes_nothing_finished(local_run, catalog_dir, tmp_path):
    out_local, _ = local_run
    with pytest.raises(KeyboardInterrupt):
        run_batch(catalog_dir, tmp_path, options=OPTIONS, workers=1, progress=_Interrupt(after=2))
    done = {p.parent.name: p.stat().st_mtime_ns for p in tmp_path.glob("*/result.json")}
    summaries = {m: (tmp_path / m / "summary.json").stat().st_mtime_ns for m in done if m != "bad"}
    assert 2 <= len(done) < 5
    partial = read_catalog(tmp_path / "catalog.csv")  # written even on interruption, finished models only
    assert len(partial) == 2
    report = run_batch(catalog_dir, tmp_path, options=OPTIONS, workers=2, resume=True)
    ok_before = {m for m in done if read_done(tmp_path, m)["row"]["status"] == "ok"}
    assert set(report.reused) == ok_before
    assert set(report.computed) == {"I", "L", "T", "U", "bad"} - ok_before
    for m, t in summaries.items():
        assert (tmp_path / m / "summary.json").stat().st_mtime_ns == t  # not recomputed
    assert _comparable(tmp_path) == _comparable(out_local)
    # other options: nothing is reused
    again = run_batch([catalog_dir / "L.wkt"], tmp_path, resume=True, workers=1,
                      options=Options(params=Params(samples=1200, max_parts=3), picture=False))
    assert again.computed == ["L"] and not again.reused


def test_cli_batch_list(tmp_path, catalog_dir, capsys):
    lst = tmp_path / "models.txt"
    lst.write_text(f"{catalog_dir / 'L.wkt'}\n{catalog_dir / 'README.txt'}\n{tmp_path / 'missing.stl'}\n")
    out = tmp_path / "out"
    code = main(["batch", str(lst), "-o", str(out), "--workers", "1", "--samples", "1000", "--max-parts", "2",
                 "--no-picture"])
    assert code == 0
    rows = {r["model"]: r for r in read_catalog(out / "catalog.csv")}
    assert rows["L"]["status"] == "ok"
    assert rows["README"]["status"] == "skipped" and "unsupported file type" in rows["README"]["error"]
    assert rows["missing"]["status"] == "failed" and "file not found" in rows["missing"]["error"]
    assert "3 model(s): 1 ok, 1 failed, 1 skipped" in capsys.readouterr().out
    assert main(["batch", str(tmp_path / "nowhere"), "-o", str(out)]) == 2
    assert "nowhere: not found" in capsys.readouterr().err


def test_catalog_files_from_rows(tmp_path):
    from slicerplug.batch import empty_row, write_catalog

    ok = empty_row("a", "/x/a.stl", status="ok")
    ok.update(dimension=3, part_count=2, whole_support_filament_mm=100.0, parts_support_filament_mm=25.0,
              estimated_saving=0.75, seconds=1.5)
    rows = [ok, empty_row("b", "/x/b.wkt", error="b.wkt: broken")]
    written = write_catalog(tmp_path, rows)
    back = read_catalog(tmp_path / "catalog.csv")
    assert [r["model"] for r in back] == ["a", "b"] and back[0]["parts_support_filament_mm"] == "25.0"
    assert back[1]["part_count"] == "" and back[1]["error"] == "b.wkt: broken"
    page = (tmp_path / "index.html").read_text()
    assert "saving 75.0%" in page and "b.wkt: broken" in page
    try:
        import pyarrow.parquet as pq
    except ImportError:
        assert not (tmp_path / "catalog.parquet").exists() and len(written) == 2
    else:
        table = pq.read_table(tmp_path / "catalog.parquet")
        assert table.column_names == list(COLUMNS) and table.column("part_count").to_pylist() == [2, None]
