"""``slicerplug report``: a self-contained HTML page whose numbers are the cost model's.

Fixture: a spool (two discs on an axle, made with trimesh + manifold3d) needs support in every
orientation; ``--samples 2000`` decomposes it in a few seconds.
"""
from __future__ import annotations

import base64
import io
import json
import re
import shutil
import subprocess
import tempfile
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest
import trimesh
from gcode_samples import prusa_style as _gcode

PROFILES = ["prusa-mk4-pla", "ender3-pla"]


def _spool() -> trimesh.Trimesh:
    parts = []
    for r, h, z in ((14.0, 5.0, 2.5), (5.0, 16.0, 13.0), (14.0, 5.0, 23.5)):
        c = trimesh.creation.cylinder(radius=r, height=h, sections=32)
        c.apply_translation([0, 0, z])
        parts.append(c)
    return trimesh.boolean.union(parts, engine="manifold")


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    from slicerplug.app import Options, decompose_model
    from slicerplug.decompose.pipeline import Params

    root = tmp_path_factory.mktemp("report")
    model = root / "spool.stl"
    _spool().export(model)
    out = root / "out"
    decompose_model(model, out, Options(params=Params(samples=2000), connectors="none"))
    (root / "whole.gcode").write_text(_gcode(2.0, 3.0))
    (root / "p1.gcode").write_text(_gcode(0.0, 3.0))
    (root / "p2.gcode").write_text(_gcode(0.5, 1.0, layers=2))
    return root


@pytest.fixture(scope="module")
def report(result):
    from slicerplug.report import write_report

    page = result / "report.html"
    rep = write_report(result / "out" / "summary.json", page, profiles=PROFILES, decompositions=2,
                       gcode=result / "whole.gcode", gcode_parts=[result / "p1.gcode", result / "p2.gcode"])
    return rep, page.read_text(encoding="utf-8"), page


class _Collect(HTMLParser):
    def __init__(self):
        super().__init__()
        self.cells, self.urls, self.imgs, self.json = [], [], [], None
        self._in_json = False

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        for k in ("src", "href", "data", "poster", "action"):
            if a.get(k) is not None:
                self.urls.append(a[k])
        if tag == "img":
            self.imgs.append(a.get("src", ""))
        if "data-key" in a:
            self.cells.append((a["data-key"], a.get("data-value")))
        if tag == "script" and a.get("type") == "application/json" and a.get("id") == "slicerplug-report":
            self._in_json = True

    def handle_data(self, data):
        if self._in_json:
            self.json = (self.json or "") + data

    def handle_endtag(self, tag):
        if tag == "script":
            self._in_json = False


def _parse(text):
    p = _Collect()
    p.feed(text)
    return p


def _lookup(data, dotted: str):
    """``decompositions.0.costs.ender3-pla.totals.cost`` -> the value (profile names may hold dots)."""
    node = data
    parts = dotted.split(".")
    i = 0
    while i < len(parts):
        for j in range(len(parts), i, -1):  # longest key first
            key = ".".join(parts[i:j])
            if isinstance(node, dict) and key in node:
                node, i = node[key], j
                break
            if isinstance(node, list) and key.isdigit() and int(key) < len(node):
                node, i = node[int(key)], j
                break
        else:
            raise KeyError(dotted)
    return node


def test_page_is_self_contained(report):
    _, text, _ = report
    assert not re.search(r"https?://", text), "the page must not reference the network"
    p = _parse(text)
    assert p.urls, "expected images"
    assert all(u.startswith("data:") for u in p.urls), [u[:40] for u in p.urls if not u.startswith("data:")]
    assert "<script src" not in text and "<link rel=\"stylesheet\"" not in text


def test_images_are_pngs_one_per_decomposition_and_part(report):
    from PIL import Image

    rep, text, _ = report
    p = _parse(text)
    expected = sum(1 + len(d["parts"]) - len(d["missing_parts"]) for d in rep.data["decompositions"])
    assert len(p.imgs) == expected
    for src in p.imgs:
        head, b64 = src.split(",", 1)
        assert head == "data:image/png;base64"
        im = Image.open(io.BytesIO(base64.b64decode(b64)))
        assert im.format == "PNG" and min(im.size) >= 100


def test_embedded_json_matches_cost_model(report, result):
    import costmodel

    rep, text, _ = report
    data = json.loads(_parse(text).json)
    assert data == json.loads(json.dumps(rep.data))
    assert data["profiles"] == PROFILES
    mesh = trimesh.load(result / "spool.stl", force="mesh")
    summary = json.loads((result / "out" / "summary.json").read_text())
    best = next(d for d in data["decompositions"] if d["source"] == "best")
    assert best["part_count"] == summary["part_count"]
    for prof in PROFILES:
        w = costmodel.estimate(mesh, prof)
        assert data["whole"][prof]["support_volume_mm3"] == pytest.approx(w.support_volume_mm3, rel=1e-9)
        assert data["whole"][prof]["time_s"] == pytest.approx(w.time_s, rel=1e-9)
        assert w.support_volume_mm3 > 50  # a spool needs support whichever way it lies
        parts = [costmodel.estimate(trimesh.load(result / "out" / p["file"], force="mesh"), prof, up=(0, 0, 1))
                 for p in summary["parts"]]
        c = best["costs"][prof]
        sup = sum(x.support_volume_mm3 for x in parts)
        assert c["totals"]["support_volume_mm3"] == pytest.approx(sup, rel=1e-9, abs=1e-9)
        assert c["totals"]["cost"] == pytest.approx(sum(x.cost for x in parts), rel=1e-9)
        assert c["saving"]["support_volume_mm3"] == pytest.approx(1 - sup / w.support_volume_mm3, rel=1e-9)
        assert len(c["layer_support_volume_mm3"]) == max(x.layers for x in parts)
        assert sum(c["layer_support_volume_mm3"]) == pytest.approx(sup, rel=1e-3, abs=1e-2)
    # ranked by support saving of the first profile
    savings = [d["costs"][PROFILES[0]]["saving"]["support_volume_mm3"] for d in data["decompositions"]]
    assert savings == sorted(savings, reverse=True)
    assert [d["rank"] for d in data["decompositions"]] == list(range(1, len(savings) + 1))


