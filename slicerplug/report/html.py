"""One self-contained HTML page from :class:`~slicerplug.report.build.ReportData`.

Inline CSS, PNG pictures as ``data:`` URIs, plots as inline SVG, no script but the embedded data
block ``<script type="application/json" id="slicerplug-report">`` (the ``data`` dict, so the
figures on the page can be checked against it). Key table cells carry ``data-key`` (a dotted path
into that dict) and ``data-value`` (the raw number shown).
"""
from __future__ import annotations

import base64
import html
import json
import math

from costmodel.units import format_duration

from .picture import PALETTE
from .svgplot import line_plot

CSS = """
body{font-family:system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;margin:24px auto;max-width:1160px;
color:#222;padding:0 16px}
h1{font-size:22px;margin:0 0 4px}h2{font-size:18px;margin:28px 0 8px;border-bottom:1px solid #ddd;padding-bottom:4px}
h3{font-size:15px;margin:14px 0 6px}.meta{color:#666;font-size:13px}
table{border-collapse:collapse;font-size:13px;margin:6px 0 12px}
th,td{border:1px solid #ddd;padding:4px 8px;text-align:right;white-space:nowrap}
th{background:#f3f5f7;white-space:normal;vertical-align:bottom}td.l,th.l{text-align:left}tr.whole td{background:#fff8e6}
tr.best td{background:#eef7ee}.good{color:#1b7a1b;font-weight:600}.bad{color:#b02a2a}
.cards{display:flex;gap:12px;flex-wrap:wrap}.card{border:1px solid #ddd;border-radius:6px;padding:10px 14px;
min-width:200px}.card b{font-size:20px;display:block}.dec{border:1px solid #ddd;border-radius:6px;padding:8px 12px;
margin:12px 0}.dec img.pic{max-width:100%;height:auto}.thumbs{display:flex;flex-wrap:wrap;gap:8px}
.thumb{border:1px solid #eee;border-radius:4px;padding:4px;font-size:12px;text-align:center;width:186px}
.swatch{display:inline-block;width:10px;height:10px;border-radius:2px;margin-right:4px;vertical-align:middle}
.note{color:#666;font-size:12px}.scroll{overflow-x:auto}
"""

_NONE = "–"  # what a cell shows for a value that is missing


def _num(v, digits: int = 0) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    return f"{v:,.{digits}f}"


def _pct(v) -> str:
    return "–" if v is None else f"{v:.0%}"


def _cell(value, text: str, key: str | None = None, cls: str = "") -> str:
    attrs = ""
    if key is not None:
        attrs += f' data-key="{html.escape(key)}"'
        if isinstance(value, (int, float)) and value is not None and math.isfinite(value):
            attrs += f' data-value="{value!r}"'
    if cls:
        attrs += f' class="{cls}"'
    return f"<td{attrs}>{html.escape(text)}</td>"


def _saving_cell(v, key: str) -> str:
    cls = "" if v is None else ("good" if v > 0.005 else "bad" if v < -0.005 else "")
    return _cell(v, _pct(v), key, cls)


def _img(png: bytes | None, alt: str, cls: str = "") -> str:
    if not png:
        return f'<p class="note">({html.escape(alt)}: no picture)</p>'
    b64 = base64.b64encode(png).decode("ascii")
    return f'<img class="{cls}" alt="{html.escape(alt)}" src="data:image/png;base64,{b64}">'


def _metric_cells(d: dict, key: str) -> list[str]:
    return [_cell(d.get("support_volume_mm3"), _num(d.get("support_volume_mm3")), f"{key}.support_volume_mm3"),
            _cell(d.get("support_filament_mm"), _num((d.get("support_filament_mm") or 0) / 1000, 2),
                  f"{key}.support_filament_mm"),
            _cell(d.get("filament_mm"), _num((d.get("filament_mm") or 0) / 1000, 2), f"{key}.filament_mm"),
            _cell(d.get("mass_g"), _num(d.get("mass_g"), 1), f"{key}.mass_g"),
            _cell(d.get("time_s"), format_duration(d.get("time_s"), missing=_NONE), f"{key}.time_s"),
            _cell(d.get("cost"), _num(d.get("cost"), 2), f"{key}.cost")]


