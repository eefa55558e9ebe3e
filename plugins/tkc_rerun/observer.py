"""The ``rerun`` observer (entry point ``tkc.observer: rerun``; config ``viz=rerun``).

Entities (2-D spaces in pixels of the tactile image; the ``iteration`` timeline for ``tkc run``,
``trial`` for ``tkc eval``)::

    goal/image, goal/keypoints                   the demonstration (static)
    current/image                                the tactile image of the iteration
    current/keypoints, current/flow              matches on it (goal -> current), coloured by score
    pair/image, pair/matches                     goal | current side by side, a line per match
    heatmaps/kp_NN                               each keypoint's similarity over the current image
    dP/estimated/{x_mm,z_mm,theta_deg}           the estimate; dP/true/... in simulation
    norm/{estimated,true,tau}                    |dP| against tau (mm)
    error/estimate_mm                            |estimated - true| (simulation, eval)
    command/{x_mm,z_mm,theta_deg}                the commanded relative motion
    log                                          a line per iteration: action, command or refusal reason

Matches are coloured by score (red 0.5 .. green 1, as the run folder's pictures); pairs the fit
did not keep (outliers, or rejected by the correspondence) are grey with a thinner line, and
labelled ``outlier``.
"""
from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Any

import numpy as np

from tkc.errors import ConfigError
from tkc.events import EvalSummary, Observer, RunSummary, inlier_mask
from tkc.types import Matches
from tkc.viz import heatmap_figure, score_colour

INSTALL = 'viz=rerun needs the rerun SDK, which is not installed: pip install rerun-sdk (tkc\'s "viz" extra)'
GREY = (150, 150, 150)


#: the gel surface's point cloud takes every this-th pixel along u and v
SURFACE_STEP = 2


def has_display() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def _import_rerun():
    try:
        import rerun as rr
    except ImportError:
        raise ConfigError(INSTALL) from None
    return rr


def _grpc_url(connect: str) -> str:
    if "://" in connect:
        return connect
    host, _, port = connect.rpartition(":")
    if not host or not port.isdigit():
        raise ConfigError(f"viz.connect must be HOST:PORT (e.g. 127.0.0.1:9876) or a rerun+http:// URL, got {connect!r}")
    return f"rerun+http://{host}:{port}/proxy"


