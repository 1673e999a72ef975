"""Typed results: :class:`Result` holds ranked :class:`Alternative` s, each made of :class:`Part` s.

After the pipeline every stage (ranking, export, picture, report) passes these objects; the JSON
contract of DESIGN.md (``summary.json``) and ``labels.npz`` are produced from them by
:meth:`Result.to_summary` / :meth:`Result.label_arrays`, and written and read only by
:mod:`slicerplug.result.files`.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

SCHEMA = "slicerplug.decomposition/1"

# fields parts.export adds to a part (the contract's "file", "to_print_frame", ...)
EXPORT_PART_KEYS = ("file", "to_print_frame", "volume_mm3", "up_source", "interfaces", "connectors", "plate",
                    "fits_bed")


@dataclass
class Part:
    """One part of an alternative.

    up : (d,) unit up-vector in the input frame; size : area (2D) or volume (3D) in input units
    export : what :mod:`slicerplug.parts.export` wrote for it (``file``, ``to_print_frame`` ...), empty
        when the part was not exported
    """

    id: int
    up: list[float]
    pyramidality: float
    size: float
    waste: float
    polygon_wkt: str | None = None
    export: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        d = {"id": self.id, "up": self.up, "pyramidality": self.pyramidality, "size": self.size,
             "waste": self.waste}
        if self.polygon_wkt is not None:
            d["polygon_wkt"] = self.polygon_wkt
        d.update(self.export)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "Part":
        return cls(id=int(d["id"]), up=[float(v) for v in d["up"]], pyramidality=float(d.get("pyramidality", 0.0)),
                   size=float(d.get("size", 0.0)), waste=float(d.get("waste", 0.0)), polygon_wkt=d.get("polygon_wkt"),
                   export={k: d[k] for k in EXPORT_PART_KEYS if k in d})


@dataclass
class Alternative:
    """One decomposition: its parts, where it came from and what it saves.

    source : "cover" (the paper's exact/overlapping cover), "slope_cover", "planar_cut", "cut_pair",
        "cut_tree" (three planes or more, :mod:`.costcuts`), "bsp_cover" or "whole"
    deficit_saving : eq. 5 on the voxel deficit; estimated_saving : the cost model's real saving once
        ranked (:mod:`slicerplug.result.ranking`), else the deficit saving
    labels : (nx, ny, nz) int16 part index per voxel, -1 outside (3D; stored in labels.npz)
    cost : the cost model's comparison (whole vs parts), once ranked
    flipped : ids of the parts the ranking turned over (a planar cut's side that the cost model prints
        better along ``-up`` than the engine's ``up``; ``up`` is then the new one, ``pyramidality`` and
        ``waste`` are still the engine's, along the old one)
    """

    part_count: int
    deficit_saving: float
    pd_score: float
    k: int | None
    pym_threshold: float | None
    status: str
    source: str
    parts: list[Part]
    labels: np.ndarray | None = field(default=None, repr=False)
    estimated_saving: float | None = None
    cost: dict | None = None
    saving_per_part: float | None = None
    export: dict | None = None
    flipped: list[int] = field(default_factory=list)

    def __post_init__(self):
        if self.estimated_saving is None:
            self.estimated_saving = self.deficit_saving

    @property
    def ups(self) -> np.ndarray:
        """(parts, d) float up-vectors."""
        return np.array([p.up for p in self.parts], dtype=np.float64)

    def to_dict(self) -> dict:
        d = {"part_count": self.part_count, "estimated_saving": self.estimated_saving,
             "deficit_saving": self.deficit_saving, "pd_score": self.pd_score, "k": self.k,
             "pym_threshold": self.pym_threshold, "status": self.status, "source": self.source,
             "parts": [p.to_dict() for p in self.parts]}
        if self.cost is not None:
            d["cost"] = self.cost
            d["saving_per_part"] = self.saving_per_part
        if self.export is not None:
            d["export"] = self.export
        if self.flipped:
            d["flipped"] = list(self.flipped)
        return d

    @classmethod
    def from_dict(cls, d: dict, labels: np.ndarray | None = None) -> "Alternative":
        return cls(part_count=int(d["part_count"]), deficit_saving=float(d.get("deficit_saving", d.get("estimated_saving", 0.0))),
                   pd_score=float(d.get("pd_score", 0.0)), k=d.get("k"), pym_threshold=d.get("pym_threshold"),
                   status=str(d.get("status", "")), source=str(d.get("source", "cover")),
                   parts=[Part.from_dict(p) for p in d["parts"]], labels=labels,
                   estimated_saving=d.get("estimated_saving"), cost=d.get("cost"), saving_per_part=d.get("saving_per_part"),
                   export=d.get("export"), flipped=list(d.get("flipped", [])))


@dataclass
class Result:
    """A decomposition run: the ranked alternatives (best first) and what the run saw.

    whole : the model printed whole (``pyramidality``, ``up``, ``waste``); counts / params / timing_s /
        notes : as summary.json has them; origin (3,), pitch : the voxel grid of every ``labels`` (3D)
    """

    input: str
    dimension: int
    method: str
    overlap: bool
    alternatives: list[Alternative]
    whole: dict
    counts: dict = field(default_factory=dict)
    params: dict = field(default_factory=dict)
    notes: list = field(default_factory=list)
    timing_s: dict = field(default_factory=dict)
    origin: np.ndarray | None = field(default=None, repr=False)
    pitch: float | None = None
    ranking: dict | None = None
    picture: str | None = None
    extra: dict = field(default_factory=dict)  # other top-level keys (e.g. "exported_from"), kept as read

    @property
    def best(self) -> Alternative:
        return self.alternatives[0]

    def to_summary(self) -> dict:
        """The summary.json document (DESIGN.md contract): the best's fields on top, the rest in
        ``alternatives``."""
        best = self.best.to_dict()
        doc = {"schema": SCHEMA, "input": self.input, "dimension": self.dimension, "method": self.method,
               "overlap": self.overlap}
        doc.update({k: best[k] for k in ("part_count", "parts", "estimated_saving", "deficit_saving", "pd_score",
                                          "status", "source", "pym_threshold", "k")})
        for k in ("cost", "saving_per_part", "export"):
            if k in best:
                doc[k] = best[k]
        doc.update({"whole": self.whole, "alternatives": [a.to_dict() for a in self.alternatives[1:]],
                    "counts": self.counts, "params": self.params, "notes": self.notes, "timing_s": self.timing_s})
        if self.ranking is not None:
            doc["ranking"] = self.ranking
        if self.picture is not None:
            doc["picture"] = self.picture
        doc.update(self.extra)
        return doc

    def label_arrays(self) -> dict[str, np.ndarray]:
        """labels.npz content: the best's grid as ``labels``, alternative K's as ``labels_alt_K``."""
        arrays = {"labels": self.best.labels, "origin": np.asarray(self.origin, dtype=np.float64),
                  "pitch": np.float64(self.pitch)}
        for k, alt in enumerate(self.alternatives[1:]):
            if alt.labels is not None:
                arrays[f"labels_alt_{k}"] = alt.labels
        return arrays