def test_table_cells_show_the_json_numbers(report):
    rep, text, _ = report
    p = _parse(text)
    valued = [(k, v) for k, v in p.cells if v is not None]
    assert len(valued) > 40
    keys = {k for k, _ in valued}
    for prof in PROFILES:
        assert f"whole.{prof}.support_volume_mm3" in keys
        assert f"decompositions.0.costs.{prof}.saving.support_volume_mm3" in keys
    for key, value in valued:
        assert float(value) == pytest.approx(_lookup(rep.data, key), rel=1e-12), key
    # the shown text of the headline saving is the JSON value, rounded
    s = rep.data["decompositions"][0]["costs"][PROFILES[0]]["saving"]["support_volume_mm3"]
    assert f"{s:.0%}" in text


def test_gcode_figures_are_measured(report, result):
    import costmodel

    rep, text, _ = report
    g = rep.data["gcode"]
    whole = costmodel.evaluate_gcode(result / "whole.gcode")
    parts = [costmodel.evaluate_gcode(result / n) for n in ("p1.gcode", "p2.gcode")]
    assert g["whole"]["support_filament_mm"] == pytest.approx(whole.support_filament_mm) == pytest.approx(6.0)
    assert g["parts_total"]["filament_mm"] == pytest.approx(sum(p.filament_mm for p in parts)) == pytest.approx(12.0)
    assert g["parts_total"]["support_filament_mm"] == pytest.approx(1.0)
    assert g["saving"]["support_filament_mm"] == pytest.approx(1 - 1.0 / 6.0)
    assert "Measured from G-code" in text and 'data-key="gcode.saving.support_filament_mm"' in text


def test_verify_json_is_shown_when_present(result, tmp_path):
    from slicerplug.report import collect, render_html

    out = tmp_path / "out"
    shutil.copytree(result / "out", out)
    (out / "verify.json").write_text(json.dumps({
        "slicer": {"name": "prusa-slicer"}, "whole": {"status": "ok", "support_volume_mm3": 1234.5},
        "parts": [{"file": "part_01.stl", "status": "failed"}, "junk"], "measured_saving": 0.8125,
        "extra": {"odd": 0.5}}))
    rep = collect(out, profiles=[PROFILES[0]], decompositions=1, thumbnails=False, model=result / "spool.stl")
    assert rep.data["verify"]["whole"]["support_volume_mm3"] == 1234.5
    page = render_html(rep)
    assert "Real-slicer verification" in page and "1,234" in page and "81%" in page and "prusa-slicer" in page
    assert "extra.odd" in page
    from slicerplug.report.build import read_verify

    for junk in ("{not json", "[1, 2]", ""):  # unreadable or not an object: ignored, no crash
        (out / "verify.json").write_text(junk)
        assert read_verify(out) is None


def test_cli_writes_report_and_errors_cleanly(result, tmp_path, capsys):
    from slicerplug.cli import main

    page = tmp_path / "r.html"
    rc = main(["report", str(result / "out" / "summary.json"), "-o", str(page), "--decompositions", "1",
               "--no-thumbnails", "--quiet"])
    assert rc == 0 and page.read_text().startswith("<!DOCTYPE html>")
    assert main(["report", str(tmp_path / "missing" / "summary.json"), "-o", str(tmp_path / "x.html"),
                 "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "slicerplug: error:" in err and "summary.json" in err
    assert not (tmp_path / "x.html").exists()
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"schema": "slicerplug.decomposition/1", "parts": [], "dimension": 2}))
    assert main(["report", str(bad), "-o", str(tmp_path / "y.html"), "--quiet"]) == 2
    assert "not 3D" in capsys.readouterr().err


CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


def _chromium(url: str, shot: Path, height: int = 2400) -> str:
    profile = tempfile.mkdtemp(prefix="chromium-")
    try:
        proc = subprocess.run([CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu",
                               "--disable-background-networking", "--disable-component-update", "--disable-sync",
                               "--no-first-run", f"--user-data-dir={profile}", "--enable-logging=stderr", "--v=0",
                               f"--screenshot={shot}", f"--window-size=1200,{height}", url],
                              capture_output=True, text=True, timeout=120)
    finally:
        shutil.rmtree(profile, ignore_errors=True)
    return proc.stderr


@pytest.mark.skipif(CHROMIUM is None, reason="chromium not installed")
def test_opens_in_headless_chromium_without_console_errors(report, tmp_path):
    _, _, page = report
    # control: the same check does see a console error
    bad = tmp_path / "bad.html"
    bad.write_text("<!DOCTYPE html><html><body><script>undefinedFunction()</script></body></html>")
    assert "CONSOLE" in _chromium(bad.as_uri(), tmp_path / "bad.png", 300)
    shot = tmp_path / "shot.png"
    log = _chromium(page.as_uri(), shot)
    console = [line for line in log.splitlines() if "CONSOLE" in line or "Failed to load" in line]
    assert console == []
    from PIL import Image

    im = np.asarray(Image.open(shot).convert("RGB"))
    assert im.shape[:2] == (2400, 1200)
    assert (im.reshape(-1, 3).std(axis=0) > 10).all(), "the screenshot is blank"
