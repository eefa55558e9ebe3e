"""The ``tkc`` command. Every subcommand -- ``run`` (a Hydra app), ``plugins`` and the ones other
packages add -- is registered one way: an entry point ``NAME = "module:main"`` in the
``tkc.command`` group, ``main(argv) -> int``. ``tkc run`` passes its arguments to Hydra as they
are, so Hydra's own flags work (``--config-dir DIR``, ``--config-name``, ``--cfg job``,
``--info``, ``-m``, ``--help``)."""
from __future__ import annotations

import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Mapping, Sequence

from tkc import registry
from tkc.errors import ConfigError, Interrupted, SafetyError, TkcError
from tkc.fsutil import describe_exception, disk_full, folder_lock, record_failure
from tkc.jobguard import guard_job, hydra_argv, hydra_errors, job_info, signals_interrupt  # job_info: re-exported
from tkc.provenance import value_source
from tkc.settings import format_options, plugin_options, show_value, validate
from tkc.records import failure

if TYPE_CHECKING:
    from tkc.settings import Settings

USAGE = """usage: tkc COMMAND [ARGS...]

commands:
{commands}
Config groups: descriptor, correspondence, solver, sensor, robot, task. 'tkc run --help' shows Hydra's help.
"""
#: what ``tkc --help`` says of the built-in commands (others: the module they come from).
DESCRIPTIONS = {
    "run": ("run [OVERRIDES...] [-m]", "run the closed loop (Algorithm 1); e.g. tkc run task=gear seed=3"),
    "plugins": ("plugins [--check]", "list registered plugins by kind, their package and config option"),
}


def error(msg: str) -> None:
    print(f"tkc: error: {msg}", file=sys.stderr)


class ReaderGone:
    """``sys.stdout`` that, once its reader has gone (``tkc run ... | head -1``), drops further
    output instead of raising BrokenPipeError: the run goes on and keeps its records; stdout's file
    descriptor then points to /dev/null so that the final flush is quiet too."""

    def __init__(self, stream: Any) -> None:
        self._stream, self.gone = stream, False

    def write(self, text: str) -> int:
        if not self.gone:
            try:
                return self._stream.write(text)
            except BrokenPipeError:
                self._drop()
        return len(text)

    def flush(self) -> None:
        if not self.gone:
            try:
                self._stream.flush()
            except BrokenPipeError:
                self._drop()

    def _drop(self) -> None:
        import os

        self.gone = True
        try:
            null = os.open(os.devnull, os.O_WRONLY)
            os.dup2(null, self._stream.fileno())
            os.close(null)
        except (OSError, ValueError):
            pass

    def __getattr__(self, name: str) -> Any:
        return getattr(self._stream, name)


def hydra_app(config_name: str, task: Callable[[Any], Any], argv: Sequence[str], prog: str) -> int:
    """Run ``task(cfg)`` as a Hydra app with tkc's configs and the plugin-contributed options.

    TkcErrors become one line on stderr and exit code 2 (a single run) or a failed job whose
    ``summary.json`` says so while the sweep goes on (multirun; the sweep callback
    :class:`tkc.sweep.SweepTable` reads the summaries back and exits 1 at the end).
    """
    import hydra
    from hydra.core.hydra_config import HydraConfig
    from hydra.types import RunMode

    # import-inside: torch and hydra load only for the commands that need them ('tkc --help' stays fast)
    from tkc.config import register_plugin_configs
    from tkc.sweep import parallel_sweep_ending, sweep_tables_after_interrupt

    register_plugin_configs()

    @hydra.main(config_path="pkg://tkc.conf", config_name=config_name, version_base="1.3")
    def _app(cfg: Any) -> Any:
        try:
            # Ctrl-C and unexpected exceptions as TkcErrors, summary.json written
            return guard_job(task, cfg, kind="eval" if config_name == "eval" else None)
        except TkcError as e:
            if isinstance(e, Interrupted):  # Ctrl-C ends a sweep too, after writing its tables so far
                if not job_info().get("parallel_launcher"):  # a worker's job: the launching process says it
                    error(str(e) + sweep_tables_after_interrupt())
                raise SystemExit(e.exit_code)
            error(str(e))
            if HydraConfig.get().mode == RunMode.MULTIRUN:
                # the sweep goes on; the job's summary.json records the error (a refused step is a
                # trial outcome; any other error fails the sweep's exit code, see tkc.sweep)
                return None
            raise SystemExit(e.exit_code)

    old = sys.argv
    try:
        sys.argv = [prog, *hydra_argv(list(argv), prog)]  # flags among the overrides; one-sentence argparse errors
        with hydra_errors(list(argv), config_name):  # Hydra's errors (unknown option/key, unwritable run dir) as one sentence
            with parallel_sweep_ending():  # a joblib sweep ended by a signal or a killed worker: its tables, one sentence
                _app()
    except SystemExit as e:
        return int(e.code or 0) if not isinstance(e.code, str) else 1
    except TkcError as e:
        error(str(e))
        return e.exit_code
    finally:
        sys.argv = old
    return 0


