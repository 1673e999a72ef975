"""Rank decomposition alternatives by what they really cost (issue 5, item 4).

Each alternative's parts, cut exactly and laid base-down by :mod:`slicerplug.parts.export`, are costed by
:func:`costmodel.compare` against the whole model in its best orientation: support plastic, total
filament, time and money per part and in total, and the real saving
``1 - support(parts) / support(whole)``. ``rank`` picks the order:

- ``saving_per_part`` (default): real saving / part count, the paper's eq. 6 with the real saving;
- ``saving``: real saving; ``filament``: least total filament; ``time``: least total print time;
- ``pd_score``: the paper's own eq. 6 score (voxel deficit), no cost model needed for the order.

Ties (e.g. a whole model that needs no support in its best orientation: every saving is 0) go to
less support plastic (to the mm³), then, in :func:`rank_summary`: for a model that is nearly
pyramidal as a whole (pym >= 0.9) to fewer parts, for a clearly non-pyramidal one to the engine's
order (the paper's eq. 6). Where the cost model cannot tell two alternatives apart the paper's
score decides: strictly pyramidal parts print without leaning on the slicer's slope tolerance.
"""
from __future__ import annotations

import io
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from costmodel.options import Choice


class RankBy(Choice):
    SAVING_PER_PART = "saving_per_part"
    SAVING = "saving"
    FILAMENT = "filament"
    TIME = "time"
    PD_SCORE = "pd_score"


@dataclass
class RankedAlternative:
    """One alternative with its cost. ``index`` is its position in the input list."""

    index: int
    part_count: int
    saving: float
    saving_per_part: float
    filament_mm: float
    support_filament_mm: float
    support_volume_mm3: float
    mass_g: float
    cost: float
    time_s: float
    pd_score: float | None
    comparison: object = field(repr=False)

    def to_dict(self) -> dict:
        d = self.comparison.to_dict()
        d.update({"saving_per_part": self.saving_per_part})
        return d


def rank_alternatives(alternatives, whole_mesh, profile=None, *, rank: str = "saving_per_part",
                      fewer_parts_first: bool = True) -> list[RankedAlternative]:
    """Cost every alternative and sort them best first.

    alternatives : sequence of mappings with ``parts`` (list of trimesh meshes in their print frames,
        +z up, base on z = 0) and optionally ``pd_score``
    whole_mesh : the input mesh (input frame)
    profile : a :class:`costmodel.PrinterProfile`, a profile name or path, or None (default profile)
    rank : a :class:`RankBy` value
    returns : list of :class:`RankedAlternative`, best first
    """
    order = RankBy.parse(rank, what="rank")
    alternatives = list(alternatives)
    if not alternatives:
        raise ValueError("rank_alternatives needs at least one alternative")
    for i, alt in enumerate(alternatives):
        if not alt.get("parts"):
            raise ValueError(f"alternative {i} has no parts")
    return sort_ranked(_cost_impl(alternatives, whole_mesh, profile), order, fewer_parts_first=fewer_parts_first)


def _cost_impl(alternatives, whole_mesh, profile) -> list[RankedAlternative]:
    import costmodel

    out: list[RankedAlternative] = []
    whole_up = None
    for i, alt in enumerate(alternatives):
        parts = alt["parts"]
        if len(parts) == 1 and whole_up is None:  # the whole's best orientation, searched once
            whole_up = costmodel.estimate(whole_mesh, profile).up
        if len(parts) == 1:
            # one part is the model printed whole: in its best orientation, which saves nothing
            import trimesh

            from costmodel.mesh.cost import place

            parts = [trimesh.Trimesh(place(np.asarray(whole_mesh.vertices), whole_up), whole_mesh.faces, process=False)]
        comp = costmodel.compare(whole_mesh, parts, profile, whole_up=whole_up)
        whole_up = comp.whole.up  # the whole's best orientation is searched once
        n = len(parts)
        pd = alt.get("pd_score")
        out.append(RankedAlternative(i, n, float(comp.saving), float(comp.saving) / n, comp.parts_filament_mm,
                                     comp.parts_support_filament_mm, comp.parts_support_volume_mm3, comp.parts_mass_g, comp.parts_cost,
                                     comp.parts_time_s, None if pd is None else float(pd), comp))
    return out


