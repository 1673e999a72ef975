"""The report of ``real_slicer_decides.py``: each item's savings and targets (:func:`judge`) and the tables
it prints from ``WORK/items/*.json`` (the main table, the per-item side table, the missed targets)."""
from __future__ import annotations

from export_vs_prusaslicer import MIN_SUPPORT_MM3  # an item needs support from this much on

TIE_POINTS = 2.0  # ours >= the best single cut, ties within this many points


def _sav(x, whole) -> float | None:
    return None if x is None or whole is None or whole < MIN_SUPPORT_MM3 else 1.0 - x / whole


def _pct(x) -> str:
    return "-" if x is None else f"{100 * x:.0f}%"


def _ms(t) -> str:
    return "-" if t is None else f"{int(t // 3600)}:{int(t % 3600 // 60):02d}:{int(t % 60):02d}"


def judge(r: dict) -> dict:
    """Savings and targets of one item result."""
    w, w_up = r["whole"]["best"]["support_volume_mm3"], r["whole"]["best"]["up"]
    o = r.get("ours") or {}
    vw = (o.get("verify_whole") or {}).get("support_volume_mm3") if o.get("complete") else None
    if vw is not None and vw < w:  # the cost model's pick (sliced by verify) beat the 6 axes
        w, w_up = vw, "cost model's up"
    s1 = (r.get("single") or {}).get("best")
    s2 = (r.get("pair") or {}).get("best")
    out = {"whole": w, "whole_up": w_up, "single": _sav(s1 and s1["support_volume_mm3"], w), "pair": _sav(s2 and s2["support_volume_mm3"], w)}
    if "error" in o or not o.get("complete"):
        out.update(ours=None, t1=None, t2=None)
        return out
    so = _sav(o["parts_total"]["support_volume_mm3"], w)
    out["ours"] = so
    out["t1"] = None if out["single"] is None else so >= out["single"] - TIE_POINTS / 100
    hard = out["single"] is not None and out["single"] < 0.8
    out["hard"] = hard
    out["t2"] = (so >= 0.9 and o["printed"] <= 6 and o["seconds"] <= 30) if hard else None
    return out


def table(results: list[dict]) -> list[str]:
    lines = ["| item | whole: support mm³ (up) | filament g | time | one cut: cut | support | saving | g | time "
             "| two cuts (3 parts): cuts | support | saving | g | time | ours: parts | source | support | saving | g "
             "| time | s | ≥ one cut | hard: ≥ 90 %, ≤ 6, ≤ 30 s |",
             "|" + "---|" * 24]
    tally = {"t1": [], "t2": []}
    for r in results:
        if not r.get("needs_support"):
            continue
        j = judge(r)
        wb = r["whole"]["best"]
        if j["whole_up"] != wb["up"]:
            wb = r["ours"]["verify_whole"]
        s1, s2 = (r.get("single") or {}).get("best"), (r.get("pair") or {}).get("best")
        o = r.get("ours") or {}
        cells = [r["item"], f"{j['whole']:.0f} ({j['whole_up']})", f"{wb['mass_g']:.1f}", _ms(wb["time_s"])]
        cells += [s1["cut"], f"{s1['support_volume_mm3']:.0f}", _pct(j["single"]), f"{s1['mass_g']:.1f}",
                  _ms(s1["time_s"])] if s1 else ["-"] * 5
        cells += [s2["cuts"] + (f" ({s2['bodies']} bodies)" if s2.get("bodies", 3) != 3 else ""),
                  f"{s2['support_volume_mm3']:.0f}", _pct(j["pair"]), f"{s2['mass_g']:.1f}",
                  _ms(s2["time_s"])] if s2 else ["-"] * 5
        if "error" in o or not o.get("complete"):
            cells += [str(o.get("part_count", "-")), str(o.get("source", "-")), "-", "-", "-", "-",
                      str(o.get("seconds", "-")), (o.get("error") or "verify incomplete")[:60], "-"]
        else:
            t = o["parts_total"]
            parts = str(o["part_count"]) if o["printed"] == o["part_count"] else f"{o['part_count']} ({o['printed']} printed)"
            if o.get("bodies") is not None and o["bodies"] != o["printed"]:
                parts += f" ({o['bodies']} bodies)"
            cells += [parts, o["source"], f"{t['support_volume_mm3']:.0f}", _pct(j["ours"]), f"{t['mass_g']:.1f}",
                      _ms(t["time_s"]), f"{o['seconds']:.0f}", "yes" if j["t1"] else ("**no**" if j["t1"] is False else "-"),
                      "-" if j["t2"] is None else ("yes" if j["t2"] else "**no**")]
            tally["t1"].append(j["t1"])
            if j["t2"] is not None:
                tally["t2"].append(j["t2"])
        lines.append("| " + " | ".join(cells) + " |")
    t1 = [x for x in tally["t1"] if x is not None]
    lines += ["", f"- ours >= the best single cut (within {TIE_POINTS:g} points): {sum(t1)} of {len(t1)} judged items",
              f"- where the best single cut leaves > 20 % of the support: ours saves >= 90 % with <= 6 parts in "
              f"<= 30 s on {sum(tally['t2'])} of {len(tally['t2'])}"]
    return lines