def _main_table(data: dict, prof: str) -> str:
    w = data["whole"][prof]
    up = ", ".join(f"{x:+.2f}" for x in w.get("up") or [])
    rows = ['<div class="scroll"><table><tr><th class="l">print</th><th>parts</th><th>support mm³</th><th>support filament m</th>'
            '<th>filament m</th><th>mass g</th><th>time</th><th>cost</th><th>support saved</th>'
            '<th>filament saved</th><th>time saved</th><th>cost saved</th></tr>',
            f'<tr class="whole"><td class="l">whole, best orientation (up {up})</td><td>1</td>'
            + "".join(_metric_cells(w, f"whole.{prof}")) + "<td>–</td>" * 4 + "</tr>"]
    for i, dec in enumerate(data["decompositions"]):
        c = dec["costs"][prof]
        key = f"decompositions.{i}.costs.{prof}"
        cls = ' class="best"' if dec["rank"] == 1 else ""
        rows.append(f'<tr{cls}><td class="l">#{dec["rank"]} — {html.escape(dec["source"])}</td>'
                    f'<td>{dec["part_count"]}</td>' + "".join(_metric_cells(c["totals"], f"{key}.totals"))
                    + "".join(_saving_cell(c["saving"].get(k), f"{key}.saving.{k}")
                              for k in ("support_volume_mm3", "filament_mm", "time_s", "cost")) + "</tr>")
    rows.append("</table></div>")
    return "".join(rows)


def _profiles_table(data: dict) -> str:
    profs = data["profiles"]
    head = "".join(f'<th colspan="4">{html.escape(p)}</th>' for p in profs)
    sub = "<th>support mm³</th><th>time</th><th>cost</th><th>support saved</th>" * len(profs)
    rows = [f'<div class="scroll"><table><tr><th class="l" rowspan="2">print</th>{head}</tr><tr>{sub}</tr>']
    cells = []
    for p in profs:
        w = data["whole"][p]
        cells += [_cell(w["support_volume_mm3"], _num(w["support_volume_mm3"]), f"whole.{p}.support_volume_mm3"),
                  _cell(w["time_s"], format_duration(w["time_s"], missing=_NONE)), _cell(w["cost"], _num(w["cost"], 2)), "<td>–</td>"]
    rows.append('<tr class="whole"><td class="l">whole</td>' + "".join(cells) + "</tr>")
    for i, dec in enumerate(data["decompositions"]):
        cells = []
        for p in profs:
            t, s = dec["costs"][p]["totals"], dec["costs"][p]["saving"]
            key = f"decompositions.{i}.costs.{p}"
            cells += [_cell(t["support_volume_mm3"], _num(t["support_volume_mm3"]), f"{key}.totals.support_volume_mm3"),
                      _cell(t["time_s"], format_duration(t["time_s"], missing=_NONE)), _cell(t["cost"], _num(t["cost"], 2)),
                      _saving_cell(s.get("support_volume_mm3"), f"{key}.saving.support_volume_mm3")]
        rows.append(f'<tr><td class="l">#{dec["rank"]} ({dec["part_count"]} parts)</td>' + "".join(cells) + "</tr>")
    rows.append("</table></div>")
    return "".join(rows)