def start_job(cfg: Any) -> tuple[dict[str, Any], Path, Settings]:
    """Prologue of every Hydra job: ``(job_info(), output dir, the checked Settings)``; checks the
    config once against the schema (:func:`tkc.settings.validate`: a bad key or value is a
    one-sentence ConfigError) and writes the resolved config into the output dir."""
    from hydra.core.hydra_config import HydraConfig

    # import-inside: torch (through tkc.types) loads only for the commands that need it
    from tkc.runlog import RunLog

    info = job_info()
    out = Path(info["output_dir"])
    try:
        settings = validate(cfg, source=value_source())  # an error names the override or file of the value
    except ConfigError as e:  # the job's summary says which configuration was refused (sweep tables)
        eval_job = str(HydraConfig.get().job.name) == "eval"
        RunLog(out).write_summary(failure(e, eval_job=eval_job, **info).to_json())
        raise
    info["plugins"] = selected_plugins(settings)
    RunLog(out).write_config(cfg)
    return info, out, settings


def selected_plugins(settings: Settings) -> dict[str, dict[str, str]]:
    """``{kind: {name, value, dist, version}}`` of every selected plugin: the class actually used
    (after ``$TKC_PLUGIN_PREFER`` and the clash policy) and where it comes from."""
    return {k: registry.provenance(k, settings.plugin(k).name) for k in registry.KINDS if k in settings.choices}


def plugins_label(choices: dict[str, Any], plugins: dict[str, dict[str, str]],
                  quiet: Mapping[str, str] | None = None) -> str:
    """``descriptor=contact ... robot=sim [tkc-tactile 0.1.0]``: each selected plugin as chosen, a
    third-party one with its class, distribution and version, tkc's own with tkc's version once;
    a kind in ``quiet`` at that default choice, tkc's own, is left out (the registration stages)."""
    def shown(k: str) -> bool:
        if k not in choices and k not in plugins:
            return False
        own = registry.normalize_dist(plugins.get(k, {}).get("dist", registry.BUILTIN_DIST)) == registry.BUILTIN_DIST
        return not (quiet and k in quiet and choices.get(k, quiet[k]) == quiet[k] and own)

    parts = [registry.provenance_label(k, plugins[k], choices.get(k)) if k in plugins else f"{k}={choices.get(k)}"
             for k in registry.KINDS if shown(k)]
    own = sorted({p["version"] for p in plugins.values() if registry.normalize_dist(p["dist"]) == registry.BUILTIN_DIST})
    return " ".join(parts) + (f" [{registry.BUILTIN_DIST} {', '.join(own)}]" if own else "")


def run_main(argv: Sequence[str]) -> int:
    """``tkc run [OVERRIDES...] [HYDRA FLAGS...]``: the closed loop as a Hydra app."""
    return hydra_app("config", run_task, list(argv), prog="tkc run")