def misses(results: list[dict]) -> list[str]:
    """One line per missed target: what the winning baseline did, what ours returned."""
    out = []
    for r in results:
        if not r.get("needs_support"):
            continue
        j, o = judge(r), r.get("ours") or {}
        if "error" in o or not o.get("complete"):
            out.append(f"- {r['item']}: ours did not finish ({(o.get('error') or 'verify incomplete')[:120]})")
            continue
        why = []
        if j["t1"] is False:
            why.append(f"below the best single cut ({_pct(j['ours'])} < {_pct(j['single'])})")
        if j["t2"] is False:
            bits = [f"saving {_pct(j['ours'])} < 90 %" if j["ours"] < 0.9 else "",
                    f"{o['printed']} parts > 6" if o["printed"] > 6 else "",
                    f"{o['seconds']:.0f} s > 30 s" if o["seconds"] > 30 else ""]
            why.append("hard item: " + ", ".join(b for b in bits if b))
        if not why:
            continue
        s1, s2 = r["single"].get("best"), (r.get("pair") or {}).get("best")
        base = []
        if s1:
            base.append(f"one cut {s1['cut']} {_pct(j['single'])}")
        if s2:
            base.append(f"two cuts {s2['cuts']} (ups {'/'.join(s2['ups'])}) {_pct(j['pair'])}")
        alts = ", ".join(f"{a['part_count']} {a['source']} {_pct(a['estimated_saving'])}" for a in o.get("alternatives", [])[:4])
        out.append(f"- {r['item']}: {'; '.join(why)}. Baselines: {'; '.join(base)}. Ours: {o['part_count']} parts "
                   f"({o['source']}, estimated {_pct(o['estimated_saving'])}, measured {_pct(j['ours'])}); "
                   f"alternatives: {alts or 'none'}")
    return out


def side_table(results: list[dict]) -> list[str]:
    lines = ["| item | needs support | triangles | extent mm | cuts sliced | pairs sliced / proxied | ours: entry, "
             "alternatives (parts source est.) | slicer runs (cached) | item s |", "|---|---|---|---|---|---|---|---|---|"]
    for r in results:
        s, p, o = r.get("single") or {}, r.get("pair") or {}, r.get("ours") or {}
        alts = "; ".join(f"{a['part_count']} {a['source']} {_pct(a['estimated_saving'])}" for a in o.get("alternatives", [])[:5])
        wb = (r.get("whole") or {}).get("best") or {}
        need = "yes" if r.get("needs_support") else (f"no ({wb.get('support_volume_mm3', 0):.1f} mm³ {wb.get('up', '')})"
                                                      if wb else r.get("error", "error")[:60])
        lines.append(f"| {r['item']} | {need} | {r.get('triangles', '-')} | {r.get('extent_mm', '-')} | "
                     f"{s.get('cuts_sliced', '-')}/{s.get('cuts_total', '-')} | {p.get('sliced', '-')}/{p.get('candidates', '-')} | "
                     f"{o.get('entry', '-')}{', ' + alts if alts else ''} | {r.get('slicer_runs', '-')} ({r.get('slicer_cache_hits', '-')}) | "
                     f"{r.get('seconds', '-')} |")
    return lines
