"""The regression report: ``report.json`` (every case, its numbers and tolerance),
``report.html`` (a table sortable by any column, error first; per failing case the baseline,
the new image and the signed difference heat map with its key) and the pictures in
``images/``. Written through :func:`app.fileio.atomic_write` (the caller's ResultsFolder
records them)."""

from __future__ import annotations

import html
import json
import math
from pathlib import Path

import numpy as np

from app.analysis.compare import grey
from app.analysis.heatmap import signed_error_map
from app.batch.regress import ERROR, FAIL, MISSING, PASS, CaseOutcome
from app.batch.store import slug
from app.fileio import atomic_write_text
from app.views import write_png

MIN_SHOWN_WIDTH = 320  # px: a thumbnail-sized case is enlarged (nearest) to be seen
STATUS_ORDER = {ERROR: 0, FAIL: 1, MISSING: 2, PASS: 3}


def _nice(x: float) -> float:
    """The smallest of 1, 2, 2.5, 5 × 10ⁿ at or above ``x`` (a heat map's range)."""
    if not x > 0:
        return 1e-3
    e = math.floor(math.log10(x))
    for m in (1, 2, 2.5, 5, 10):
        if m * 10**e >= x * (1 - 1e-9):
            return m * 10**e
    return 10 ** (e + 1)


def _enlarge(img: np.ndarray) -> np.ndarray:
    f = max(1, math.ceil(MIN_SHOWN_WIDTH / img.shape[1]))
    return np.repeat(np.repeat(img, f, axis=0), f, axis=1) if f > 1 else img


def _picture(a: np.ndarray) -> np.ndarray:
    """A case's image as sRGB: AO as grey (as the composite shows it), lit as it is."""
    if a.ndim == 3:
        return np.round(np.clip(a, 0, 1) * 255).astype(np.uint8)
    return grey(a)


def _scalar(a: np.ndarray) -> np.ndarray:
    return a.mean(axis=2) if a.ndim == 3 else a


def case_pictures(folder: Path, case: CaseOutcome) -> dict[str, str]:
    """Write baseline.png, new.png and diff.png of a failing case; their paths in the folder."""
    out = {}
    name = slug(case.id)
    if case.baseline is not None:
        out["baseline"] = f"images/{name}-baseline.png"
        write_png(_enlarge(_picture(case.baseline)), folder / out["baseline"])
    if case.new is not None:
        out["new"] = f"images/{name}-new.png"
        write_png(_enlarge(_picture(case.new)), folder / out["new"])
    if case.new is not None and case.baseline is not None and case.new.shape == case.baseline.shape:
        d_new, d_base = _scalar(case.new), _scalar(case.baseline)
        vmax = _nice(float(np.max(np.abs(d_new - d_base))))
        img = signed_error_map(
            _enlarge(d_new),
            _enlarge(d_base),
            vmax=vmax,
            title="new − baseline",
            ends=("darker", "lighter"),
        )
        out["diff"] = f"images/{name}-diff.png"
        write_png(img, folder / out["diff"])
    return out


def _finite(x):
    return x if isinstance(x, int | float) and math.isfinite(x) else None


def write_report(folder: Path, cases: list[CaseOutcome], meta: dict) -> dict:
    """Write the report into ``folder``; return the JSON document."""
    folder = Path(folder)
    rows = []
    for c in sorted(cases, key=lambda c: (STATUS_ORDER[c.status], -c.metrics.get("rmse", 0))):
        pics = case_pictures(folder, c) if c.status != PASS else {}
        rows.append(
            {
                "id": c.id,
                "unit": c.unit_id,
                "view": c.view,
                "status": c.status,
                "passed": c.passed,
                **{k: _finite(c.metrics.get(k)) for k in ("rmse", "max_abs", "fraction", "signed")},
                "tolerance": c.tolerance.as_dict(),
                "reasons": c.reasons,
                "error": c.error,
                "error_kind": c.metrics.get("kind") if c.status == ERROR else None,
                "images": pics,
                "worker": c.provenance.get("worker"),
                "params": c.provenance.get("params"),
            }
        )
    counts = {s: sum(1 for c in cases if c.status == s) for s in (PASS, FAIL, ERROR, MISSING)}
    doc = {**meta, "summary": {"cases": len(cases), **counts}, "cases": rows}
    atomic_write_text(folder / "report.json", json.dumps(doc, indent=1, allow_nan=False) + "\n")
    atomic_write_text(folder / "report.html", _html(doc))
    return doc


_CSS = """
body{font:14px system-ui,sans-serif;background:#18181c;color:#eee;margin:24px}
h1{font-size:20px;margin:0 0 6px} h2{font-size:16px;margin:28px 0 8px}
.meta{color:#aab;margin-bottom:14px} .meta code{color:#dde}
table{border-collapse:collapse;width:100%} th,td{padding:4px 8px;border-bottom:1px solid #333}
th{cursor:pointer;text-align:left;background:#24242a;position:sticky;top:0}
th:hover{background:#30303a} td.n{text-align:right;font-variant-numeric:tabular-nums}
tr.pass td.s{color:#7c7} tr.fail td.s,tr.error td.s,tr.missing td.s{color:#f77;font-weight:600}
a{color:#8cf} .case{margin:18px 0;padding:10px;background:#202026;border-radius:6px}
.case img{image-rendering:pixelated;margin-right:8px;vertical-align:top}
.fig{display:inline-block;margin-right:6px} .fig div{color:#aab;font-size:12px}
pre{white-space:pre-wrap;color:#fbb;background:#2a1f22;padding:8px;border-radius:4px}
.hidepass tr.pass{display:none} .summary span{margin-right:16px} .bad{color:#f77} .good{color:#7c7}
"""
_JS = """
function sortBy(col, numeric){
  const tb=document.querySelector('#cases tbody');
  const rows=[...tb.rows]; const th=document.querySelectorAll('#cases th')[col];
  const dir=th.dataset.dir==='desc'?'asc':'desc'; th.dataset.dir=dir;
  rows.sort((a,b)=>{let x=a.cells[col].dataset.v,y=b.cells[col].dataset.v;
    if(numeric){x=parseFloat(x);y=parseFloat(y);if(isNaN(x))x=Infinity;if(isNaN(y))y=Infinity;}
    const r=x<y?-1:x>y?1:0; return dir==='asc'?r:-r;});
  rows.forEach(r=>tb.appendChild(r));
}
"""