def sort_ranked(ranked: list[RankedAlternative], rank: str = "saving_per_part", *,
                fewer_parts_first: bool = True) -> list[RankedAlternative]:
    """``ranked`` (already costed) re-sorted by another :class:`RankBy` criterion, best first.

    fewer_parts_first : break ties in saving and support by part count (else by input order)
    """
    order = RankBy.parse(rank, what="rank")
    tie = (lambda r: (r.part_count, r.index)) if fewer_parts_first else (lambda r: (r.index,))
    key = {
        RankBy.SAVING_PER_PART: lambda r: (-round(r.saving_per_part, 6), round(r.support_volume_mm3), *tie(r)),
        RankBy.SAVING: lambda r: (-round(r.saving, 6), round(r.support_volume_mm3), *tie(r)),
        RankBy.FILAMENT: lambda r: (r.filament_mm, r.part_count),
        RankBy.TIME: lambda r: (r.time_s, r.part_count),
        RankBy.PD_SCORE: lambda r: (-(r.pd_score if r.pd_score is not None else -np.inf), r.part_count),
    }[order]
    return sorted(ranked, key=key)


_ALT_KEYS = ("part_count", "estimated_saving", "deficit_saving", "pd_score", "k", "pym_threshold", "status", "source",
             "parts")
_EXPORT_PART_KEYS = ("file", "to_print_frame", "volume_mm3", "up_source", "interfaces", "connectors", "plate",
                     "fits_bed")


def _solid(part, whole) -> bool:
    """``part`` has a volume and a height: more than a millionth of the whole's volume and extent."""
    if len(part.faces) == 0:
        return False
    size = float(np.max(np.ptp(whole.vertices, axis=0)))
    return abs(float(part.volume)) > 1e-6 * abs(float(whole.volume)) and \
        float(np.min(np.ptp(part.vertices, axis=0))) > 1e-6 * size


def _surplus_cuts(order: list[int], entries: list[dict], *, keep: int) -> set[int]:
    """Indices of planar-cut entries ranked below the ``keep`` best planar cuts (``order``: best first)."""
    cuts = [i for i in order if entries[i].get("source") == "planar_cut"]
    return set(cuts[keep:])