def _decomposition_block(i: int, dec: dict, prof: str, images: dict) -> str:
    c = dec["costs"][prof]
    s = c["saving"].get("support_volume_mm3")
    out = [f'<div class="dec" id="dec-{i}"><h3>#{dec["rank"]}: {dec["part_count"]} parts '
           f'({html.escape(dec["source"])}) — support saved {_pct(s)} ({html.escape(prof)})</h3>',
           f'<p class="meta">pipeline estimate: saving {_pct(dec.get("estimated_saving"))}, '
           f'pd_score {_num(dec.get("pd_score"), 3)}</p>',
           _img(images.get(f"dec_{i}"), f"decomposition {dec['rank']}", "pic"), '<div class="thumbs">']
    for pi, part in enumerate(dec["parts"]):
        pc = c["parts"][pi] if pi < len(c["parts"]) else {}
        color = PALETTE[pi % len(PALETTE)]
        up = ", ".join(f"{x:+.2f}" for x in part.get("up") or [])
        name = part.get("file") or f"part {part.get('id')}"
        out.append(f'<div class="thumb">{_img(images.get(f"thumb_{i}_{pi}"), name)}'
                   f'<div><span class="swatch" style="background:{color}"></span>{html.escape(str(name))}</div>'
                   f'<div>up ({up}) · pyr {_num(part.get("pyramidality"), 3)}</div>'
                   f'<div>support {_num(pc.get("support_volume_mm3"))} mm³ · {format_duration(pc.get("time_s"), missing=_NONE)}</div></div>')
    out.append("</div>")
    if dec.get("missing_parts"):
        out.append(f'<p class="note">parts {dec["missing_parts"]} got no volume when cut.</p>')
    out.append("</div>")
    return "".join(out)


def _layer_plots(data: dict) -> str:
    out = []
    for pn, prof in enumerate(data["profiles"]):
        w = data["whole"][prof]
        series = [{"x": w.get("layer_z_mm", []), "y": w.get("layer_support_volume_mm3", []),
                   "label": "whole (best orientation)", "color": "#222", "width": 2.2}]
        decs = data["decompositions"] if pn == 0 else data["decompositions"][:1]
        for i, dec in enumerate(decs):
            c = dec["costs"][prof]
            series.append({"x": c["layer_z_mm"], "y": c["layer_support_volume_mm3"],
                           "label": f"#{dec['rank']}: {dec['part_count']} parts", "color": PALETTE[i % len(PALETTE)],
                           "dash": "" if i == 0 else "5,3"})
        out.append(line_plot(series, xlabel="layer height z (mm)", ylabel="support mm³ per layer",
                             title=f"Support volume per layer — {prof}"))
    return "".join(out)


def _gcode_section(g: dict) -> str:
    out = ["<h2>Measured from G-code</h2>"]
    whole, parts, total = g.get("whole"), g.get("parts") or [], g.get("parts_total")
    keys = (("filament_mm", "filament m", 1000, 2), ("support_filament_mm", "support filament m", 1000, 2),
            ("mass_g", "mass g", 1, 1), ("cost", "cost", 1, 2), ("time_s", "time", None, 0))

    def row(label, d, key, cls=""):
        cells = []
        for k, _, div, dg in keys:
            v = d.get(k)
            text = format_duration(v, missing=_NONE) if div is None else _num(None if v is None else v / div, dg)
            cells.append(_cell(v, text, f"gcode.{key}.{k}"))
        return f'<tr{cls}><td class="l">{html.escape(label)}</td>' + "".join(cells) + "</tr>"

    out.append('<table><tr><th class="l">G-code</th>' + "".join(f"<th>{h}</th>" for _, h, _, _ in keys) + "</tr>")
    if whole:
        out.append(row(f"whole: {whole.get('source', '')}", whole, "whole", ' class="whole"'))
    for i, p in enumerate(parts):
        out.append(row(f"part: {p.get('source', '')}", p, f"parts.{i}"))
    if total:
        out.append(row("parts total", total, "parts_total", ' class="best"'))
    if g.get("saving"):
        out.append('<tr><td class="l">saved</td>' + "".join(
            _saving_cell(g["saving"].get(k), f"gcode.saving.{k}") for k, _, _, _ in keys) + "</tr>")
    out.append("</table>")
    feats = sorted({f for d in [whole, *parts] if d for f, r in (d.get("per_feature") or {}).items()
                    if (r or {}).get("filament_mm")})
    if feats:
        out.append('<h3>Filament per feature (m)</h3><table><tr><th class="l">feature</th>'
                   + ("<th>whole</th>" if whole else "") + ("<th>parts</th>" if parts else "") + "</tr>")
        for f in feats:
            wv = ((whole or {}).get("per_feature") or {}).get(f, {}).get("filament_mm") if whole else None
            pv = sum(((p.get("per_feature") or {}).get(f) or {}).get("filament_mm") or 0.0 for p in parts)
            out.append(f'<tr><td class="l">{html.escape(f)}</td>'
                       + (_cell(wv, _num((wv or 0) / 1000, 3)) if whole else "")
                       + (_cell(pv, _num(pv / 1000, 3)) if parts else "") + "</tr>")
        out.append("</table>")
    series = []
    if whole and whole.get("layer_z_mm"):
        series.append({"x": whole["layer_z_mm"], "y": whole["layer_support_filament_mm"], "label": "whole",
                       "color": "#222", "width": 2.2})
    for i, p in enumerate(parts):
        if p.get("layer_z_mm"):
            series.append({"x": p["layer_z_mm"], "y": p["layer_support_filament_mm"], "label": f"part {i + 1}",
                           "color": PALETTE[i % len(PALETTE)]})
    if series:
        out.append(line_plot(series[:12], xlabel="z (mm)", ylabel="support filament mm per layer",
                             title="Measured support per layer (G-code)"))
    return "".join(out)


