"""One table per sweep: a row per configuration (the chosen options), the metrics as columns.

Job folders hold ``summary.json`` (``kind`` "eval" from ``tkc eval``, or a closed-loop run from
``tkc run``). Jobs that differ only in ``seed`` are one configuration: closed-loop metrics are
averaged over seeds (mean and std); eval jobs pool their per-trial errors (predictions.csv) so
eq. (1) is over all trials. Written as ``table.csv`` and ``table.md`` (plus ``results.csv``,
one row per job, and ``errors.png``) into the sweep folder.
"""
from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping, Sequence

import numpy as np

from tkc.eval.cache import read_predictions
from tkc.eval.evaluate import rescore, visible_metrics
from tkc.eval.metrics import GROSS_MM, LOOP_METRICS, aggregate, summarize
from tkc.fsutil import atomic_path, atomic_write_text, folder_locked
from tkc.records import EvalSummary, RunSummary, Status, Summary, summary_from_json, summary_problem
from tkc.registry import provenance_label
from tkc.viz import error_distribution_plot

CHOICE_GROUPS = ("task", "descriptor", "correspondence", "solver", "search", "refiner", "verifier", "sensor", "robot")
ALWAYS = ("task", "descriptor", "correspondence", "solver")
EVAL_COLUMNS = ("n", "d_error_mm", "d_error_std_mm", "median_mm", "p95_mm", "max_mm", "angle_error_deg",
                "gross_failure_rate", "visible_rate", "d_error_visible_mm", "confident_rate", "describe_ms")
RUN_COLUMNS = ("n_seeds", "success_rate", "success_std", "iterations_mean", "iterations_std", "final_error_mm_mean",
               "final_error_mm_std", "final_error_deg_mean", "errors")
#: overrides that do not change any result: not part of a configuration's identity.
NO_EFFECT = ("eval.cache_dir", "eval.progress", "eval.figures", "eval.batch_size", "hydra.", "viz.")
JOB_METRICS = ("status", "success", "converged", "iterations", "initial_error_mm", "final_error_mm", "final_error_deg",
               "d_error_mm", "d_error_std_mm", "median_mm", "p95_mm", "max_mm", "angle_error_deg",
               "gross_failure_rate", "n", "wall_s", "error")


# ---- jobs --------------------------------------------------------------------------------------

def _seed_of(job: Path, overrides: Sequence[str]) -> Any:
    for o in overrides:
        if o.split("=", 1)[0].lstrip("+~") == "seed":
            return o.split("=", 1)[1]
    try:  # the resolved config the job wrote (a damaged one: no seed)
        import yaml

        cfg = yaml.safe_load((job / "config.yaml").read_text())
    except (OSError, ValueError, yaml.YAMLError):
        return ""
    seed = cfg.get("seed") if isinstance(cfg, dict) else None
    return "" if seed is None or isinstance(seed, (dict, list)) else str(seed)


def _job_files(d: Path) -> list[Path]:
    """The summary.json of every job folder below ``d``, the iterations.jsonl of every run folder
    below it that has no summary.json (a killed run), and the config.yaml of every ``tkc eval`` job
    folder without one (a killed eval job, :func:`unfinished_eval_job`)."""
    found = [*d.rglob("summary.json"), *(p for p in d.rglob("iterations.jsonl")
                                          if not (p.parent / "summary.json").exists()),
             *(p for p in d.rglob("config.yaml") if p.parent.name != ".hydra" and unfinished_eval_job(p.parent))]
    return sorted(found, key=lambda q: (len(q.parts), _natural(str(q))))


def _hydra_job_name(job: Path) -> str | None:
    """The job name Hydra recorded in ``job/.hydra/hydra.yaml`` (``eval`` for ``tkc eval``), else None."""
    try:
        import yaml

        return str(yaml.safe_load((job / ".hydra" / "hydra.yaml").read_text())["hydra"]["job"]["name"])
    except Exception:  # no or a damaged .hydra/: not known to be an eval job
        return None


def unfinished_eval_job(job: str | Path) -> bool:
    """Whether ``job`` is a ``tkc eval`` job folder that started (its config.yaml is written first)
    but holds no summary.json: its process was killed (SIGKILL, the machine stopped), or it is still
    going (:func:`tkc.fsutil.folder_locked`)."""
    job = Path(job)
    return ((job / "config.yaml").is_file() and not (job / "summary.json").exists()
            and not (job / "iterations.jsonl").exists() and _hydra_job_name(job) == "eval")


