"""``tkc report DIR --html``: one self-contained ``report.html`` for a run, an eval job or a sweep.

Everything is inside the file: images as base64 ``data:`` URIs, plots as inline SVG
(:mod:`tkc.report_plots`, matplotlib), the table sorting as a few lines of inline JavaScript; no
CDN, no server, it opens from disk offline. The pages are jinja2 templates
(``tkc/templates/report/``, autoescaping on); this module only prepares their data from the typed
records (:mod:`tkc.records`): a damaged record is left out with one warning and the rest renders.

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
import math
import os
import sys
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from tkc.console import contact_text
from tkc.errors import InputError
from tkc.eval.table import EVAL_COLUMNS, RUN_COLUMNS, _key_columns, configurations, job_rows, killed_summary, skipped_jobs
from tkc.fsutil import atomic_write_text
from tkc.records import (EvalSummary, IterationRecord, RunSummary, Summary, TrialRecord, pose_norm, read_iterations,
                         read_summary, read_trials)
from tkc.report_plots import distribution_plot, line_plot

REPORT = "report.html"


# ---- small helpers -------------------------------------------------------------------------------

def num(v: Any, fmt: str = "{:.3f}") -> str:
    """A table cell's text: numbers formatted, None and non-finite numbers empty."""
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


def image(root: Path, rel: Any, caption: str = "", cls: str = "", named_in: str = "", **kw: Any) -> dict[str, str] | None:
    """A figure for the templates (``uri``, ``caption``, ``alt``, ``cls``), or None when the file
    is missing or not inside ``root``."""
    path = inside_folder(root, rel, named_in)
    uri = data_uri(path, **kw) if path is not None else None
    if uri is None:
        return None
    return {"uri": uri, "caption": caption, "alt": caption or path.name, "cls": cls}


def table(rows: Sequence[Mapping[str, Any]], columns: Sequence[str], fmt: Mapping[str, str] | None = None,
          links: Mapping[str, str] | None = None) -> dict[str, Any]:
    """A table for the templates: each cell's text, its sort value (numbers) and its link."""
    fmt = fmt or {}
    out = []
    for r in rows:
        cells = []
        for c in columns:
            v = r.get(c, "")
            text = num(v, fmt.get(c, "{:.3f}")) if not isinstance(v, str) else v
            sort = v if isinstance(v, (int, float)) and not isinstance(v, bool) else None
            link = r.get(links[c]) if links and c in links else None
            cells.append({"text": text, "v": sort, "href": link or None})
        out.append(cells)
    return {"columns": list(columns), "rows": out, "cls": ""}


def _environment():
    import jinja2

    return jinja2.Environment(loader=jinja2.PackageLoader("tkc", "templates"), autoescape=True,
                              undefined=jinja2.StrictUndefined, keep_trailing_newline=True)


def page(template: str, **context: Any) -> str:
    """The report page ``template`` (``run``, ``eval``, ``sweep``) rendered with ``context``."""
    return _environment().get_template(f"report/{template}.html.j2").render(**context).rstrip("\n") + "\n"


# ---- reading folders -----------------------------------------------------------------------------

def read_records(run_dir: Path) -> list[IterationRecord]:
    """The readable records of a run folder (a damaged line is left out with one warning)."""
    return read_iterations(Path(run_dir) / "iterations.jsonl", warn=warn)


def _summary(d: Path) -> Summary | None:
    return read_summary(Path(d) / "summary.json", warn=warn)


def _trials(job: Path) -> list[TrialRecord]:
    """The readable rows of an eval job's predictions.csv, worst error first."""
    p = Path(job) / "predictions.csv"
    rows = read_trials(p, warn=warn) if p.is_file() else []
    return sorted(rows, key=lambda r: -(r.error_mm if r.error_mm is not None and math.isfinite(r.error_mm) else 0.0))


def _config_value(run_dir: Path, dotted: str) -> Any:
    p = Path(run_dir) / "config.yaml"
    if not p.is_file():
        return None
    try:
        from omegaconf import OmegaConf

        return OmegaConf.select(OmegaConf.load(p), dotted, default=None)
    except Exception:
        return None


def _pose(d: Mapping[str, Any] | None) -> str:
    if not d:
        return ""

    def f(k: str, fmt: str) -> str:
        v = d.get(k)
        return fmt.format(float(v)) if isinstance(v, (int, float)) else "?"
    return f"({f('x_mm', '{:+.3f}')} mm, {f('z_mm', '{:+.3f}')} mm, {f('theta_deg', '{:+.2f}')}°)"