def _flatten(d, prefix: str = "", depth: int = 0):
    if isinstance(d, dict) and depth < 4:
        for k, v in d.items():
            yield from _flatten(v, f"{prefix}.{k}" if prefix else str(k), depth + 1)
    elif isinstance(d, list) and depth < 4 and len(d) <= 20:
        for k, v in enumerate(d):
            yield from _flatten(v, f"{prefix}[{k}]", depth + 1)
    elif isinstance(d, (int, float, str, bool)) or d is None:
        yield prefix, d


def _num_or(v, digits: int = 0) -> str:
    return _num(v, digits) if isinstance(v, (int, float)) and not isinstance(v, bool) else "–"


def _verify_section(v: dict) -> str:
    """verify.json (``slicerplug verify``): measured whole vs parts with a real slicer, then the rest."""
    slicer = v.get("slicer")
    sname = slicer.get("name") if isinstance(slicer, dict) else slicer
    out = ['<h2>Real-slicer verification (verify.json)</h2>',
           f'<p class="meta">slicer: {html.escape(str(sname or "?"))} · profile: '
           f'{html.escape(str(v.get("profile", "?")))} · complete: {html.escape(str(v.get("complete", "?")))}</p>']
    rows = [("whole", v.get("whole"))] + [(str((p or {}).get("file", f"part {i + 1}")) if isinstance(p, dict)
                                           else f"part {i + 1}", p) for i, p in enumerate(v.get("parts") or [])]
    rows.append(("parts total", v.get("parts_total")))
    figures = (("support_volume_mm3", "support mm³", 0), ("support_filament_mm", "support filament mm", 0),
               ("filament_mm", "filament mm", 0), ("mass_g", "mass g", 1), ("cost", "cost", 2))
    if any(isinstance(d, dict) for _, d in rows):
        out.append('<table><tr><th class="l">measured</th><th class="l">status</th>'
                   + "".join(f"<th>{h}</th>" for _, h, _ in figures) + "<th>time</th></tr>")
        for label, d in rows:
            if not isinstance(d, dict):
                continue
            cells = "".join(f"<td>{_num_or(d.get(k), dg)}</td>" for k, _, dg in figures)
            t = d.get("time_s")
            status = d.get("status", "")
            out.append(f'<tr><td class="l">{html.escape(label)}</td><td class="l">{html.escape(str(status))}</td>'
                       f"{cells}<td>{format_duration(t if isinstance(t, (int, float)) else None, missing=_NONE)}</td></tr>")
        out.append("</table>")
    sav = [(k, v.get(k)) for k in ("measured_saving", "estimated_saving", "costmodel_saving")]
    out.append('<table><tr>' + "".join(f"<th>{k.replace('_', ' ')}</th>" for k, _ in sav) + "</tr><tr>"
               + "".join(f"<td>{_pct(x) if isinstance(x, (int, float)) else '–'}</td>" for _, x in sav) + "</tr></table>")
    if v.get("measured_saving_note"):
        out.append(f'<p class="note">{html.escape(str(v["measured_saving_note"]))}</p>')
    probs = v.get("problems")
    if isinstance(probs, list) and probs:
        out.append('<p class="note">problems: ' + html.escape("; ".join(str(p) for p in probs[:20])) + "</p>")
    known = {"whole", "parts", "parts_total", "slicer", "profile", "complete", "measured_saving", "estimated_saving",
             "costmodel_saving", "measured_saving_note", "problems"}
    rest = [(k, val) for k, val in _flatten({k: x for k, x in v.items() if k not in known})][:60]
    if rest:
        out.append('<details><summary>all other fields</summary><table>')
        for k, val in rest:
            text = f"{val:,.4g}" if isinstance(val, float) else str(val)
            out.append(f'<tr><td class="l">{html.escape(k)}</td><td class="l">{html.escape(text[:200])}</td></tr>')
        out.append("</table></details>")
    return "".join(out)


