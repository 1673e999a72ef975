"""`slicerplug export` (re-export a stored alternative) and ranking alternatives by the cost model."""
from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh
from manifold3d import Manifold

from slicerplug.cli import main
from slicerplug.testing.containment import points_inside
from slicerplug.parts.cutting import to_trimesh
from slicerplug.parts.export import export_all


def _mushroom_run(folder):
    """A decomposition folder as `slicerplug decompose` writes it: best = 1 part, alternative 0 =
    stem + cap (cut at z = 20), alternative 1 = stem / cap split at z = 10 (3 parts)."""
    stem = Manifold.cylinder(20, 6, 6, 48)
    cap = Manifold.sphere(15, 64).trim_by_plane((0, 0, 1), 0).translate((0, 0, 20))
    mesh = to_trimesh(stem + cap)
    mesh_path = folder / "mushroom.stl"
    mesh.export(mesh_path)
    pitch = 1.0
    lo, hi = mesh.bounds
    axes = [np.arange(a + pitch / 2, b, pitch) for a, b in zip(lo, hi)]
    origin = np.array([a[0] for a in axes])
    g = np.stack(np.meshgrid(*axes, indexing="ij"), -1)
    inside = points_inside(mesh.vertices, mesh.faces, g.reshape(-1, 3)).reshape(g.shape[:3])
    z = g[..., 2]
    whole = np.where(inside, 0, -1).astype(np.int16)
    two = np.where(inside, (z > 20).astype(np.int16), -1).astype(np.int16)
    three = np.where(inside, np.where(z > 20, 2, (z > 10).astype(np.int16)), -1).astype(np.int16)
    np.savez_compressed(folder / "labels.npz", labels=whole, labels_alt_0=two, labels_alt_1=three, origin=origin,
                        pitch=np.float64(pitch))
    part = lambda i, up: {"id": i + 1, "up": up, "pyramidality": 1.0, "size": 1.0}  # noqa: E731
    doc = {"schema": "slicerplug.decomposition/1", "input": str(mesh_path), "dimension": 3, "part_count": 1,
           "parts": [part(0, [0, 0, 1])], "estimated_saving": 0.0, "pd_score": 0.0,
           "alternatives": [
               {"part_count": 2, "estimated_saving": 0.9, "pd_score": 0.45, "parts": [part(0, [0, 0, -1]), part(1, [0, 0, 1])]},
               {"part_count": 3, "estimated_saving": 0.9, "pd_score": 0.3,
                "parts": [part(0, [0, 0, 1]), part(1, [0, 0, -1]), part(2, [0, 0, 1])]},
           ]}
    (folder / "summary.json").write_text(json.dumps(doc))
    return mesh, doc


def test_export_command_writes_the_alternative(tmp_path, capsys):
    mesh, _ = _mushroom_run(tmp_path)
    rc = main(["export", str(tmp_path / "summary.json"), "--alternative", "1", "--connectors", "none", "-q"])
    assert rc == 0
    out = tmp_path / "alternative_1"
    doc = json.loads((out / "summary.json").read_text())
    assert doc["part_count"] == 3 and len(doc["parts"]) == 3
    total = 0.0
    for p in doc["parts"]:
        m = trimesh.load(out / p["file"])
        assert m.is_watertight and m.bounds[0][2] == pytest.approx(0.0, abs=1e-9)
        total += m.volume
        assert np.asarray(p["to_print_frame"]).shape == (4, 4)
    assert total == pytest.approx(mesh.volume, rel=1e-6)
    assert (out / "plate.3mf").exists()
    with np.load(out / "labels.npz") as z:
        assert int(z["labels"].max()) == 2


def test_export_command_errors_are_one_line(tmp_path, capsys):
    _mushroom_run(tmp_path)
    rc = main(["export", str(tmp_path / "summary.json"), "--alternative", "7"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "summary.json" in err[0] and "--alternative 7" in err[0]
    (tmp_path / "bad.json").write_text("{not json")
    assert main(["export", str(tmp_path / "bad.json")]) == 2
    assert "bad.json" in capsys.readouterr().err
    (tmp_path / "labels.npz").unlink()
    assert main(["export", str(tmp_path / "summary.json"), "--alternative", "0"]) == 2
    assert "labels.npz" in capsys.readouterr().err
    assert not (tmp_path / "alternative_0").exists()


def test_rank_alternatives_prefers_the_support_free_cut():
    from costmodel.profiles import load_profile

    from slicerplug.result.ranking import rank_alternatives, sort_ranked

    stem = Manifold.cylinder(20, 6, 6, 48)
    cap = Manifold.sphere(15, 64).trim_by_plane((0, 0, 1), 0).translate((0, 0, 20))
    mesh = to_trimesh(stem + cap)
    pitch = 1.0
    lo, hi = mesh.bounds
    axes = [np.arange(a + pitch / 2, b, pitch) for a, b in zip(lo, hi)]
    origin = np.array([a[0] for a in axes])
    g = np.stack(np.meshgrid(*axes, indexing="ij"), -1)
    inside = points_inside(mesh.vertices, mesh.faces, g.reshape(-1, 3)).reshape(g.shape[:3])
    two = np.where(inside, (g[..., 2] > 20).astype(np.int16), -1).astype(np.int16)
    one = np.where(inside, 0, -1).astype(np.int16)
    parts2 = export_all(mesh, two, origin, pitch, [[0, 0, -1], [0, 0, 1]], None, connectors="none").parts
    parts1 = export_all(mesh, one, origin, pitch, [[0, 0, 1]], None, connectors="none").parts
    prof = load_profile(None, overrides=["layer_height_mm=0.4", "first_layer_height_mm=0.4"])
    alts = [{"parts": [p.mesh for p in parts1], "pd_score": 0.9}, {"parts": [p.mesh for p in parts2], "pd_score": 0.1}]
    ranked = rank_alternatives(alts, mesh, prof, rank="saving_per_part")
    assert [r.index for r in ranked] == [1, 0]
    best = ranked[0]
    # both halves stand on the flat cut: no support at all, so the real saving is 1
    assert best.comparison.parts_support_volume_mm3 == 0.0 and best.saving == pytest.approx(1.0)
    assert best.saving_per_part == pytest.approx(0.5)
    # the upright mushroom needs support under the cap, more than the whole in its best orientation or not
    assert ranked[1].comparison.parts_support_volume_mm3 > 0
    # pd_score order is the paper's, whatever the cost
    assert [r.index for r in sort_ranked(ranked, "pd_score")] == [0, 1]
    assert [r.index for r in sort_ranked(ranked, "filament")] == [1, 0]
    with pytest.raises(ValueError, match="valid choices"):
        rank_alternatives(alts, mesh, prof, rank="cheapest")