def _is_num(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def kind_of(d: Path) -> str:
    """``run``, ``eval`` or ``sweep`` (a folder with job folders below it)."""
    d = Path(d)
    if (d / "iterations.jsonl").is_file():
        return "run"
    s = read_summary(d / "summary.json", warn=warn)
    if isinstance(s, EvalSummary):
        return "eval"
    if isinstance(s, RunSummary) and s.iterations is not None:
        return "run"
    if any(p.parent != d for p in d.rglob("summary.json")):
        return "sweep"
    raise InputError(f"{str(d)!r} holds no run (iterations.jsonl), eval job or sweep (*/summary.json); give a run "
                     f"folder such as runs/DATE/TIME_TASK or a sweep folder such as multirun/DATE/TIME")


def _choices(s: Summary) -> str:
    ch = s.choices or {}
    return " ".join(f"{k}={v}" for k, v in ch.items() if k in ("task", "descriptor", "correspondence", "solver", "sensor", "robot"))


def _kept(r: IterationRecord) -> str:
    k = r.kept()
    if k is not None:
        return f"{k[0]}/{k[1]}"
    return f"{sum(r.valid)}/{len(r.valid)} valid" if r.valid else ""


# ---- a run ---------------------------------------------------------------------------------------

def run_context(run_dir: Path) -> dict[str, Any]:
    """The data of a run folder's report."""
    run_dir = Path(run_dir)
    s = _summary(run_dir)
    recs = read_records(run_dir)
    if s is None and recs and not (run_dir / "summary.json").exists():  # killed (SIGKILL) or still running
        s = killed_summary(run_dir)
    s = s if isinstance(s, RunSummary) else RunSummary()
    tau = _config_value(run_dir, "loop.tau_mm")
    tau = float(tau) if _is_num(tau) else None
    status = s.status.value if s.status else ("unknown" if recs else "no iterations")
    facts = [("status", status), ("success", "" if s.success is None else str(s.success)),
             ("iterations", str(s.iterations if s.iterations is not None else len(recs))),
             ("start offset (true)", f"{s.initial_error_mm:.3f} mm" if _is_num(s.initial_error_mm) else ""),
             ("final offset (true)", f"{s.final_error_mm:.3f} mm / {float(s.final_error_deg or 0):.2f}°"
              if _is_num(s.final_error_mm) else ""),
             ("tau", f"{tau:g} mm" if tau is not None else ""),
             ("wall", f"{s.wall_s:.1f} s" if _is_num(s.wall_s) else ""),
             ("gel at the demonstration", contact_text(s.get("demo_contact")).removeprefix(" | ")),
             ("overrides", " ".join(s.overrides or []))]
    its = [(r.iteration if r.iteration is not None else i) for i, r in enumerate(recs)]
    plot = line_plot({
        "|dP| estimated": [(it, r.dp_norm_mm) for it, r in zip(its, recs)],
        "|dP| true": [(it, pose_norm(r.true_offset)) for it, r in zip(its, recs)],
        "estimate error": [(it, r.estimate_error_mm) for it, r in zip(its, recs)],
    }, {"tau": tau}, xlabel="iteration", ylabel="mm")
    cards = []
    for i, (it, r) in enumerate(zip(its, recs)):
        action = r.action.value if r.action else ""
        step = r.kind.value if r.kind else ""
        norm = r.dp_norm_mm
        rows = [("dP (estimated)", _pose(r.displacement) + (f" |dP| = {norm:.3f} mm" if norm is not None else "")),
                ("dP (true)", _pose(r.true_offset)),
                ("estimate error", f"{r.estimate_error_mm:.3f} mm / {float(r.estimate_error_deg or 0):.2f}°"
                 if _is_num(r.estimate_error_mm) else ""),
                ("pairs kept", _kept(r)),
                ("residual", f"{r.residual_mm:.3f} mm" if _is_num(r.residual_mm) else ""),
                ("scores", " ".join(f"{float(x):.2f}" for x in r.scores or [] if _is_num(x))),
                ("gel", contact_text(r.to_json()).removeprefix(" | ")),
                ("gel (true)", f"press {float(r.get('true_press_depth_mm')):.3f} mm, tilt x "
                 f"{float(r.get('true_tilt_x_deg', 0)):+.1f} z {float(r.get('true_tilt_z_deg', 0)):+.1f} deg"
                 if _is_num(r.get("true_press_depth_mm")) and _is_num(r.get("true_tilt_x_deg", 0))
                 and _is_num(r.get("true_tilt_z_deg", 0)) else ""),
                ("command sent", _pose(r.command_sent)),
                ("timings", ", ".join(f"{k} {float(v) * 1000:.0f} ms" for k, v in (r.timings_s or {}).items() if _is_num(v)))]
        why = r.reason or (s.reason if action == "refused" and i == len(recs) - 1 else "")
        cards.append({
            "iteration": it, "action": action, "step": step, "rows": rows,
            "why": why if action == "refused" else "",
            "current": image(run_dir, r.image or f"images/iter_{it:03d}.png", "current", cls="cur",
                             named_in="iterations.jsonl"),
            "matches": image(run_dir, r.matches_figure or f"matches/iter_{it:03d}.png",
                             "matches: goal | current, coloured by score (grey: rejected)", cls="match",
                             named_in="iterations.jsonl", jpeg=True),
            "heatmaps": image(run_dir, f"heatmaps/iter_{it:03d}.png", "each keypoint's similarity over the current image",
                              cls="wide", max_width=1920, jpeg=True)})
    task = (s.choices or {}).get("task", "") or run_dir.name
    return {"title": f"tkc run: {task} — {status}", "subtitle": f"{run_dir.resolve()}  ·  {_choices(s)}",
            "facts": facts, "reason": s.error or s.reason or "",
            "recording": str(run_dir / "recording.rrd") if (run_dir / "recording.rrd").is_file() else "",
            "goal": image(run_dir, "demo/goal.png", "goal (demonstration)", cls="cur"), "plot": plot, "cards": cards}


# ---- an eval job ---------------------------------------------------------------------------------

TRIAL_COLUMNS = ("trial", "error_mm", "error_deg", "true_x_mm", "true_z_mm", "true_theta_deg", "x_mm", "z_mm",
                 "theta_deg", "residual_mm", "used", "confident", "kind", "visible", "min_score")


def _drawn(s: EvalSummary, err_of: Mapping[int, float]) -> list[tuple[float, int, str]]:
    """``(error, trial, figure)`` of every trial drawn into figures/, worst first."""
    figs = []
    for rel in s.figures or []:
        if not str(rel).endswith("_matches.png"):
            continue
        try:
            trial = int(Path(rel).name.split("_")[1])
        except (IndexError, ValueError):
            continue
        figs.append((err_of.get(trial, math.nan), trial, rel))
    figs.sort(key=lambda t: -t[0] if math.isfinite(t[0]) else math.inf)
    return figs


def _errors(preds: Sequence[TrialRecord]) -> dict[int, float]:
    return {p.trial: float(p.error_mm) if p.error_mm is not None else math.nan for p in preds}


def eval_context(job: Path, worst: int = 6) -> dict[str, Any]:
    """The data of an eval job's report."""
    job = Path(job)
    s = _summary(job)
    s = s if isinstance(s, EvalSummary) else EvalSummary()
    preds = _trials(job)
    label = "/".join(str((s.choices or {}).get(g, "")) for g in ("descriptor", "correspondence", "solver"))
    facts = [("status", s.status.value if s.status else "?"), ("trials", str(s.n if s.n is not None else len(preds))),
             ("d_error (eq. 1)", f"{num(s.d_error_mm)} ± {num(s.d_error_std_mm)} mm"),
             ("median", f"{num(s.median_mm)} mm"), ("p95", f"{num(s.p95_mm)} mm"),
             ("max", f"{num(s.max_mm)} mm"), ("angle", f"{num(s.angle_error_deg, '{:.2f}')}°"),
             ("gross", f"{100 * float(s.gross_failure_rate or 0):.1f}% (> {num(s.gross_mm, '{:g}')} mm)"),
             ("cache", s.cache or "")]
    worst_cards = [{"trial": trial, "error": f"{e:.3f}",
                    "matches": image(job, rel, "matches (white crosses: the true locations)", cls="wide",
                                     named_in="summary.json", jpeg=True),
                    "heatmaps": image(job, str(rel).replace("_matches.png", "_heatmaps.png"), "heatmaps", cls="wide",
                                      max_width=1920, named_in="summary.json", jpeg=True)}
                   for e, trial, rel in _drawn(s, _errors(preds))[:worst]]
    rows = [p.to_json() for p in preds]
    cols = [c for c in TRIAL_COLUMNS if any(c in r for r in rows)]
    return {"title": f"tkc eval: {s.dataset_task or ''} {label}", "subtitle": f"{job.resolve()}  ·  dataset {s.dataset or ''}",
            "facts": facts, "reason": s.error or "",
            "plot": distribution_plot({label or "errors": [p.error_mm for p in preds]}, "eq. (1) error per trial (mm)",
                                      float(s.gross_mm) if _is_num(s.gross_mm) else None),
            "worst": worst_cards, "trials": table(rows, cols) if rows else None}


# ---- a sweep -------------------------------------------------------------------------------------

def sweep_context(sweep: Path, job_reports: bool = True) -> dict[str, Any]:
    """The data of a sweep folder's report (and each job's own report.html when ``job_reports``)."""
    sweep = Path(sweep)
    for path, why in skipped_jobs([sweep]):
        warn(f"left out {path!r}: {why}")
    rows = job_rows([sweep])
    if not rows:
        raise InputError(f"no job folders with summary.json below {str(sweep)!r}; run a sweep first (tkc run -m / tkc eval -m)")
    kinds = []
    for kind in dict.fromkeys(r["kind"] for r in rows):
        krows = [r for r in rows if r["kind"] == kind]
        confs, dists = configurations(krows)
        metric_cols = [*EVAL_COLUMNS, "gross_mm", "jobs", "failed"] if kind == "eval" else list(RUN_COLUMNS)
        cols = [*_key_columns(krows), *[c for c in metric_cols if any(c in t for t in confs)]]
        thr = confs[0].get("gross_mm") if kind == "eval" and confs else None
        kinds.append({"kind": kind, "configurations": len(confs), "jobs": len(krows), "table": table(confs, cols),
                      "what": "offline accuracy (tkc eval), trials pooled over jobs" if kind == "eval"
                      else "closed loop (tkc run), over seeds",
                      "plot": distribution_plot(dists, "eq. (1) error per trial (mm)" if kind == "eval"
                                                else "final true error per seed (mm)", thr if isinstance(thr, float) else None)})
    job_cols = ["job", "kind", *[c for c in ("task", "descriptor", "correspondence", "solver") if any(r.get(c) for r in rows)],
                "seed", "status", "success", "iterations", "final_error_mm", "d_error_mm", "max_mm", "wall_s"]
    job_cols = [c for c in job_cols if any(r.get(c) not in ("", None) for r in rows)]
    for r in rows:
        r["_anchor"] = "#job-" + href(r["job"])[2:]  # URL-quoted (the id below is matched decoded)
    sections = [_job_section(sweep, r, job_reports) for r in rows]
    return {"title": f"tkc sweep: {sweep.name} — {len(rows)} jobs", "subtitle": str(sweep.resolve()), "kinds": kinds,
            "jobs": table(rows, job_cols, links={"job": "_anchor"}), "sections": sections}


def _job_section(sweep: Path, r: Mapping[str, Any], job_reports: bool) -> dict[str, Any]:
    """One job's card in a sweep's report (writing the job's own report.html first)."""
    jd = Path(r["_dir"])
    s: Summary = r["_summary"]
    link = ""
    if job_reports:
        try:
            write_report(jd)
            link = href(f"{Path(os.path.relpath(jd, sweep)).as_posix()}/{REPORT}")
        except (InputError, ValueError, OSError):
            link = ""
    status = s.status.value if s.status else "?"
    if isinstance(s, EvalSummary):
        preds = _trials(jd)
        err_of = _errors(preds)
        drawn = _drawn(s, err_of)
        fig = None
        if drawn:
            e, t, rel = drawn[0]
            fig = image(jd, rel, named_in="summary.json", caption=f"worst drawn trial {t} ({e:.3f} mm)", max_width=640,
                        jpeg=True)
        facts = [("status", status), ("d_error", f"{num(s.d_error_mm)} mm"), ("max", f"{num(s.max_mm)} mm"),
                 ("n", "" if s.n is None else str(s.n))]
    else:
        recs = read_records(jd)
        fig = None
        if recs:
            last = recs[-1]
            it = last.iteration if last.iteration is not None else len(recs) - 1
            fig = image(jd, last.matches_figure or f"matches/iter_{it:03d}.png", named_in="iterations.jsonl",
                        caption=f"last iteration ({it}): matches", max_width=640, jpeg=True)
        rs = s if isinstance(s, RunSummary) else RunSummary()
        facts = [("status", status), ("success", "" if s.success is None else str(s.success)),
                 ("iterations", "" if rs.iterations is None else str(rs.iterations)),
                 ("final offset", f"{num(rs.final_error_mm)} mm" if rs.final_error_mm is not None else "")]
    reason = s.error or (s.reason if isinstance(s, RunSummary) else None) or ""
    return {"job": r["job"], "overrides": r.get("overrides", ""), "link": link, "facts": facts, "reason": reason,
            "figure": fig}


# ---- entry ---------------------------------------------------------------------------------------

def render(d: str | Path) -> str:
    """The report of folder ``d`` (run, eval job or sweep) as an HTML string."""
    d = Path(d)
    k = kind_of(d)
    context = run_context(d) if k == "run" else eval_context(d) if k == "eval" else sweep_context(d)
    return page(k, **context)


def write_report(d: str | Path, out: str | Path | None = None) -> Path:
    """Write ``report.html`` into ``d`` (or to ``out``); returns its path."""
    d = Path(d)
    if not d.is_dir():
        raise InputError(f"{str(d)!r} is not a folder; give a run folder (runs/DATE/TIME_TASK) or a sweep folder")
    text = render(d)
    path = Path(out) if out else d / REPORT
    atomic_write_text(path, text)  # a unique temporary name, removed on failure; a link at path replaced
    return path


__all__ = ["REPORT", "distribution_plot", "href", "inside_folder", "kind_of", "line_plot", "render", "write_report"]