class RerunObserver(Observer):
    """Streams a run to rerun.

    Args:
        save: write the recording to this ``.rrd`` file.
        connect: stream to a running viewer at ``HOST:PORT`` (``rerun --port PORT``).
        spawn: ``auto`` (default): start a viewer when neither ``save`` nor ``connect`` is given and
            there is a display (``DISPLAY``/``WAYLAND_DISPLAY``); without a display the recording goes
            to ``<run folder>/recording.rrd``. ``true``/``false`` force it.
        application_id: the rerun application id.
        heatmaps: log each keypoint's heatmap (when the correspondence gives them).
        surface_scale: height exaggeration of the reconstructed gel surface's point cloud
            (``surface/points``; the heights are tenths of mm over a 20 mm view).
    """

    def __init__(self, save: str | None = None, connect: str | None = None, spawn: Any = "auto",
                 application_id: str = "tkc", heatmaps: bool = True, surface_scale: float = 5.0,
                 context: Any = None) -> None:
        rr = _import_rerun()
        self.rr = rr
        self.heatmaps = bool(heatmaps)
        self.surface_scale = float(surface_scale)
        run_dir = Path(getattr(context, "run_dir", None) or ".")
        self.rec = rr.RecordingStream(application_id, recording_id=f"{run_dir.resolve()}")
        sinks, where = [], []
        if save:
            Path(save).parent.mkdir(parents=True, exist_ok=True)
            sinks.append(rr.FileSink(str(save)))
            where.append(str(save))
        if connect:
            sinks.append(rr.GrpcSink(_grpc_url(str(connect))))
            where.append(str(connect))
        want_spawn = (not sinks and has_display()) if str(spawn).lower() == "auto" else str(spawn).lower() in ("true", "1", "yes")
        if want_spawn:
            self.rec.spawn(connect=False)
            sinks.append(rr.GrpcSink())
            where.append("a spawned viewer")
        if not sinks:
            path = run_dir / "recording.rrd"
            sinks.append(rr.FileSink(str(path)))
            where.append(f"{path} (no display; open it with: rerun {path})")
        self.rec.set_sinks(*sinks)
        self.where = where
        print(f"viz: rerun -> {', '.join(where)}", file=sys.stderr)
        self._heatmap_views = 0
        self._send_blueprint()
        self._goal: np.ndarray | None = None
        self._timeline = "iteration"

    # ---- helpers ----
    def _send_blueprint(self, heatmaps: int = 0) -> None:
        """The layout: matches, current and goal, the heatmaps (a view per keypoint) on the left;
        |dP| against tau, dP, the estimate's error and the action log on the right."""
        self._heatmap_views = heatmaps
        try:
            import rerun.blueprint as rrb

            heat = (rrb.Grid(*[rrb.Spatial2DView(origin=f"heatmaps/kp_{k:02d}", name=f"heatmap kp {k}")
                               for k in range(heatmaps)], grid_columns=min(4, heatmaps))
                    if heatmaps else rrb.Spatial2DView(origin="heatmaps", name="heatmaps"))
            bp = rrb.Blueprint(rrb.Horizontal(
                rrb.Vertical(rrb.Spatial2DView(origin="pair", name="matches (goal | current)"),
                             rrb.Horizontal(rrb.Spatial2DView(origin="current", name="current"),
                                            rrb.Spatial2DView(origin="goal", name="goal"),
                                            rrb.Spatial3DView(origin="surface", name="gel surface (mm)")),
                             heat, row_shares=[3, 3, 4] if heatmaps else None),
                rrb.Vertical(rrb.TimeSeriesView(origin="norm", name="|dP| vs tau (mm)"),
                             rrb.TimeSeriesView(origin="dP", name="dP estimated / true"),
                             rrb.TimeSeriesView(origin="error", name="estimate error"),
                             rrb.TextLogView(origin="log", name="actions")),
                column_shares=[3, 2]),
                rrb.BlueprintPanel(state="collapsed"), rrb.SelectionPanel(state="collapsed"))
            self.rec.send_blueprint(bp)
        except Exception:  # an older or newer SDK without these views: the default layout
            pass

    def _time(self, value: int) -> None:
        self.rec.set_time(self._timeline, sequence=int(value))

    def _scalar(self, path: str, value: Any) -> None:
        if value is not None and np.isfinite(float(value)):
            self.rec.log(path, self.rr.Scalars(float(value)))

    def _text(self, text: str, level: str = "INFO") -> None:
        self.rec.log("log", self.rr.TextLog(text, level=level))

    def _pose(self, prefix: str, p: Any) -> None:
        if p is None:
            return
        self._scalar(f"{prefix}/x_mm", p.x_mm)
        self._scalar(f"{prefix}/z_mm", p.z_mm)
        self._scalar(f"{prefix}/theta_deg", p.theta_deg)

    def _matches(self, image: np.ndarray, est: Any, goal: np.ndarray | None) -> None:
        rr = self.rr
        m = est.matches
        g, c = np.asarray(m.goal_uv, float), np.asarray(m.current_uv, float)
        scores = np.asarray(m.scores, float)
        keep = m.valid_mask.copy()
        fit = inlier_mask(est)
        if fit is not None:
            keep &= fit
        colours = [score_colour(s) if k else GREY for s, k in zip(scores, keep)]
        radii = [1.5 if k else 0.6 for k in keep]
        labels = [f"{i}: {s:.2f}" + ("" if k else " outlier") for i, (s, k) in enumerate(zip(scores, keep))]
        self.rec.log("current/image", rr.Image(np.ascontiguousarray(image)))
        # pixel centres are integers in tkc; rerun's pixel (0, 0) spans [0, 1): shift by half a pixel
        self.rec.log("current/keypoints", rr.Points2D(c + 0.5, colors=colours, radii=4.0, labels=labels, show_labels=False))
        self.rec.log("current/flow", rr.LineStrips2D([[a + 0.5, b + 0.5] for a, b in zip(g, c)], colors=colours, radii=radii))
        if goal is not None:
            w = goal.shape[1]
            self.rec.log("pair/image", rr.Image(np.ascontiguousarray(np.concatenate([goal, image], axis=1))))
            self.rec.log("pair/matches", rr.LineStrips2D([[a + 0.5, b + (w + 0.5, 0.5)] for a, b in zip(g, c)],
                                                         colors=colours, radii=radii, labels=labels, show_labels=False))
        if self.heatmaps and m.heatmaps is not None and len(m.heatmaps):
            if self._heatmap_views != len(m.heatmaps):  # a view per keypoint, once K is known
                self._send_blueprint(len(m.heatmaps))

            for k, hm in enumerate(np.asarray(m.heatmaps)):
                one = Matches(g[k:k + 1], c[k:k + 1], scores[k:k + 1], heatmaps=hm[None])
                panel = heatmap_figure(image, one)
                if panel is not None:
                    self.rec.log(f"heatmaps/kp_{k:02d}", rr.Image(panel))

    def _surface(self, shape: Any, image: np.ndarray) -> None:
        """The reconstructed gel surface (:class:`tkc.shape.Shape`) as a 3-D point cloud in mm
        (``x, y`` = the pixel's position along u, v; ``z`` = the height times ``surface_scale``,
        pressed in = up), every ``SURFACE_STEP``-th pixel, coloured by the image."""
        h = np.asarray(shape.height_mm, np.float32)[::SURFACE_STEP, ::SURFACE_STEP]
        vv, uu = np.mgrid[0:h.shape[0], 0:h.shape[1]] * SURFACE_STEP
        su, sv = shape.mm_per_px
        pts = np.stack([uu * su, vv * sv, h * self.surface_scale], -1).reshape(-1, 3)
        colours = np.asarray(image)[::SURFACE_STEP, ::SURFACE_STEP].reshape(-1, 3)
        self.rec.log("surface/points", self.rr.Points3D(pts, colors=colours, radii=SURFACE_STEP * 0.5 * su))
        self._scalar("contact/press_depth_mm", float(shape.depth_mm))
        self._scalar("contact/area_mm2", float(shape.contact_area_mm2))

    # ---- events ----
    def on_demonstration(self, e) -> None:
        demo = e.demo
        self._goal = np.asarray(demo.image)
        kp = np.asarray(demo.keypoints_uv, float).reshape(-1, 2)
        self.rec.log("goal/image", self.rr.Image(np.ascontiguousarray(self._goal)), static=True)
        self.rec.log("goal/keypoints", self.rr.Points2D(kp + 0.5, radii=4.0, colors=[(255, 255, 255)] * len(kp),
                                                       labels=[str(i) for i in range(len(kp))]), static=True)
        self.rec.log("log/demonstration", self.rr.TextLog(
            f"demonstration: task {getattr(demo, 'task', '') or '?'}, {len(kp)} keypoints, gripper "
            f"{float(getattr(demo, 'gripper_width_mm', 0.0)):.2f} mm", level="INFO"), static=True)

    def on_capture(self, e) -> None:
        self._timeline = "iteration"
        self._time(e.iteration)

    def on_estimated(self, e) -> None:
        self._timeline = "iteration"
        self._time(e.iteration)
        est = e.estimate
        goal = e.goal if e.goal is not None else self._goal
        self._matches(np.asarray(e.image), est, goal)
        if getattr(e, "shape", None) is not None:  # the gel surface, when the run measures it
            self._surface(e.shape, np.asarray(e.image))
        self._estimate_scalars(est, e.truth)
        if e.tau_mm is not None:
            self._scalar("norm/tau", e.tau_mm)
        self._scalar("fit/residual_mm", est.residual_mm)
        self._scalar("fit/mean_score", float(np.mean(est.matches.scores)) if len(est.matches.scores) else None)
        kind = est.kind
        self.rec.log("estimate/kind", self.rr.TextLog(kind, level="INFO" if kind == "full" else "WARN"))

    def _estimate_scalars(self, est: Any, truth: Any) -> None:
        d = est.displacement
        self._pose("dP/estimated", d)
        self._scalar("norm/estimated", d.norm_mm)
        if truth is not None:
            self._pose("dP/true", truth)
            self._scalar("norm/true", truth.norm_mm)
            self._scalar("error/estimate_mm", float(np.hypot(d.x_mm - truth.x_mm, d.z_mm - truth.z_mm)))

    def on_command(self, e) -> None:
        self._time(e.iteration)
        self._pose("command", e.command)
        c = e.command
        self._text(f"iter {e.iteration}: {e.step} step: release, shift ({c.x_mm:+.3f} mm, {c.z_mm:+.3f} mm, "
                   f"{c.theta_deg:+.2f} deg), re-grasp")

    def on_refusal(self, e) -> None:
        self._time(e.iteration)
        self._text(f"iter {e.iteration}: refused: {e.reason}", level="ERROR")

    def on_trial(self, e) -> None:
        self._timeline = "trial"
        self._time(e.index)
        if e.image is not None:
            self._matches(np.asarray(e.image), e.estimate, e.goal if e.goal is not None else self._goal)
        self._estimate_scalars(e.estimate, e.truth)
        if e.error_mm is not None:
            self._scalar("error/trial_mm", e.error_mm)
        if e.error_deg is not None:
            self._scalar("error/trial_deg", e.error_deg)
        self._text(f"trial {e.trial}: {e.estimate.kind}, error {e.error_mm if e.error_mm is not None else float('nan'):.3f} mm")

    def on_result(self, e) -> None:
        s = e.summary  # a tkc.records.RunSummary or EvalSummary
        run = isinstance(s, RunSummary)
        txt = f"result: {s.status}, success={s.success}, iterations={s.iterations if run else None}"
        if run and s.final_error_mm is not None:
            txt += f", final true offset {float(s.final_error_mm):.3f} mm"
        if isinstance(s, EvalSummary) and s.d_error_mm is not None:
            txt += f", d_error {float(s.d_error_mm):.3f} mm over {s.n} trials"
        why = s.error or (s.reason if run else None)
        if why:
            txt += f" ({why})"
        self._text(txt, level="INFO" if s.success or not run else "WARN")

    def close(self) -> None:
        try:
            self.rec.flush(timeout_sec=5.0)  # a viewer that went away must not hold the run
        finally:
            self.rec.disconnect()
