"""``tkc report DIR --html``: one self-contained ``report.html`` for a run, an eval job or a sweep.

Everything is inside the file: images as base64 ``data:`` URIs, plots as inline SVG, the table
sorting as a few lines of inline JavaScript; no CDN, no server, it opens from disk offline.

* a **run folder** (``iterations.jsonl``): the result, a plot of |dP| (estimated), the true offset
  and the estimate's error over iterations against tau, then a card per iteration (current image,
  matches, heatmaps, dP, the action taken, the command or the refusal reason);
* an **eval job** (``summary.json`` with ``kind: eval``): its metrics, the error distribution, the
  worst trials' pictures first, and every trial in a sortable table (worst first);
* a **sweep folder** (``*/summary.json``): the configuration table (sortable), the error
  distribution per configuration, and a section per job (each job also gets its own report.html,
  linked from there).
"""
from __future__ import annotations

import base64
import csv
import html
import json
import math
import os
import sys
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from tkc.errors import InputError

REPORT = "report.html"

CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Roboto,sans-serif;margin:0;background:#f4f5f7;color:#1d232b}
header{background:#1d232b;color:#fff;padding:14px 24px}header h1{margin:0;font-size:20px}
header .sub{color:#b9c2cf;font-size:13px;margin-top:4px}
main{padding:16px 24px;max-width:1500px}
section{background:#fff;border-radius:8px;box-shadow:0 1px 3px rgba(0,0,0,.12);padding:12px 16px;margin:0 0 16px}
h2{font-size:16px;margin:4px 0 10px}h3{font-size:14px;margin:2px 0 8px}
.facts{display:flex;flex-wrap:wrap;gap:8px 20px;font-size:13px}.facts b{color:#55606e;font-weight:600}
.badge{display:inline-block;padding:1px 8px;border-radius:10px;font-size:12px;font-weight:600;color:#fff;background:#6b7684}
.ok,.stop,.converged,.full{background:#1f8f4e}.shift{background:#2f6fdb}.partial,.max_iters{background:#c98a07}
.refused,.error,.fail,.ambiguous{background:#c23b2f}
.cards{display:grid;grid-template-columns:1fr;gap:14px}.cards.jobs{grid-template-columns:repeat(auto-fill,minmax(600px,1fr))}
.card{border:1px solid #dde2e8;border-radius:8px;padding:10px 12px}
.card .imgs{display:flex;flex-wrap:wrap;gap:8px;align-items:flex-start}
figure{margin:0}figcaption{font-size:11px;color:#55606e}
img{max-width:100%;image-rendering:pixelated;border-radius:4px;display:block}
img.cur{width:320px}img.match{width:640px}img.wide{max-width:100%;margin-top:8px}
table{border-collapse:collapse;font-size:12px;font-variant-numeric:tabular-nums}
td,th{border-bottom:1px solid #e3e7ec;padding:3px 8px;text-align:right;white-space:nowrap}
td:first-child,th:first-child{text-align:left}
table.sortable th{cursor:pointer;user-select:none;background:#eef1f5;position:sticky;top:0}
table.sortable th:hover{background:#dfe5ee}th.asc:after{content:" \\25B2"}th.desc:after{content:" \\25BC"}
.kv td{text-align:left}.muted{color:#6b7684}.reason{color:#a3281e;font-size:12px;white-space:normal}
.scroll{max-height:520px;overflow:auto}a{color:#2f6fdb}
"""

# a click on a header sorts its table by that column (numbers numerically, empty cells last)
JS = """
document.querySelectorAll('table.sortable').forEach(function(t){
  t.querySelectorAll('th').forEach(function(th,i){th.addEventListener('click',function(){
    var asc=!th.classList.contains('asc');
    t.querySelectorAll('th').forEach(function(h){h.classList.remove('asc','desc')});
    th.classList.add(asc?'asc':'desc');
    var body=t.tBodies[0],rows=Array.prototype.slice.call(body.rows);
    function key(r){var c=r.cells[i];var s=c?(c.getAttribute('data-v')||c.textContent).trim():'';
      var n=parseFloat(s);return (s!==''&&!isNaN(n)&&isFinite(s))?n:s}
    rows.sort(function(a,b){var x=key(a),y=key(b);
      if(x===''&&y!=='')return 1;if(y===''&&x!=='')return -1;
      var c=(typeof x==='number'&&typeof y==='number')?x-y:String(x).localeCompare(String(y));
      return asc?c:-c});
    rows.forEach(function(r){body.appendChild(r)});
  })})
});
"""

PALETTE = ("#2f6fdb", "#c23b2f", "#1f8f4e", "#c98a07", "#7d3fc2", "#0f8a99", "#6b7684")


# ---- small helpers -------------------------------------------------------------------------------

def esc(x: Any) -> str:
    return html.escape(str(x), quote=True)


def num(v: Any, fmt: str = "{:.3f}") -> str:
    if isinstance(v, bool) or v is None or v == "":
        return "" if v is None or v == "" else str(v)
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    try:
        f = float(v)
    except (TypeError, ValueError):
        return str(v)
    return "" if not math.isfinite(f) else fmt.format(f)


def data_uri(path: Path, max_width: int | None = None, jpeg: bool = False) -> str | None:
    """The image at ``path`` as a ``data:`` URI (optionally shrunk to ``max_width`` / re-encoded as
    JPEG for thumbnails); None when it does not exist."""
    path = Path(path)
    if not path.is_file():
        return None
    raw = path.read_bytes()
    mime = "image/png" if path.suffix.lower() == ".png" else "image/jpeg"
    if max_width or jpeg:
        import cv2

        im = cv2.imdecode(np.frombuffer(raw, np.uint8), cv2.IMREAD_COLOR)
        if im is not None:
            if max_width and im.shape[1] > max_width:
                h = int(round(im.shape[0] * max_width / im.shape[1]))
                im = cv2.resize(im, (max_width, h), interpolation=cv2.INTER_AREA)
            ok, buf = cv2.imencode(".jpg" if jpeg else ".png", im, [cv2.IMWRITE_JPEG_QUALITY, 85] if jpeg else [])
            if ok:
                raw, mime = buf.tobytes(), "image/jpeg" if jpeg else "image/png"
    return f"data:{mime};base64,{base64.b64encode(raw).decode('ascii')}"


_WARNED: set[str] = set()


def warn(msg: str) -> None:
    """One ``tkc report: warning:`` line (once per message)."""
    if msg not in _WARNED:
        _WARNED.add(msg)
        print(f"tkc report: warning: {msg}", file=sys.stderr)


def inside_folder(root: Path, rel: Any, named_in: str = "") -> Path | None:
    """``root / rel`` when ``rel`` (a path read from a record or summary: untrusted) is a relative
    path that, with every link resolved, lies inside ``root``; else None with a warning (the
    report embeds only files of the folder it reports on, never an absolute path or ``..``)."""
    p = Path(str(rel))
    full = Path(root) / p
    try:
        ok = bool(str(rel)) and not p.is_absolute() and ".." not in p.parts and \
            full.resolve().is_relative_to(Path(root).resolve())
    except (OSError, RuntimeError, ValueError):
        ok = False
    if ok:
        return full
    where = f" named in {str(Path(root) / named_in)!r}" if named_in else ""
    warn(f"left out the image {str(rel)!r}{where}: not a file inside {str(root)!r} (only images inside the folder "
         f"are embedded)")
    return None


def href(rel: str) -> str:
    """A link to the relative path ``rel`` that tkc wrote itself: each part URL-quoted behind
    ``./``, so no folder name (``javascript:alert(1)``) can become a scheme."""
    from urllib.parse import quote

    return "./" + "/".join(quote(part, safe="") for part in Path(rel).parts)


def img_tag(root: Path, rel: Any, caption: str = "", cls: str = "", named_in: str = "", **kw: Any) -> str:
    path = inside_folder(root, rel, named_in)
    if path is None:
        return ""
    uri = data_uri(path, **kw)
    if uri is None:
        return ""
    cap = f"<figcaption>{esc(caption)}</figcaption>" if caption else ""
    return f'<figure><img class="{cls}" src="{uri}" alt="{esc(caption or path.name)}">{cap}</figure>'


def badge(text: Any) -> str:
    t = str(text)
    return f'<span class="badge {esc(t.split()[0] if t else "")}">{esc(t)}</span>'


def table_html(rows: Sequence[Mapping[str, Any]], columns: Sequence[str], sortable: bool = True,
               fmt: Mapping[str, str] | None = None, cls: str = "", links: Mapping[str, str] | None = None) -> str:
    fmt = fmt or {}
    head = "".join(f"<th>{esc(c)}</th>" for c in columns)
    body = []
    for r in rows:
        cells = []
        for c in columns:
            v = r.get(c, "")
            text = num(v, fmt.get(c, "{:.3f}")) if not isinstance(v, str) else v
            dv = f' data-v="{esc(v)}"' if isinstance(v, (int, float)) and not isinstance(v, bool) else ""
            if links and c in links and r.get(links[c]):
                cells.append(f'<td{dv}><a href="{esc(r[links[c]])}">{esc(text)}</a></td>')
            else:
                cells.append(f"<td{dv}>{esc(text)}</td>")
        body.append("<tr>" + "".join(cells) + "</tr>")
    return (f'<table class="{"sortable " if sortable else ""}{cls}"><thead><tr>{head}</tr></thead>'
            f'<tbody>{"".join(body)}</tbody></table>')


def page(title: str, subtitle: str, body: str) -> str:
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">"
            f"<title>{esc(title)}</title><style>{CSS}</style></head><body>"
            f"<header><h1>{esc(title)}</h1><div class=\"sub\">{esc(subtitle)}</div></header>"
            f"<main>{body}</main><script>{JS}</script></body></html>\n")


# ---- inline SVG plots ----------------------------------------------------------------------------

def _ticks(lo: float, hi: float, n: int = 5) -> list[float]:
    if not (math.isfinite(lo) and math.isfinite(hi)) or hi <= lo:
        return [lo]
    step = 10 ** math.floor(math.log10((hi - lo) / n))
    for m in (1, 2, 5, 10):
        if (hi - lo) / (step * m) <= n:
            step *= m
            break
    start = math.ceil(lo / step) * step
    return [round(start + k * step, 10) for k in range(int((hi - start) / step + 1e-9) + 1)]


def line_plot(series: Mapping[str, Sequence[tuple[float, float]]], hlines: Mapping[str, float] | None = None,
              xlabel: str = "", ylabel: str = "", width: int = 640, height: int = 260, log_y: bool = False) -> str:
    """Lines with markers (one per series) and dashed horizontal lines, as an inline SVG."""
    hlines = {k: v for k, v in (hlines or {}).items() if v is not None and math.isfinite(v)}
    pts = [(x, y) for s in series.values() for x, y in s if y is not None and math.isfinite(y)]
    if not pts:
        return '<p class="muted">(nothing to plot)</p>'
    xs = [p[0] for p in pts]
    ys = [p[1] for p in pts] + list(hlines.values())
    x0, x1 = min(xs), max(xs)
    if x1 == x0:
        x0, x1 = x0 - 0.5, x1 + 0.5
    y0, y1 = 0.0, max(ys) * 1.08 if max(ys) > 0 else 1.0
    if log_y:
        pos = [y for y in ys if y > 0] or [1.0]
        y0, y1 = math.log10(min(pos)) - 0.1, math.log10(max(pos)) + 0.1
    L, R, T, B = 56, 150, 12, 36
    W, H = width - L - R, height - T - B

    def X(x: float) -> float:
        return L + (x - x0) / (x1 - x0) * W

    def Y(y: float) -> float:
        v = math.log10(max(y, 1e-12)) if log_y else y
        return T + H - (v - y0) / (y1 - y0) * H

    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" font-size="11" '
           f'font-family="system-ui,sans-serif" role="img">',
           f'<rect x="{L}" y="{T}" width="{W}" height="{H}" fill="#fafbfc" stroke="#c9d0d8"/>']
    for t in _ticks(y0, y1):
        yy = T + H - (t - y0) / (y1 - y0) * H
        lab = f"{10 ** t:.3g}" if log_y else f"{t:g}"
        out.append(f'<line x1="{L}" x2="{L + W}" y1="{yy:.1f}" y2="{yy:.1f}" stroke="#e6e9ee"/>'
                   f'<text x="{L - 6}" y="{yy + 4:.1f}" text-anchor="end">{lab}</text>')
    for t in _ticks(x0, x1, 8):
        if abs(t - round(t)) < 1e-9:
            xx = X(t)
            out.append(f'<text x="{xx:.1f}" y="{T + H + 14}" text-anchor="middle">{int(round(t))}</text>')
    out.append(f'<text x="{L + W / 2}" y="{height - 4}" text-anchor="middle">{esc(xlabel)}</text>')
    out.append(f'<text transform="translate(12,{T + H / 2}) rotate(-90)" text-anchor="middle">{esc(ylabel)}</text>')
    legend = []
    for k, (name, y) in enumerate(hlines.items()):
        yy = Y(y)
        out.append(f'<line x1="{L}" x2="{L + W}" y1="{yy:.1f}" y2="{yy:.1f}" stroke="#6b7684" stroke-dasharray="5,4"/>')
        legend.append((name, "#6b7684", True))
    for k, (name, s) in enumerate(series.items()):
        col = PALETTE[k % len(PALETTE)]
        good = [(x, y) for x, y in s if y is not None and math.isfinite(y)]
        if not good:
            continue
        d = " ".join(f"{X(x):.1f},{Y(y):.1f}" for x, y in good)
        out.append(f'<polyline points="{d}" fill="none" stroke="{col}" stroke-width="2"/>')
        for x, y in good:
            out.append(f'<circle cx="{X(x):.1f}" cy="{Y(y):.1f}" r="3.5" fill="{col}"><title>{esc(name)}: {y:.4g}</title></circle>')
        legend.append((name, col, False))
    for k, (name, col, dashed) in enumerate(legend):
        ly = T + 10 + 16 * k
        dash = ' stroke-dasharray="5,4"' if dashed else ""
        out.append(f'<line x1="{L + W + 10}" x2="{L + W + 30}" y1="{ly}" y2="{ly}" stroke="{col}" stroke-width="2"{dash}/>'
                   f'<text x="{L + W + 34}" y="{ly + 4}">{esc(name)}</text>')
    out.append("</svg>")
    return "".join(out)


def distribution_plot(dists: Mapping[str, Sequence[float]], xlabel: str, threshold: float | None = None,
                      width: int = 760) -> str:
    """A box (quartiles, median) with every value as a dot, one row per label, as an inline SVG."""
    data = {k: np.asarray([v for v in vals if v is not None and math.isfinite(v)], float) for k, vals in dists.items()}
    data = {k: v for k, v in data.items() if v.size}
    if not data:
        return '<p class="muted">(no errors to plot)</p>'
    lab_w = min(320, 12 + 6.4 * max(len(k) for k in data))
    L, R, T, B, rh = lab_w, 20, 10, 34, 26
    W, H = width - L - R, rh * len(data)
    hi = max(float(v.max()) for v in data.values())
    if threshold is not None and math.isfinite(threshold):
        hi = max(hi, threshold)
    hi = hi * 1.05 if hi > 0 else 1.0

    def X(x: float) -> float:
        return L + x / hi * W

    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{H + T + B}" font-size="11" '
           f'font-family="system-ui,sans-serif" role="img">']
    for t in _ticks(0, hi, 8):
        out.append(f'<line x1="{X(t):.1f}" x2="{X(t):.1f}" y1="{T}" y2="{T + H}" stroke="#e6e9ee"/>'
                   f'<text x="{X(t):.1f}" y="{T + H + 14}" text-anchor="middle">{t:g}</text>')
    rng = np.random.default_rng(0)
    for i, (name, v) in enumerate(data.items()):
        cy = T + rh * i + rh / 2
        q1, med, q3 = np.percentile(v, [25, 50, 75])
        out.append(f'<text x="{L - 6}" y="{cy + 4:.1f}" text-anchor="end">{esc(name)}</text>')
        out.append(f'<line x1="{X(v.min()):.1f}" x2="{X(v.max()):.1f}" y1="{cy:.1f}" y2="{cy:.1f}" stroke="#9aa4b1"/>')
        out.append(f'<rect x="{X(q1):.1f}" y="{cy - 8:.1f}" width="{max(1.0, X(q3) - X(q1)):.1f}" height="16" '
                   f'fill="#dbe6fb" stroke="#2f6fdb"/>')
        out.append(f'<line x1="{X(med):.1f}" x2="{X(med):.1f}" y1="{cy - 8:.1f}" y2="{cy + 8:.1f}" stroke="#1d232b" stroke-width="2"/>')
        for x in v:
            out.append(f'<circle cx="{X(x):.1f}" cy="{cy + rng.uniform(-5, 5):.1f}" r="2" fill="#2f6fdb" fill-opacity="0.55"/>')
        out.append(f'<title>{esc(name)}: median {med:.3f}, n={v.size}</title>')
    if threshold is not None and math.isfinite(threshold):
        out.append(f'<line x1="{X(threshold):.1f}" x2="{X(threshold):.1f}" y1="{T}" y2="{T + H}" stroke="#c23b2f" '
                   f'stroke-dasharray="5,4"/><text x="{X(threshold) + 3:.1f}" y="{T + 10}" fill="#c23b2f">{threshold:g}</text>')
    out.append(f'<text x="{L + W / 2}" y="{H + T + B - 4}" text-anchor="middle">{esc(xlabel)}</text></svg>')
    return "".join(out)


# ---- reading folders -----------------------------------------------------------------------------

def _json(path: Path) -> dict[str, Any]:
    try:
        s = json.loads(Path(path).read_text())
        return s if isinstance(s, dict) else {}
    except (OSError, ValueError):
        return {}


def read_records(run_dir: Path) -> list[dict[str, Any]]:
    out = []
    p = Path(run_dir) / "iterations.jsonl"
    if p.is_file():
        for line in p.read_text().splitlines():
            try:
                out.append(json.loads(line))
            except ValueError:  # a crash mid-line: keep what is readable
                continue
    return out


def _config_value(run_dir: Path, dotted: str) -> Any:
    p = Path(run_dir) / "config.yaml"
    if not p.is_file():
        return None
    try:
        from omegaconf import OmegaConf

        return OmegaConf.select(OmegaConf.load(p), dotted, default=None)
    except Exception:
        return None


def _norm(d: Any) -> float | None:
    if isinstance(d, Mapping) and d.get("x_mm") is not None:
        return math.hypot(float(d["x_mm"]), float(d.get("z_mm", 0.0)))
    return None


def _pose(d: Any) -> str:
    if not isinstance(d, Mapping):
        return ""
    return f"({float(d.get('x_mm', 0)):+.3f} mm, {float(d.get('z_mm', 0)):+.3f} mm, {float(d.get('theta_deg', 0)):+.2f}°)"


def kind_of(d: Path) -> str:
    """``run``, ``eval`` or ``sweep`` (a folder with job folders below it)."""
    d = Path(d)
    if (d / "iterations.jsonl").is_file():
        return "run"
    s = _json(d / "summary.json")
    if s.get("kind") == "eval":
        return "eval"
    if s and "iterations" in s:
        return "run"
    if any(p.parent != d for p in d.rglob("summary.json")):
        return "sweep"
    raise InputError(f"{str(d)!r} holds no run (iterations.jsonl), eval job or sweep (*/summary.json); give a run "
                     f"folder such as runs/DATE/TIME_TASK or a sweep folder such as multirun/DATE/TIME")


# ---- a run ---------------------------------------------------------------------------------------

def _facts(pairs: Iterable[tuple[str, Any]]) -> str:
    return '<div class="facts">' + "".join(f"<span><b>{esc(k)}</b> {v}</span>" for k, v in pairs if v not in (None, "")) + "</div>"


def _choices(s: Mapping[str, Any]) -> str:
    ch = s.get("choices") or {}
    return " ".join(f"{k}={v}" for k, v in ch.items() if k in ("task", "descriptor", "correspondence", "solver", "sensor", "robot"))


def _inlier_count(r: Mapping[str, Any]) -> str:
    for key in ("inliers", "used"):
        m = r.get(key)
        if isinstance(m, list) and m and all(isinstance(x, bool) for x in m):
            return f"{sum(m)}/{len(m)}"
    v = r.get("valid")
    return f"{sum(v)}/{len(v)} valid" if isinstance(v, list) and v else ""


def run_body(run_dir: Path, heading: bool = True) -> tuple[str, str, str]:
    """``(title, subtitle, body)`` of a run folder's report."""
    from tkc.console import contact_text
    run_dir = Path(run_dir)
    s = _json(run_dir / "summary.json")
    recs = read_records(run_dir)
    if recs and not (run_dir / "summary.json").exists():  # killed (SIGKILL) or still running: said, never written
        from tkc.eval.table import killed_summary

        s = killed_summary(run_dir)
    tau = _config_value(run_dir, "loop.tau_mm")
    status = s.get("status", "unknown" if recs else "no iterations")
    title = f"tkc run: {(s.get('choices') or {}).get('task', '') or run_dir.name} — {status}"
    subtitle = f"{run_dir.resolve()}  ·  {_choices(s)}"
    parts = []
    facts = [("status", badge(status)), ("success", esc(s.get("success", ""))), ("iterations", esc(s.get("iterations", len(recs)))),
             ("start offset (true)", f"{float(s['initial_error_mm']):.3f} mm" if isinstance(s.get("initial_error_mm"), (int, float)) else ""),
             ("final offset (true)", f"{float(s['final_error_mm']):.3f} mm / {float(s.get('final_error_deg', 0)):.2f}°"
              if isinstance(s.get("final_error_mm"), (int, float)) else ""),
             ("tau", f"{float(tau):g} mm" if isinstance(tau, (int, float)) else ""),
             ("wall", f"{float(s['wall_s']):.1f} s" if isinstance(s.get("wall_s"), (int, float)) else ""),
             ("gel at the demonstration", esc(contact_text(s.get("demo_contact")).removeprefix(" | "))),
             ("overrides", esc(" ".join(s.get("overrides") or [])))]
    reason = s.get("error") or s.get("reason")
    body = _facts(facts) + (f'<p class="reason">{esc(reason)}</p>' if reason else "")
    if (run_dir / "recording.rrd").is_file():
        body += f'<p class="muted">rerun recording: <code>rerun {esc(run_dir / "recording.rrd")}</code></p>'
    goal = img_tag(run_dir, "demo/goal.png", "goal (demonstration)", cls="cur")
    plot = line_plot({
        "|dP| estimated": [(r.get("iteration", i), _norm(r.get("displacement"))) for i, r in enumerate(recs)],
        "|dP| true": [(r.get("iteration", i), _norm(r.get("true_offset"))) for i, r in enumerate(recs)],
        "estimate error": [(r.get("iteration", i), r.get("estimate_error_mm")) for i, r in enumerate(recs)],
    }, {"tau": float(tau)} if isinstance(tau, (int, float)) else None, xlabel="iteration", ylabel="mm")
    parts.append(f'<section id="summary"><h2>Result</h2>{body}<div class="card imgs" style="border:0;padding:0;'
                 f'display:flex;gap:16px;flex-wrap:wrap;margin-top:10px">{goal}<figure>{plot}<figcaption>|dP| per '
                 f'iteration (estimated; true and the estimate\'s error in simulation) against tau</figcaption></figure>'
                 f'</div></section>')
    cards = []
    for i, r in enumerate(recs):
        it = int(r.get("iteration", i))
        action = str(r.get("action", ""))
        step = str(r.get("kind", "") or "")
        rows = [("dP (estimated)", _pose(r.get("displacement")) + (f" |dP| = {_norm(r.get('displacement')):.3f} mm"
                                                                   if _norm(r.get("displacement")) is not None else "")),
                ("dP (true)", _pose(r.get("true_offset")) if r.get("true_offset") else ""),
                ("estimate error", f"{float(r['estimate_error_mm']):.3f} mm / {float(r.get('estimate_error_deg', 0)):.2f}°"
                 if isinstance(r.get("estimate_error_mm"), (int, float)) else ""),
                ("pairs kept", _inlier_count(r)),
                ("residual", f"{float(r['residual_mm']):.3f} mm" if isinstance(r.get("residual_mm"), (int, float)) else ""),
                ("scores", " ".join(f"{float(x):.2f}" for x in r.get("scores", []) or [])),
                ("gel", contact_text(r).removeprefix(" | ")),
                ("gel (true)", f"press {float(r['true_press_depth_mm']):.3f} mm, tilt x {float(r.get('true_tilt_x_deg', 0)):+.1f} "
                 f"z {float(r.get('true_tilt_z_deg', 0)):+.1f} deg" if isinstance(r.get("true_press_depth_mm"), (int, float)) else ""),
                ("command sent", _pose(r.get("command_sent")) if r.get("command_sent") else ""),
                ("timings", ", ".join(f"{k} {float(v) * 1000:.0f} ms" for k, v in (r.get("timings_s") or {}).items()))]
        kv = "".join(f"<tr><td><b>{esc(k)}</b></td><td>{esc(v)}</td></tr>" for k, v in rows if v)
        why = r.get("reason") or (s.get("reason") if action == "refused" and i == len(recs) - 1 else "")
        imgs = (img_tag(run_dir, r.get("image", f"images/iter_{it:03d}.png"), "current", cls="cur",
                        named_in="iterations.jsonl")
                + img_tag(run_dir, r.get("matches_figure", f"matches/iter_{it:03d}.png"),
                          "matches: goal | current, coloured by score (grey: rejected)", cls="match",
                          named_in="iterations.jsonl", jpeg=True)
                + f'<table class="kv">{kv}</table>')
        heat = img_tag(run_dir, f"heatmaps/iter_{it:03d}.png", "each keypoint's similarity over the current image",
                       cls="wide", max_width=1920, jpeg=True)
        cards.append(f'<div class="card" id="iter-{it}"><h3>iteration {it} {badge(action or "?")} '
                     f'{badge(step) if step and step != "full" else ""}</h3>'
                     f'{f"<p class=reason>{esc(why)}</p>" if why and action == "refused" else ""}'
                     f'<div class="imgs">{imgs}</div>{heat}</div>')
    parts.append(f'<section id="iterations"><h2>Iterations ({len(recs)})</h2><div class="cards">{"".join(cards)}</div></section>')
    return title, subtitle, "".join(parts)


# ---- an eval job ---------------------------------------------------------------------------------

def read_predictions(job: Path) -> list[dict[str, Any]]:
    p = Path(job) / "predictions.csv"
    if not p.is_file():
        return []
    out = []
    with p.open(newline="") as f:
        for r in csv.DictReader(f):
            row: dict[str, Any] = {}
            for k, v in r.items():
                try:
                    row[k] = int(v) if v.lstrip("-").isdigit() else float(v)
                except (ValueError, AttributeError):
                    row[k] = v
            out.append(row)
    return out


TRIAL_COLUMNS = ("trial", "error_mm", "error_deg", "true_x_mm", "true_z_mm", "true_theta_deg", "x_mm", "z_mm",
                 "theta_deg", "residual_mm", "used", "confident", "kind", "visible", "min_score")


def eval_body(job: Path, worst: int = 6) -> tuple[str, str, str]:
    job = Path(job)
    s = _json(job / "summary.json")
    preds = sorted(read_predictions(job), key=lambda r: -float(r.get("error_mm", 0) or 0))
    label = "/".join(str((s.get("choices") or {}).get(g, "")) for g in ("descriptor", "correspondence", "solver"))
    title = f"tkc eval: {s.get('dataset_task', '')} {label}"
    subtitle = f"{job.resolve()}  ·  dataset {s.get('dataset', '')}"
    facts = [("status", badge(s.get("status", "?"))), ("trials", esc(s.get("n", len(preds)))),
             ("d_error (eq. 1)", f"{num(s.get('d_error_mm'))} ± {num(s.get('d_error_std_mm'))} mm"),
             ("median", f"{num(s.get('median_mm'))} mm"), ("p95", f"{num(s.get('p95_mm'))} mm"),
             ("max", f"{num(s.get('max_mm'))} mm"), ("angle", f"{num(s.get('angle_error_deg'), '{:.2f}')}°"),
             ("gross", f"{100 * float(s.get('gross_failure_rate') or 0):.1f}% (> {num(s.get('gross_mm'), '{:g}')} mm)"),
             ("cache", esc(s.get("cache", "")))]
    parts = [f'<section id="summary"><h2>Result</h2>{_facts(facts)}'
             + (f'<p class="reason">{esc(s["error"])}</p>' if s.get("error") else "")
             + distribution_plot({label or "errors": [r.get("error_mm") for r in preds]}, "eq. (1) error per trial (mm)",
                                 float(s["gross_mm"]) if isinstance(s.get("gross_mm"), (int, float)) else None)
             + "</section>"]
    err_of = {int(r["trial"]): float(r.get("error_mm", math.nan)) for r in preds if isinstance(r.get("trial"), int)}
    figs = []
    for rel in s.get("figures") or []:
        if not str(rel).endswith("_matches.png"):
            continue
        try:
            trial = int(Path(rel).name.split("_")[1])
        except (IndexError, ValueError):
            continue
        figs.append((err_of.get(trial, math.nan), trial, rel))
    figs.sort(key=lambda t: -t[0] if math.isfinite(t[0]) else math.inf)
    cards = []
    for e, trial, rel in figs[:worst]:
        hm = str(rel).replace("_matches.png", "_heatmaps.png")
        cards.append(f'<div class="card"><h3>trial {trial} — error {e:.3f} mm</h3><div class="imgs">'
                     + img_tag(job, rel, "matches (white crosses: the true locations)", cls="wide",
                               named_in="summary.json", jpeg=True)
                     + img_tag(job, hm, "heatmaps", cls="wide", max_width=1920, named_in="summary.json", jpeg=True) + "</div></div>")
    if cards:
        parts.append(f'<section id="worst"><h2>Worst trials first (of those drawn into figures/)</h2>'
                     f'<div class="cards">{"".join(cards)}</div></section>')
    cols = [c for c in TRIAL_COLUMNS if any(c in r for r in preds)]
    if preds:
        parts.append(f'<section id="trials"><h2>Trials (sorted by error; click a column to sort)</h2>'
                     f'<div class="scroll">{table_html(preds, cols)}</div></section>')
    return title, subtitle, "".join(parts)


# ---- a sweep -------------------------------------------------------------------------------------

def sweep_body(sweep: Path, job_reports: bool = True) -> tuple[str, str, str]:
    from tkc.eval.table import EVAL_COLUMNS, RUN_COLUMNS, _key_columns, configurations, job_rows

    sweep = Path(sweep)
    rows = job_rows([sweep])
    if not rows:
        raise InputError(f"no job folders with summary.json below {str(sweep)!r}; run a sweep first (tkc run -m / tkc eval -m)")
    parts = []
    kinds = list(dict.fromkeys(r["kind"] for r in rows))
    for kind in kinds:
        krows = [r for r in rows if r["kind"] == kind]
        table, dists = configurations(krows)
        key_cols = _key_columns(krows)
        metric_cols = [*EVAL_COLUMNS, "gross_mm", "jobs", "failed"] if kind == "eval" else list(RUN_COLUMNS)
        cols = [*key_cols, *[c for c in metric_cols if any(c in t for t in table)]]
        what = "offline accuracy (tkc eval), trials pooled over jobs" if kind == "eval" else "closed loop (tkc run), over seeds"
        thr = table[0].get("gross_mm") if kind == "eval" and table else None
        parts.append(f'<section id="table-{kind}"><h2>Configurations: {esc(what)}</h2>'
                     f'<p class="muted">{len(table)} configurations from {len(krows)} jobs; click a column to sort.</p>'
                     f'{table_html(table, cols)}'
                     f'<h3 style="margin-top:14px">Error distribution per configuration</h3>'
                     + distribution_plot(dists, "eq. (1) error per trial (mm)" if kind == "eval" else "final true error per seed (mm)",
                                         thr if isinstance(thr, float) else None)
                     + "</section>")
    # a row per job, then a section per job
    job_cols = ["job", "kind", *[c for c in ("task", "descriptor", "correspondence", "solver") if any(r.get(c) for r in rows)],
                "seed", "status", "success", "iterations", "final_error_mm", "d_error_mm", "max_mm", "wall_s"]
    job_cols = [c for c in job_cols if any(r.get(c) not in ("", None) for r in rows)]
    for r in rows:
        r["_anchor"] = "#job-" + href(r["job"])[2:]  # URL-quoted (the id below is matched decoded)
    parts.append(f'<section id="jobs"><h2>Jobs ({len(rows)})</h2>{table_html(rows, job_cols, links={"job": "_anchor"})}</section>')
    secs = []
    for r in rows:
        jd = Path(r["_dir"])
        s = r["_summary"]
        link = ""
        if job_reports:
            try:
                write_report(jd)
                rel = Path(os.path.relpath(jd, sweep)).as_posix()
                link = f' <a href="{esc(href(f"{rel}/{REPORT}"))}">full report</a>'
            except (InputError, ValueError, OSError):
                link = ""
        if r["kind"] == "eval":
            preds = sorted(read_predictions(jd), key=lambda p: -float(p.get("error_mm", 0) or 0))
            fig = ""
            err_of = {int(p["trial"]): float(p["error_mm"]) for p in preds if isinstance(p.get("trial"), int)}
            cand = []
            for rel in s.get("figures") or []:
                if str(rel).endswith("_matches.png"):
                    try:
                        t = int(Path(rel).name.split("_")[1])
                    except (IndexError, ValueError):
                        continue
                    cand.append((-err_of.get(t, -math.inf), t, rel))
            if cand:
                _, t, rel = sorted(cand)[0]
                fig = img_tag(jd, rel, named_in="summary.json", caption=f"worst drawn trial {t} ({err_of.get(t, math.nan):.3f} mm)", max_width=640, jpeg=True)
            facts = [("status", badge(s.get("status", "?"))), ("d_error", f"{num(s.get('d_error_mm'))} mm"),
                     ("max", f"{num(s.get('max_mm'))} mm"), ("n", esc(s.get("n", "")))]
        else:
            recs = read_records(jd)
            last = recs[-1] if recs else {}
            it = last.get("iteration", len(recs) - 1)
            fig = img_tag(jd, last.get("matches_figure", f"matches/iter_{it:03d}.png"), named_in="iterations.jsonl", caption=
                          f"last iteration ({it}): matches", max_width=640, jpeg=True) if recs else ""
            facts = [("status", badge(s.get("status", "?"))), ("success", esc(s.get("success", ""))),
                     ("iterations", esc(s.get("iterations", ""))),
                     ("final offset", f"{num(s.get('final_error_mm'))} mm" if s.get("final_error_mm") not in (None, "") else "")]
        reason = s.get("error") or s.get("reason")
        secs.append(f'<div class="card" id="job-{esc(r["job"])}"><h3>job {esc(r["job"])}: {esc(r.get("overrides", ""))}{link}</h3>'
                    f'{_facts(facts)}{f"<p class=reason>{esc(reason)}</p>" if reason else ""}<div class="imgs">{fig}</div></div>')
    parts.append(f'<section id="job-sections"><h2>Each job</h2><div class="cards jobs">{"".join(secs)}</div></section>')
    title = f"tkc sweep: {sweep.name} — {len(rows)} jobs"
    return title, str(sweep.resolve()), "".join(parts)


# ---- entry ---------------------------------------------------------------------------------------

def render(d: str | Path) -> str:
    """The report of folder ``d`` (run, eval job or sweep) as an HTML string."""
    d = Path(d)
    k = kind_of(d)
    title, sub, body = run_body(d) if k == "run" else eval_body(d) if k == "eval" else sweep_body(d)
    return page(title, sub, body)


def write_report(d: str | Path, out: str | Path | None = None) -> Path:
    """Write ``report.html`` into ``d`` (or to ``out``); returns its path."""
    d = Path(d)
    if not d.is_dir():
        raise InputError(f"{str(d)!r} is not a folder; give a run folder (runs/DATE/TIME_TASK) or a sweep folder")
    text = render(d)
    path = Path(out) if out else d / REPORT
    from tkc.fsutil import atomic_write_text

    atomic_write_text(path, text)  # a unique temporary name, removed on failure; a link at path replaced
    return path