def _num(x, fmt="{:.4g}") -> str:
    return "" if x is None else fmt.format(x)


def _html(doc: dict) -> str:
    e = html.escape
    s = doc["summary"]
    failing = [r for r in doc["cases"] if r["status"] != PASS]
    head = [
        ("status", False),
        ("case", False),
        ("view", False),
        ("RMSE", True),
        ("max |ΔA|", True),
        ("% over", True),
        ("mean ΔA", True),
        ("tolerance (RMSE / max / % over thr.)", False),
    ]
    ths = "".join(
        f'<th onclick="sortBy({i},{str(n).lower()})">{e(h)}</th>' for i, (h, n) in enumerate(head)
    )
    trs = []
    for r in doc["cases"]:
        t = r["tolerance"]
        link = (
            f'<a href="#{e(slug(r["id"]))}">{e(r["id"])}</a>' if r["status"] != PASS else e(r["id"])
        )
        frac = None if r["fraction"] is None else 100 * r["fraction"]
        cells = [
            (str(STATUS_ORDER[r["status"]]), r["status"].upper(), "s"),
            (r["id"], link, ""),
            (r["view"], e(r["view"]), ""),
            (r["rmse"], _num(r["rmse"]), "n"),
            (r["max_abs"], _num(r["max_abs"]), "n"),
            (frac, _num(frac, "{:.3g}"), "n"),
            (r["signed"], _num(r["signed"], "{:+.3g}"), "n"),
            (
                "",
                f"{t['rmse']:g} / {t['max_abs']:g} / {100 * t['fraction']:g} % > "
                f"{t['threshold']:g}",
                "",
            ),
        ]
        tds = "".join(
            f'<td class="{c}" data-v="{e("" if v is None else str(v))}">{shown}</td>'
            for v, shown, c in cells
        )
        trs.append(f'<tr class="{r["status"]}">{tds}</tr>')
    details = []
    for r in failing:
        figs = "".join(
            f'<div class="fig"><div>{label}</div><img src="{e(r["images"][k])}"></div>'
            for k, label in (
                ("baseline", "baseline"),
                ("new", "new"),
                ("diff", "signed difference (key on the right)"),
            )
            if k in r["images"]
        )
        why = (
            f"<pre>{e(r['error'] or '')}</pre>"
            if r["status"] == ERROR
            else f"<p>{e('; '.join(r['reasons']))}</p>"
        )
        details.append(
            f'<div class="case" id="{e(slug(r["id"]))}"><b>{e(r["status"].upper())}</b> '
            f"<code>{e(r['id'])}</code>{why}{figs}</div>"
        )
    verdict = (
        '<span class="good">every case within tolerance</span>'
        if not failing
        else f'<span class="bad">{len(failing)} case(s) out of tolerance or failed</span>'
    )
    m = doc
    tool = m.get("tool") or {}
    base_hash, new_hash = m.get("baseline_shader_hash", "")[:12], m.get("shader_hash", "")[:12]
    meta = (
        f"manifest <code>{e(str(m.get('manifest')))}</code> · baseline "
        f"<code>{e(str(m.get('baseline')))}</code> (shaders {e(base_hash)})"
        f" · shaders <code>{e(str(m.get('shaders')))}</code> ({e(new_hash)})"
        f"<br>renderer {e(str(m.get('renderer')))} · {e(str(m.get('executor')))} · "
        f"{e(str(tool.get('tool', '')))} {e(str(tool.get('version', '')))} · "
        f"{m.get('rendered', 0)} rendered, {m.get('from_cache', 0)} from the cache"
    )
    return f"""<!doctype html>
<html><head><meta charset="utf-8"><title>aostudio regress: {s["cases"]} cases</title>
<style>{_CSS}</style><script>{_JS}</script></head><body>
<h1>Shader regression report</h1>
<div class="meta">{meta}</div>
<div class="summary"><span>{s["cases"]} cases</span><span class="good">{s["pass"]} pass</span>
<span class="bad">{s["fail"]} fail</span><span class="bad">{s["error"]} error</span>
<span class="bad">{s["missing"]} missing</span> {verdict}</div>
<p class="meta">ΔA = new − baseline (lit: RGB in [0, 1]). Click a column to sort; a failing
case's name leads to its pictures. Red in a heat map: the new image is darker; blue: lighter.
<label><input type="checkbox" onchange="document.body.classList.toggle('hidepass',this.checked)">
hide passing cases</label></p>
<table id="cases"><thead><tr>{ths}</tr></thead><tbody>
{"".join(trs)}
</tbody></table>
<h2>Failing cases</h2>
{"".join(details) or "<p>none</p>"}
</body></html>
"""
