"""The result folder's one reader and writer (summary.json + labels.npz) and the typed records."""
from __future__ import annotations

import json

import numpy as np
import pytest

from slicerplug.errors import InputError
from slicerplug.result.files import read_labels, read_result, read_summary, write_result
from slicerplug.result.model import SCHEMA, Alternative, Part, Result


def _result(k_alts: int = 2) -> Result:
    grid = np.full((4, 3, 2), -1, dtype=np.int16)
    grid[:2] = 0
    grid[2:] = 1
    alts = []
    for a in range(k_alts):
        parts = [Part(id=i + 1, up=[0.0, 0.0, 1.0 if i == 0 else -1.0], pyramidality=1.0, size=6.0 + a, waste=0.0)
                 for i in range(2)]
        alts.append(Alternative(part_count=2, deficit_saving=0.9 - 0.1 * a, pd_score=0.45 - 0.05 * a, k=3, pym_threshold=0.95,
                                status="OPTIMAL", source="cover" if a == 0 else "planar_cut", parts=parts,
                                labels=np.where(grid >= 0, (grid + a) % 2, -1).astype(np.int16)))
    return Result(input="model.stl", dimension=3, method="exact", overlap=False, alternatives=alts,
                  whole={"pyramidality": 0.5, "up": [0.0, 0.0, 1.0], "waste": 3.0},
                  counts={"samples": 12}, origin=np.array([1.0, 2.0, 3.0]), pitch=0.5)


def test_round_trip_keeps_the_contract(tmp_path):
    res = _result()
    res.best.parts[0].export = {"file": "part_01.stl", "to_print_frame": np.eye(4).tolist()}
    doc = write_result(res, tmp_path)
    on_disk = json.loads((tmp_path / "summary.json").read_text())
    assert on_disk == doc
    assert doc["schema"] == SCHEMA and doc["part_count"] == 2 and doc["source"] == "cover"
    assert doc["parts"][0]["file"] == "part_01.stl" and "file" not in doc["parts"][1]
    assert [a["source"] for a in doc["alternatives"]] == ["planar_cut"]
    back = read_result(tmp_path)
    assert back.to_summary() == doc
    assert np.array_equal(back.best.labels, res.best.labels)
    assert np.array_equal(back.alternatives[1].labels, res.alternatives[1].labels)
    labels, origin, pitch = read_labels(tmp_path, alternative=0)
    assert np.array_equal(labels, res.alternatives[1].labels) and origin.tolist() == [1, 2, 3] and pitch == 0.5


def test_estimated_saving_is_the_deficit_until_costed():
    alt = _result().best
    assert alt.estimated_saving == alt.deficit_saving
    alt.estimated_saving, alt.cost, alt.saving_per_part = 0.7, {"saving": 0.7}, 0.35
    d = alt.to_dict()
    assert d["estimated_saving"] == 0.7 and d["deficit_saving"] == 0.9 and d["saving_per_part"] == 0.35


@pytest.mark.parametrize("doc, message", [
    ({"schema": "slicerplug.decomposition/2", "parts": [], "dimension": 3}, "has schema 'slicerplug.decomposition/2'"),
    ({"schema": "other/1", "parts": []}, "is not a slicerplug decomposition"),
    ({"parts": []}, "is not a slicerplug decomposition"),
    ({"schema": SCHEMA, "dimension": 3}, "no 'parts' list"),
])
def test_reader_rejects_other_documents_naming_the_file(tmp_path, doc, message):
    path = tmp_path / "summary.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(InputError, match=message) as err:
        read_summary(path)
    assert str(path) in str(err.value)


def test_reader_names_missing_files_and_dimensions(tmp_path):
    with pytest.raises(InputError, match="file not found"):
        read_summary(tmp_path)
    (tmp_path / "summary.json").write_text("{not json")
    with pytest.raises(InputError, match="is not JSON"):
        read_summary(tmp_path)
    (tmp_path / "summary.json").write_text(json.dumps({"schema": SCHEMA, "parts": [], "dimension": 2}))
    with pytest.raises(InputError, match="2D decomposition, not 3D: needs a mesh"):
        read_summary(tmp_path, dimension=3, why="needs a mesh")
    with pytest.raises(InputError, match="labels.npz: file not found"):
        read_labels(tmp_path)