def run_task(cfg: Any) -> dict[str, Any]:
    """``tkc run``: one closed-loop run in Hydra's output dir."""
    from tkc import loop  # import-inside: torch (through tkc.types) loads only for the commands that need it

    with folder_lock(job_info()["output_dir"]):  # one writer per run folder, before anything is written
        return _run_locked(cfg, loop)


#: the registration stages' defaults (conf/config.yaml); the run header names a stage only when it differs
STAGE_DEFAULTS = {"search": "grid", "refiner": "direct", "verifier": "rivals"}


def _run_locked(cfg: Any, loop: Any) -> dict[str, Any]:
    loop.check_fresh_run_dir(job_info()["output_dir"])  # before config.yaml of an earlier run is replaced
    info, out, settings = start_job(cfg)
    print(f"tkc run: task={info['choices'].get('task')} {plugins_label(info['choices'], info['plugins'], STAGE_DEFAULTS)} "
          f"seed={settings.seed} -> {out}")
    s = loop.run(settings, out, extra=info)
    res = f"result: {s['status']}{' (theta free)' if s.get('theta_free') else ''}, success={s['success']}, iterations={s['iterations']}"
    if "final_error_mm" in s:
        res += (f", final true offset {s['final_error_mm']:.3f} mm / {s['final_error_deg']:.2f} deg"
                f" (started at {s['initial_error_mm']:.3f} mm)")
    print(res)
    return s


def plugins_cmd(argv: Sequence[str]) -> int:
    """``tkc plugins [--check]``: every plugin by kind, with its package and config option;
    ``--check`` also runs the quick conformance checks of :mod:`tkc.testing` on each plugin and
    reports one line per plugin (exit 1 if one is broken or fails its contract)."""
    # import-inside: torch (through tkc.types) and hydra load only for the commands that need them
    from tkc import testing
    from tkc.config import option_yamls, register_plugin_configs

    check = "--check" in argv
    provided = register_plugin_configs()
    for line in registry.problems():  # the listing shows every clash, used or not
        registry.warn_once(line)
    bad = 0
    for kind in registry.KINDS:
        print(f"{kind}:")
        plugins = registry.available(kind)
        yamls = option_yamls(kind)
        if not plugins:
            print("  (none)")
        for p in plugins:
            src = provided[kind].get(p.name, "?")
            status = ""
            if check:
                r = testing.check(p)
                status = {"ok": "  ok", "skipped": f"  skipped: {r.message}"}.get(
                    r.status, f"  {r.status.upper()} ({r.check}): {r.message}")
                bad += r.status in ("broken", "failed")
            print(f"  {p.name:<16} {kind}={p.name:<22} from {p.dist} {p.version}  ({p.value}; config from {src}){status}")
            opts = options_line(kind, p.name, yamls)
            if opts:
                print(f"      options: {opts}")
            for preset in presets_of(kind, p.name, yamls):
                print(f"      preset:  {preset}")
    cmds = registry.commands()
    if cmds:
        print("commands:")
        for name, ep in sorted(cmds.items()):
            print(f"  tkc {name:<12} ({ep.value})")
    return 1 if bad else 0


def options_line(kind: str, name: str, yamls: Mapping[str, Mapping[str, Any]] | None = None) -> str | None:
    """``stride=4 (in [1, 64]) ...``: a plugin's options with the values ``tkc run kind=name`` gives
    them (its option YAML over the constructor defaults; ``(default X)`` where they differ) and
    ranges; None if it cannot be loaded (reported elsewhere: a broken plugin never breaks the listing)."""
    import inspect

    from tkc.config import option_values  # import-inside: hydra loads only for the commands that need it

    try:
        opts = plugin_options(registry.load(kind, name))
    except Exception:  # noqa: BLE001 - isolation: the plugin's own line says what is wrong
        return None
    values = option_values(kind, name, yamls)
    parts = []
    for n, o in opts.items():
        default = "(required)" if o["default"] is inspect.Parameter.empty else show_value(o["default"])
        v = values.get(n, "???")
        shown = "(required)" if isinstance(v, str) and v == "???" else show_value(v)
        parts.append(f"{n}={shown}" + (f" (default {default})" if shown != default else "")
                     + (f" ({o['range']})" if o["range"] else ""))
    return " ".join(parts) or "(no options)"