def killed_runs(dirs: Iterable[str | Path]) -> list[tuple[str, int | None]]:
    """``(folder, records)`` of every run folder below ``dirs`` that holds records but no
    summary.json, and ``(folder, None)`` of every eval job folder without one: its process was
    killed (SIGKILL, the machine stopped) before it could write one."""
    return [(str(p.parent), _count_records(p) if p.name == "iterations.jsonl" else None)
            for d in dirs for p in _job_files(Path(d))
            if p.name != "summary.json" and p.parent.name != "demo" and not folder_locked(p.parent)]


def _count_records(log: Path) -> int:
    try:
        with open(log, "rb") as f:
            return sum(1 for line in f if line.strip())
    except OSError:
        return 0


def killed_summary(run: Path) -> Summary:
    """What a killed run folder or eval job folder says of itself (read only, never written back):
    status ``killed``, its records (a run's), and the choices and overrides Hydra saved in ``.hydra/``."""
    if unfinished_eval_job(run):
        dataset, task = _config_dataset(run)
        s: Summary = EvalSummary(status=Status.KILLED, success=False, dataset=dataset, dataset_task=task,
                                 error="the eval job ended without a summary.json (killed, e.g. by SIGKILL); what it "
                                       "wrote is kept")
        if folder_locked(run):
            s.update(status=Status.RUNNING, error="the eval job is still going")
    else:
        n = _count_records(run / "iterations.jsonl")
        s = RunSummary(status=Status.KILLED, success=False, iterations=n,
                       error=f"the run ended without a summary.json (killed, e.g. by SIGKILL); {n} record(s) kept")
        if folder_locked(run):  # its process still holds the run folder's lock: not killed, still going
            s.update(status=Status.RUNNING, error=f"the run is still going; {n} record(s) so far")
    try:
        import yaml

        hydra = yaml.safe_load((run / ".hydra" / "hydra.yaml").read_text())["hydra"]
        s.choices = {k: v for k, v in dict(hydra["runtime"]["choices"]).items() if not str(k).startswith("hydra/")}
        s.overrides = [str(o) for o in hydra["overrides"]["task"]]
    except Exception:  # no or a damaged .hydra/: the row has no configuration
        pass
    return s


def _config_dataset(job: Path) -> tuple[str | None, str | None]:
    """``(dataset, task name)`` of a job's config.yaml (None where it has none or cannot be read)."""
    try:
        import yaml

        cfg = yaml.safe_load((job / "config.yaml").read_text())
        ds, task = cfg.get("dataset"), (cfg.get("task") or {}).get("name")
    except Exception:  # a damaged config.yaml: the row has no dataset
        return None, None
    return (ds if isinstance(ds, str) else None), (task if isinstance(task, str) else None)


def job_rows(dirs: Iterable[str | Path]) -> list[dict[str, Any]]:
    """One row per job folder (a folder holding summary.json) at or below each of ``dirs``, and
    one per killed run folder (records, no summary.json: status ``killed``)."""
    rows = []
    seen: set[Path] = set()
    for d in dirs:
        d = Path(d)
        for p in _job_files(d):
            job = p.parent.resolve()
            if job in seen or job.name == "demo":
                continue
            seen.add(job)
            if p.name != "summary.json":  # a killed run (iterations.jsonl) or eval job (config.yaml)
                s: Summary = killed_summary(p.parent)
            else:
                try:
                    s = summary_from_json(json.loads(p.read_text()))
                except (OSError, UnicodeDecodeError, ValueError):  # a RecordError is a ValueError
                    continue  # named by skipped_jobs()
            overrides = list(s.overrides or [])
            choices = dict(s.choices or {})
            other = [o for o in overrides if (k := o.split("=", 1)[0].lstrip("+~")) != "seed"
                     and k not in choices and k not in CHOICE_GROUPS and not k.startswith(NO_EFFECT)]
            row: dict[str, Any] = {"job": str(p.parent.relative_to(d)) if p.parent != d else p.parent.name,
                                   "kind": "eval" if isinstance(s, EvalSummary) else "run", "_dir": str(p.parent)}
            plugins = s.get("plugins") if isinstance(s.get("plugins"), dict) else {}
            for g in CHOICE_GROUPS:  # a third-party plugin is named with its class, distribution and version
                row[g] = (provenance_label(g, plugins[g], choices.get(g)).split("=", 1)[1]
                          if isinstance(plugins.get(g), dict) and choices.get(g) else choices.get(g, ""))
            for g in sorted(set(choices) - set(CHOICE_GROUPS)):
                row[g] = choices[g]
            row["config"] = " ".join(o for o in other if not o.startswith("dataset="))
            if isinstance(s, EvalSummary):
                row["dataset"] = s.dataset or ""
            row["seed"] = _seed_of(p.parent, overrides)
            row["overrides"] = " ".join(overrides)
            row["plugins"] = " ".join(f"{k}={p.get('value', '?')}@{p.get('dist', '?')}=={p.get('version', '?')}"
                                      for k, p in plugins.items() if isinstance(p, dict))
            for m in JOB_METRICS:
                v = s.get(m, "")
                row[m] = v.value if isinstance(v, Status) else v
            row["_summary"] = s
            rows.append(row)
    return rows