def rank_summary(doc: dict, whole_mesh, out_dir: str | Path, *, profile=None, rank: str = "saving_per_part",
                 connectors: str = "pins", keep_cuts: int = 2) -> dict:
    """Cost every alternative of a 3D ``summary.json`` document and put the best one on top.

    ``out_dir`` holds the run's ``labels.npz`` (and the exported files of ``doc``'s current best).
    Each alternative gets ``cost`` (whole, per part, totals), ``estimated_saving`` becomes the cost
    model's saving (``deficit_saving`` keeps the paper's eq. 5). When the order changes, the new best
    is exported into ``out_dir`` (old part/pin/plate files removed) and ``labels.npz`` is rewritten
    so that ``labels`` is the new best and ``labels_alt_K`` follow ``doc["alternatives"]``. Of the
    planar-cut alternatives (``source`` ``planar_cut``: several nearby cuts, the cost model picks) only
    the ``keep_cuts`` best stay in the document.
    """
    from costmodel.profiles import PrinterProfile, load_profile

    from ..parts.export import export_all

    order = RankBy.parse(rank, what="rank")
    out_dir = Path(out_dir)
    prof = profile if isinstance(profile, PrinterProfile) else load_profile(profile)
    with np.load(out_dir / "labels.npz") as z:
        arrays = {k: z[k] for k in z.files}
    origin, pitch = arrays["origin"], float(arrays["pitch"])
    entries = [{k: doc[k] for k in _ALT_KEYS if k in doc}] + [dict(a) for a in doc.get("alternatives", [])]
    grids = [arrays["labels"]] + [arrays[f"labels_alt_{k}"] for k in range(len(entries) - 1)]
    alts = []
    for entry, grid in zip(entries, grids):
        ups = np.array([p["up"] for p in entry["parts"]], dtype=np.float64)
        res = export_all(whole_mesh, grid, origin, pitch, ups, None, connectors="none", profile=prof, plate=False)
        by_index = {p.index: p.mesh for p in res.parts}
        alts.append({"parts": [by_index[i] for i in sorted(by_index)], "pd_score": entry.get("pd_score")})
    # an alternative whose cut leaves a flat or empty sliver as a part is no real alternative (the
    # cost model cannot print a part of zero height); it is dropped, not allowed to fail the run
    costable = [i for i, a in enumerate(alts) if a["parts"] and all(_solid(m, whole_mesh) for m in a["parts"])]
    ranked = rank_alternatives([alts[i] for i in costable], whole_mesh, prof, rank=order.value,
                               fewer_parts_first=float(doc.get("whole", {}).get("pyramidality", 1.0)) >= 0.9)
    for r in ranked:
        r.index = costable[r.index]
    for r in ranked:
        e = entries[r.index]
        e["cost"] = r.to_dict()
        e.setdefault("deficit_saving", e.get("estimated_saving"))
        e["estimated_saving"] = round(r.saving, 4)
        e["saving_per_part"] = round(r.saving_per_part, 4)
    doc = dict(doc)
    top = ranked[0].index
    e = entries[top]
    whole_first = e["part_count"] == 1  # costed as the whole in its best orientation: print it that way
    if top != 0 or whole_first:
        for stale in [*out_dir.glob("part_*.stl"), *out_dir.glob("pin_*.stl"), *out_dir.glob("plate*.3mf")]:
            stale.unlink()
        if whole_first:
            best_up = [round(float(v), 6) for v in ranked[0].comparison.whole.up]
            e["parts"][0]["up"] = best_up
        ups = np.array([p["up"] for p in e["parts"]], dtype=np.float64)
        res = export_all(whole_mesh, grids[top], origin, pitch, ups, out_dir, connectors=connectors, profile=prof)
        summ = res.summary()
        for pd, ep in zip(e["parts"], summ["parts"]):
            pd.update(ep)
        doc["export"] = {k: v for k, v in summ.items() if k != "parts"}
        if top != 0:
            for pd in entries[0]["parts"]:  # the old best's files are gone
                for k in _EXPORT_PART_KEYS:
                    pd.pop(k, None)
        for k in _ALT_KEYS:
            if k in e:
                doc[k] = e[k]
    doc["cost"] = entries[top]["cost"]
    for k in ("estimated_saving", "deficit_saving", "saving_per_part"):
        doc[k] = entries[top][k]
    rest = [r.index for r in ranked[1:]]
    dropped = _surplus_cuts([r.index for r in ranked], entries, keep=keep_cuts) | (set(range(len(entries)))
                                                                                   - set(costable))
    rest = [i for i in rest if i not in dropped]
    doc["alternatives"] = [entries[i] for i in rest]
    doc["ranking"] = {"rank": order.value, "order_from_input": [r.index for r in ranked],
                      "whole": ranked[0].comparison.whole.to_dict(layers=False)}
    if top != 0 or rest != sorted(rest) or dropped:
        arrays["labels"] = grids[top]
        for k in [k for k in arrays if k.startswith("labels_alt_")]:
            del arrays[k]
        for k, i in enumerate(rest):
            arrays[f"labels_alt_{k}"] = grids[i]
        from ..fileio import atomic_write_bytes

        buf = io.BytesIO()
        np.savez_compressed(buf, **arrays)
        atomic_write_bytes(out_dir / "labels.npz", buf.getvalue())
    return doc