def presets_of(kind: str, name: str, yamls: Mapping[str, Mapping[str, Any]]) -> list[str]:
    """Options of ``kind`` that are presets of plugin ``name`` (``dino_vits16: model=vitb16``)."""
    return [f"{kind}={opt}" + "".join(f" {k}={show_value(v)}" for k, v in node.items() if k not in ("defaults", "name"))
            for opt, node in sorted(yamls.items()) if opt != name and str(node.get("name")) == name]


def warn_problems() -> None:
    """One ``tkc: warning:`` line per broken plugin contribution and per unknown ``tkc.*``
    entry-point group (never fatal); name clashes are warned where the name is used."""
    from tkc.config import problems  # import-inside: hydra loads only for the commands that need it

    registry.warn_unknown_groups()
    for line in problems():
        registry.warn_once(line)


def main(argv: Sequence[str] | None = None) -> int:
    if argv is None and not isinstance(sys.stdout, ReaderGone):  # the console script: stdout may be a pipe
        sys.stdout = ReaderGone(sys.stdout)
    argv = list(sys.argv[1:] if argv is None else argv)
    cmds = registry.commands()
    if not argv or argv[0] in ("-h", "--help", "help"):
        order = [n for n in DESCRIPTIONS if n in cmds] + sorted(n for n in cmds if n not in DESCRIPTIONS)
        lines = "".join(f"  {DESCRIPTIONS[n][0]:<24}  {DESCRIPTIONS[n][1]}\n" if n in DESCRIPTIONS else
                        f"  {n:<24}  (from {cmds[n].value.split(':')[0]})\n" for n in order)
        print(USAGE.format(commands=lines))
        return 0
    cmd, rest = argv[0], argv[1:]
    if cmd not in cmds:
        error(f"unknown command {cmd!r}; commands: {', '.join(sorted(cmds))}")
        return 2
    try:
        warn_problems()
        registry.warn_clash("tkc.command", cmd)
        try:
            fn = cmds[cmd].load()
        except Exception as e:  # a broken command plugin: one sentence, the other commands unaffected
            dist, version = registry.dist_of(cmds[cmd])
            error(f"command {cmd!r} ({cmds[cmd].value}, from {dist} {version}) failed to import{registry.where(e)}: "
                  f"{type(e).__name__}: {e}")
            return 2
        with signals_interrupt():  # SIGTERM and SIGHUP end every command as Ctrl-C does
            return int(fn(rest) or 0)
    except TkcError as e:
        error(str(e))
        return e.exit_code
    except KeyboardInterrupt as e:  # a subcommand without its own handling: no traceback, exit 128 + N
        err = Interrupted.of(e, f"; 'tkc {cmd}' stopped (files it finished writing are kept)")
        error(str(err))
        return err.exit_code
    except Exception as e:  # a bug: one line here, the traceback in a file for the bug report
        if disk_full(e):  # the environment, not a bug
            where = getattr(e, "filename", None)
            error(f"no space left on the disk{f' of {str(Path(where).parent)!r}' if where else ''} (No space left on "
                  f"device); 'tkc {cmd}' stopped (files it finished writing are kept); free some space")
            return 2

        import tempfile

        tb = record_failure(tempfile.mkdtemp(prefix=f"tkc-{cmd}-error-"), e)
        error(f"'tkc {cmd}' failed with {describe_exception(e)} (a bug; please report it"
              + (f" with the traceback in {str(tb)!r})" if tb else ")"))
        return 1


if __name__ == "__main__":
    sys.exit(main())