def _json_block(data: dict) -> str:
    text = json.dumps(data, allow_nan=False, separators=(",", ":"))
    text = text.replace("&", "\\u0026").replace("<", "\\u003c").replace(">", "\\u003e")
    return f'<script type="application/json" id="slicerplug-report">{text}</script>'


def render_html(report) -> str:
    """The page for ``report`` (a :class:`ReportData`)."""
    data, images = report.data, report.images
    prof = data["profiles"][0]
    w = data["whole"][prof]
    decs = data["decompositions"]
    best = decs[0] if decs else None
    title = f"slicerplug report — {html.escape(str(data['input']).replace(chr(92), '/').rsplit('/', 1)[-1])}"
    cards = [f'<div class="card">whole model ({html.escape(prof)})<b>{_num(w["support_volume_mm3"])} mm³</b>'
             f'support · {format_duration(w["time_s"], missing=_NONE)} · cost {_num(w["cost"], 2)}</div>']
    if best:
        bc = best["costs"][prof]
        cards.append(f'<div class="card">best: {best["part_count"]} parts<b class="good">'
                     f'{_pct(bc["saving"].get("support_volume_mm3"))} less support</b>'
                     f'{_num(bc["totals"]["support_volume_mm3"])} mm³ · {format_duration(bc["totals"]["time_s"], missing=_NONE)} · '
                     f'cost {_num(bc["totals"]["cost"], 2)}</div>')
    body = [f"<h1>{title}</h1>",
            f'<p class="meta">{html.escape(str(data["input"]))} · {html.escape(data["created"])} · '
            f'profiles: {html.escape(", ".join(data["profiles"]))} · ranked by {html.escape(data["ranked_by"])}</p>',
            f'<div class="cards">{"".join(cards)}</div>',
            f"<h2>Whole vs decompositions ({html.escape(prof)})</h2>", _main_table(data, prof),
            '<p class="note">Cost-model estimates (layer raster + support model, no real slicer). The whole model '
            'uses the orientation with the least support among the candidates; parts are costed as exported '
            '(base down). Filament lengths include support; cost is material only.</p>']
    if len(data["profiles"]) > 1:
        body += ["<h2>Profiles side by side</h2>", _profiles_table(data)]
    body += ["<h2>Support per layer</h2>", _layer_plots(data),
             '<p class="note">Parts printed side by side on one plate: their support is summed per layer.</p>']
    if data.get("gcode"):
        body.append(_gcode_section(data["gcode"]))
    if data.get("verify"):
        body.append(_verify_section(data["verify"]))
    body.append("<h2>Decompositions</h2>")
    body += [_decomposition_block(i, dec, prof, images) for i, dec in enumerate(decs)]
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<title>{title}</title><link rel=\"icon\" href=\"data:,\">"
            f"<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\"><style>{CSS}</style></head>"
            f"<body>{''.join(body)}{_json_block(data)}</body></html>\n")