def skipped_jobs(dirs: Iterable[str | Path]) -> list[tuple[str, str]]:
    """``(summary.json path, why)`` of every job folder below ``dirs`` that :func:`job_rows` leaves out."""
    out = []
    for d in dirs:
        for p in sorted(Path(d).rglob("summary.json"), key=lambda q: _natural(str(q))):
            if p.parent.name == "demo":
                continue
            why = summary_problem(p)
            if why is not None:
                out.append((str(p), why))
    return out


def _natural(s: str) -> list[Any]:
    import re

    return [int(t) if t.isdigit() else t for t in re.split(r"(\d+)", s)]


# ---- configurations ------------------------------------------------------------------------------

def _key_columns(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    cols = [g for g in ALWAYS]
    extra_groups = [k for r in rows for k in r if k not in ("job", "kind", "_dir", "_summary", "config", "dataset", "seed",
                                                             "overrides", "plugins", *JOB_METRICS, *ALWAYS)]
    for g in dict.fromkeys(extra_groups):
        if len({str(r.get(g, "")) for r in rows}) > 1:
            cols.append(g)
    if any(r.get("config") for r in rows):
        cols.append("config")
    by_task: dict[str, set[str]] = {}
    for r in rows:
        by_task.setdefault(str(r.get("task", "")), set()).add(str(r.get("dataset", "")))
    if any(len(v) > 1 for v in by_task.values()):  # several datasets of one task: say which
        cols.append("dataset")
    return cols


def _pooled_errors(jobs: Sequence[Mapping[str, Any]]) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Per-trial errors (mm, deg) and visibility (None if not recorded) of all jobs' predictions."""
    e, a, v = [], [], []
    for j in jobs:
        p = Path(j["_dir"]) / "predictions.csv"
        if p.is_file():
            for r in read_predictions(p):
                e.append(r["error_mm"])
                a.append(r["error_deg"])
                v.append(r.get("visible"))
    vis = None if any(x is None for x in v) else np.asarray(v, dtype=bool)
    return np.asarray(e, dtype=np.float64), np.asarray(a, dtype=np.float64), vis


def configurations(rows: Sequence[Mapping[str, Any]], gross_mm: float | None = None) -> tuple[list[dict[str, Any]], dict[str, np.ndarray]]:
    """Group job rows of one kind into configuration rows; returns ``(table_rows, errors per label)``."""
    cols = _key_columns(rows)
    groups: dict[tuple, list[Mapping[str, Any]]] = {}
    for r in rows:
        groups.setdefault(tuple(str(r.get(c, "")) for c in cols), []).append(r)
    table, dists = [], {}
    for key, jobs in groups.items():
        out: dict[str, Any] = dict(zip(cols, key))
        label = " ".join(v for v in key if v)
        kind = jobs[0]["kind"]
        if kind == "eval":
            ok = [j for j in jobs if j["_summary"].status is Status.OK]
            thr = gross_mm if gross_mm is not None else float(ok[0]["_summary"].get("gross_mm", GROSS_MM)) if ok else GROSS_MM
            e, a, vis = _pooled_errors(ok)
            if len(e) == 0 and ok:  # predictions missing: fall back to the jobs' own numbers
                out.update({m: ok[0]["_summary"].get(m, "") for m in EVAL_COLUMNS})
            else:
                out.update(summarize(e, a, thr))
                if vis is not None:
                    out.update(visible_metrics(e, vis))
                out["confident_rate"] = _mean(j["_summary"].confident_rate for j in ok)
                out["describe_ms"] = _mean(j["_summary"].describe_ms for j in ok)
            out["gross_mm"] = thr
            out["jobs"] = len(jobs)
            out["failed"] = len(jobs) - len(ok)
            dists[label] = e
        else:
            summ = [j["_summary"] for j in jobs]
            agg = aggregate(summ, LOOP_METRICS)
            out["n_seeds"] = agg["n"]
            out["success_rate"] = agg.get("success_mean", math.nan)
            out["success_std"] = agg.get("success_std", math.nan)
            for m in ("iterations", "final_error_mm", "final_error_deg"):
                out[f"{m}_mean"] = agg.get(f"{m}_mean", math.nan)
                out[f"{m}_std"] = agg.get(f"{m}_std", math.nan)
            out["errors"] = sum(1 for s in summ if s.failed)
            dists[label] = np.asarray([s.final_error_mm for s in summ if isinstance(s.get("final_error_mm"), (int, float))], dtype=np.float64)
        table.append(out)
    return table, dists


def _mean(vals: Iterable[Any]) -> float:
    xs = [float(v) for v in vals if isinstance(v, (int, float)) and not isinstance(v, bool)]
    return float(np.mean(xs)) if xs else math.nan


# ---- writing ----------------------------------------------------------------------------------------

def _fmt(v: Any) -> str:
    if isinstance(v, bool):
        return str(v)
    if isinstance(v, float):
        return "" if math.isnan(v) else f"{v:.3f}"
    return str(v)


def write_csv(rows: Sequence[Mapping[str, Any]], path: str | Path, columns: Sequence[str] | None = None) -> Path:
    path = Path(path)
    cols = list(columns) if columns else list(dict.fromkeys(k for r in rows for k in r if not k.startswith("_")))
    with atomic_path(path) as tmp, tmp.open("w", newline="") as f:  # whole or absent
        w = csv.DictWriter(f, fieldnames=cols, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({k: (round(v, 6) if isinstance(v, float) and math.isfinite(v) else v) for k, v in r.items()})
    return path


def markdown(rows: Sequence[Mapping[str, Any]], columns: Sequence[str] | None = None,
             fmt: Callable[[Any], str] = _fmt) -> str:
    """One markdown table of ``rows`` (``columns``: default every key not starting with ``_``),
    each cell written by ``fmt`` (default: floats to 3 decimals, NaN empty); ends with a newline."""
    cols = list(columns) if columns else list(dict.fromkeys(k for r in rows for k in r if not k.startswith("_")))
    lines = ["| " + " | ".join(cols) + " |", "|" + "|".join("---" for _ in cols) + "|"]
    for r in rows:
        lines.append("| " + " | ".join(fmt(r.get(c, "")) for c in cols) + " |")
    return "\n".join(lines) + "\n"


def write_tables(dirs: Sequence[str | Path], out_dir: str | Path, gross_mm: float | None = None,
                 plots: bool = True) -> dict[str, Any]:
    """Build the tables from job folders below ``dirs`` into ``out_dir``.

    Returns ``{"jobs": n, "tables": {kind: (csv_path, md_path, rows)}, "markdown": str}``.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    rows = job_rows(dirs)
    result: dict[str, Any] = {"jobs": len(rows), "tables": {}, "markdown": ""}
    if not rows:
        return result
    if gross_mm is not None:
        for r in rows:
            if r["kind"] == "eval" and (Path(r["_dir"]) / "predictions.csv").is_file():
                r["_summary"] = EvalSummary.from_json(rescore(r["_dir"], gross_mm))
                for m in JOB_METRICS:
                    r[m] = r["_summary"].get(m, "")
    write_csv(rows, out_dir / "results.csv",
              ["job", "kind", *CHOICE_GROUPS, "seed", "overrides", "plugins", *JOB_METRICS])
    kinds = list(dict.fromkeys(r["kind"] for r in rows))
    md_all = []
    for kind in kinds:
        krows = [r for r in rows if r["kind"] == kind]
        table, dists = configurations(krows, gross_mm)
        suffix = "" if len(kinds) == 1 else f"_{kind}"
        key_cols = _key_columns(krows)
        metric_cols = [*EVAL_COLUMNS, "gross_mm", "jobs", "failed"] if kind == "eval" else list(RUN_COLUMNS)
        common = ""
        if "config" in key_cols and len({t.get("config", "") for t in table}) == 1:
            common = str(table[0].get("config", ""))  # the same extra overrides in every row: say it once
            key_cols = [c for c in key_cols if c != "config"]
        cols = [*key_cols, *[c for c in metric_cols if any(c in t for t in table)]]
        csv_p = write_csv(table, out_dir / f"table{suffix}.csv", [*cols, *(["config"] if common else [])])
        md = markdown(table, cols)
        if common:
            md = f"settings of every row: `{common}`\n\n{md}"
        title = "offline accuracy (tkc eval)" if kind == "eval" else "closed loop (tkc run), over seeds"
        md_p = out_dir / f"table{suffix}.md"
        atomic_write_text(md_p, f"# {title}\n\n{md}")
        md_all.append(md)
        if plots and any(len(v) for v in dists.values()):
            thr = table[0].get("gross_mm") if kind == "eval" else None
            error_distribution_plot(dists, out_dir / f"errors{suffix}.png",
                                    xlabel="eq. (1) error per trial (mm)" if kind == "eval" else "final true error per seed (mm)",
                                    title=title, threshold=thr if isinstance(thr, float) else None)
        result["tables"][kind] = (csv_p, md_p, table)
    result["markdown"] = "\n".join(md_all)
    return result
