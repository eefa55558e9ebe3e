"""The ``tkc`` command: ``tkc run ...`` (Hydra app), ``tkc plugins``, and subcommands that
packages register under the ``tkc.command`` entry-point group (``main(argv) -> int``)."""
from __future__ import annotations

import sys
from pathlib import Path
from typing import Any, Callable, Sequence

from tkc import registry
from tkc.errors import SafetyError, TkcError

USAGE = """usage: tkc COMMAND [ARGS...]

commands:
  run [OVERRIDES...] [-m]   run the closed loop (Algorithm 1); e.g. tkc run task=gear seed=3
  plugins [--check]         list registered plugins by kind, their package and config option
{extra}
Config groups: descriptor, correspondence, solver, sensor, robot, task. 'tkc run --help' shows Hydra's help.
"""

FAILED_JOBS: list[str] = []


def error(msg: str) -> None:
    print(f"tkc: error: {msg}", file=sys.stderr)


def hydra_app(config_name: str, task: Callable[[Any], Any], argv: Sequence[str], prog: str) -> int:
    """Run ``task(cfg)`` as a Hydra app with tkc's configs and the plugin-contributed options.

    TkcErrors become one line on stderr and exit code 2 (a single run) or a failed job that is
    recorded while the sweep goes on (multirun; exit code 1 at the end).
    """
    import hydra
    from hydra.core.hydra_config import HydraConfig
    from hydra.types import RunMode

    from tkc.config import register_plugin_configs

    register_plugin_configs()
    FAILED_JOBS.clear()
    bad = malformed_override(argv)
    if bad:
        error(bad)
        return 2

    @hydra.main(config_path="pkg://tkc.conf", config_name=config_name, version_base="1.3")
    def _app(cfg: Any) -> Any:
        try:
            return task(cfg)
        except TkcError as e:
            error(str(e))
            if HydraConfig.get().mode == RunMode.MULTIRUN:
                # a refused step is a trial outcome (recorded in the job's summary and the table);
                # a wrong config, input or a hardware fault fails the sweep's exit code
                if not isinstance(e, SafetyError):
                    FAILED_JOBS.append(str(e))
                return None
            raise SystemExit(e.exit_code)

    old = sys.argv
    sys.argv = [prog, *argv]
    try:
        _app()
    except SystemExit as e:
        return int(e.code or 0) if not isinstance(e.code, str) else 1
    finally:
        sys.argv = old
    return 1 if FAILED_JOBS else 0


def malformed_override(argv: Sequence[str]) -> str | None:
    """A one-sentence message for the first override Hydra cannot parse, else None."""
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.errors import HydraException

    parser = OverridesParser.create()
    for a in argv:
        if a.startswith("-"):
            continue
        try:
            parser.parse_override(a)
        except HydraException as e:
            first = str(e).splitlines()[0] if str(e) else "syntax error"
            return (f"malformed override {a!r} ({first}); write key=value, e.g. seed=3 or "
                    f"task.keypoints_uv=[[79,61],[240,61]] (quote it in the shell)")
    return None


def job_info() -> dict[str, Any]:
    """The current Hydra job's choices, overrides, output dir and launcher (for summaries)."""
    from hydra.core.hydra_config import HydraConfig
    from hydra.types import RunMode
    from omegaconf import OmegaConf

    hc = HydraConfig.get()
    info: dict[str, Any] = {
        "choices": {k: v for k, v in OmegaConf.to_container(hc.runtime.choices).items() if not k.startswith("hydra/")},
        "overrides": list(hc.overrides.task),
        "output_dir": hc.runtime.output_dir,
    }
    if hc.mode == RunMode.MULTIRUN:
        target = str(OmegaConf.select(hc, "launcher._target_", default=""))
        if target and not target.endswith("BasicLauncher"):
            info["parallel_launcher"] = target
    return info


def start_job(cfg: Any) -> tuple[dict[str, Any], Path, dict[str, Any]]:
    """Prologue of every Hydra job: ``(job_info(), output dir, resolved config as a dict)``;
    checks the config against the schema (:func:`tkc.settings.validate`: a bad key or value is a
    one-sentence ConfigError) and writes the resolved config into the output dir."""
    from omegaconf import OmegaConf

    from tkc.runlog import RunLog
    from tkc.settings import validate

    validate(cfg)
    info = job_info()
    out = Path(info["output_dir"])
    RunLog(out).write_config(cfg)
    return info, out, OmegaConf.to_container(cfg, resolve=True)


def run_task(cfg: Any) -> dict[str, Any]:
    """``tkc run``: one closed-loop run in Hydra's output dir."""
    from tkc import loop

    info, out, c = start_job(cfg)
    ch = info["choices"]
    print(f"tkc run: task={ch.get('task')} descriptor={ch.get('descriptor')} correspondence={ch.get('correspondence')} "
          f"solver={ch.get('solver')} sensor={ch.get('sensor')} robot={ch.get('robot')} seed={c.get('seed')} -> {out}")
    s = loop.run(c, out, extra=info)
    res = f"result: {s['status']}, success={s['success']}, iterations={s['iterations']}"
    if "final_error_mm" in s:
        res += (f", final true offset {s['final_error_mm']:.3f} mm / {s['final_error_deg']:.2f} deg"
                f" (started at {s['initial_error_mm']:.3f} mm)")
    print(res)
    return s


def plugins_cmd(argv: Sequence[str]) -> int:
    """``tkc plugins [--check]``: every plugin by kind, with its package and config option."""
    from tkc.config import register_plugin_configs

    check = "--check" in argv
    provided = register_plugin_configs()
    bad = 0
    for kind in registry.KINDS:
        print(f"{kind}:")
        plugins = registry.available(kind)
        if not plugins:
            print("  (none)")
        for p in plugins:
            src = provided[kind].get(p.name, "?")
            status = ""
            if check:
                try:
                    registry.load(kind, p.name)
                    status = "  ok"
                except TkcError as e:
                    status, bad = f"  BROKEN: {e}", bad + 1
            print(f"  {p.name:<16} {kind}={p.name:<22} from {p.dist} {p.version}  ({p.value}; config from {src}){status}")
    cmds = registry.commands()
    if cmds:
        print("commands:")
        for name, ep in sorted(cmds.items()):
            print(f"  tkc {name:<12} ({ep.value})")
    return 1 if bad else 0


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    extra = registry.commands()
    if not argv or argv[0] in ("-h", "--help", "help"):
        lines = "".join(f"  {n:<24}  (from {ep.value.split(':')[0]})\n" for n, ep in sorted(extra.items()))
        print(USAGE.format(extra=lines))
        return 0
    cmd, rest = argv[0], argv[1:]
    try:
        if cmd == "run":
            return hydra_app("config", run_task, rest, prog="tkc run")
        if cmd == "plugins":
            return plugins_cmd(rest)
        if cmd in extra:
            return int(extra[cmd].load()(rest) or 0)
    except TkcError as e:
        error(str(e))
        return e.exit_code
    error(f"unknown command {cmd!r}; commands: run, plugins{''.join(', ' + n for n in sorted(extra))}")
    return 2


if __name__ == "__main__":
    sys.exit(main())
