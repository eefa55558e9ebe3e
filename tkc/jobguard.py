"""What a Hydra job (``tkc run``, ``tkc eval``) leaves behind when it does not finish normally,
and Hydra's own errors as one sentence.

* :func:`guard_job` runs one job's task: Ctrl-C becomes :class:`~tkc.errors.Interrupted` (exit
  130), any exception that is not a :class:`~tkc.errors.TkcError` an
  :class:`~tkc.errors.InternalError` (exit 1) whose traceback is saved in the job folder's
  ``error.txt``; either way the job folder gets a ``summary.json`` with the status and the reason
  if the task did not write one.
* :func:`signals_interrupt`: SIGTERM and SIGHUP raise :class:`~tkc.errors.Signalled` (a
  KeyboardInterrupt) in the main thread, so that they end every command as Ctrl-C does: devices
  released, records kept, status ``interrupted`` with the signal named, exit 128 + N.
* :func:`hydra_errors` lets Hydra's exceptions (unknown option or key, an override it cannot
  parse, an output folder it cannot create) reach tkc instead of being printed by Hydra as a
  block of text, and turns them into one :class:`~tkc.errors.ConfigError` sentence (exit 2).
"""
from __future__ import annotations

import argparse
import contextlib
import os
import re
from pathlib import Path
from typing import Any, Callable, Iterator

from tkc.cliargs import ArgumentParser
from tkc.errors import ConfigError, FolderTaken, InputError, InternalError, Interrupted, Signalled, TkcError
from tkc.records import failure
from tkc.fsutil import (atomic_write_text, describe_exception, disk_full, disk_full_error, json_text, one_line,
                        record_failure)


def job_dir() -> Path | None:
    """The current Hydra job's output folder (None outside a Hydra job)."""
    try:
        from hydra.core.hydra_config import HydraConfig

        return Path(HydraConfig.get().runtime.output_dir)
    except Exception:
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


def ensure_summary(folder: Path | None, e: TkcError, kind: str | None = None) -> None:
    """Write ``folder/summary.json`` with the status and reason of ``e`` unless the task wrote one."""
    if folder is None or (folder / "summary.json").exists() or isinstance(e, FolderTaken):
        return  # a folder that belongs to another run gets nothing (its run writes its own summary)
    try:  # the choices and overrides, so that tables place the job in its configuration
        info = job_info()
    except Exception:
        info = {}
    s = failure(e, eval_job=kind == "eval", **info)
    with contextlib.suppress(OSError):
        atomic_write_text(folder / "summary.json", json_text(s.to_json(), indent=2))


def guard_job(task: Callable[[Any], Any], cfg: Any, kind: str | None = None) -> Any:
    """``task(cfg)`` with every way it can end turned into a result or a TkcError (see module)."""
    out = job_dir()
    try:
        try:
            return task(cfg)
        except KeyboardInterrupt as e:
            where = f"; what was written is kept in {str(out)!r}" if out else ""
            raise Interrupted.of(e, where) from None
        except TkcError:
            raise
        except Exception as e:
            if disk_full(e):
                raise disk_full_error(out or "the output folder", "what was written is kept",
                                      "choose another hydra.run.dir") from None
            tb = record_failure(out, e) if out is not None and out.is_dir() else None
            raise InternalError(f"{type(e).__name__} in this job: {one_line(str(e)) or 'no message'}"
                                + (f"; the traceback is in {str(tb)!r}" if tb else "")) from e
    except TkcError as e:
        ensure_summary(out, e, kind)
        raise


#: the signals that end a command as Ctrl-C does (SIGINT itself raises KeyboardInterrupt already)
SIGNALS = ("SIGTERM", "SIGHUP")


@contextlib.contextmanager
def signals_interrupt() -> Iterator[None]:
    """While the block runs, SIGTERM and SIGHUP raise :class:`~tkc.errors.Signalled` (a
    KeyboardInterrupt carrying the signal's number), so every ``except KeyboardInterrupt`` of
    tkc (the run's ``with sensor, robot:``, the records, the summary, a sweep's tables) handles
    them as it handles Ctrl-C. Only in the main thread, and only for a signal whose handler is the
    default one (a SIGHUP ignored by ``nohup`` stays ignored). The first such signal raises; a
    second one while the command winds down (releases the devices, writes its summary) is ignored
    rather than cutting that short. The previous handlers are restored on exit."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    fired: list[int] = []

    def handler(signum: int, frame: Any) -> None:
        if not fired:
            fired.append(signum)
            raise Signalled(signum)

    saved = {}
    for name in SIGNALS:
        sig = getattr(signal, name, None)
        if sig is not None and signal.getsignal(sig) is signal.SIG_DFL:
            saved[sig] = signal.signal(sig, handler)
    try:
        yield
    finally:
        for sig, previous in saved.items():
            signal.signal(sig, previous)


# ---- Hydra's errors --------------------------------------------------------------------------------

def _options_sentence(msg: str) -> str | None:
    """'Could not find 'task/nosuch'' + 'Available options in 'task':' -> one sentence."""
    m = re.search(r"Could not find '([^']+)'", msg)
    if not m:
        return None
    what = m.group(1)
    group, _, option = what.rpartition("/")
    opts = re.findall(r"^\t(\S+)\s*$", msg, flags=re.M)
    if group and opts:
        return (f"{group}={option} is not an option of {group!r}; the options are {', '.join(opts)} "
                f"(or add your own YAML with --config-dir)")
    if group:
        return f"{group}={option} is not an option of {group!r}; 'tkc plugins' lists the options"
    return f"config {what!r} was not found; check the name"


def hydra_sentence(e: BaseException) -> str:
    """One sentence for an exception raised by Hydra or OmegaConf while composing a config."""
    cause = e.__cause__ if e.__cause__ is not None else None
    msg = str(e)
    if s := _options_sentence(msg):
        return s
    if (m := re.search(r"Could not override '([^']+)'", msg)) or (m := re.search(r"Key '([^']+)' is not in struct", msg)):
        key = m.group(1)
        full = re.search(r"full_key: (\S+)", msg + "\n" + str(cause or ""))
        key = full.group(1) if full else key
        return (f"{key} is not a config key; add it with a leading + ('+{key}=...') if you mean a new key, or "
                f"check its spelling with 'tkc run --cfg job'")
    if "Error parsing override" in msg or type(e).__name__ == "OverrideParseException":
        bad = re.search(r"Error parsing override '([^']*)'", msg)
        over = getattr(e, "override", None)  # OverrideParseException names the override it could not read
        what = f"{bad.group(1)!r}" if bad else f"{over!r}" if over else "an override"
        return (f"cannot read {what} as an override; write key=value, e.g. seed=3 or "
                f"task.keypoints_uv=[[79,61],[240,61]] (quote it in the shell)")
    if "of type" in msg and ("ValidationError" in type(e).__name__ or (cause and "Validation" in type(cause).__name__)):
        return one_line(msg) + "; give a value of that type"
    if re.search(r"Multiple values for (\S+)", msg):
        return one_line(msg) + "; give each key once"
    lines = [s.strip() for s in msg.splitlines() if s.strip()]
    first = one_line(msg) or type(e).__name__
    if first.endswith(":") and len(lines) > 1:  # "In 'sensor/x': ConfigTypeError raised while composing config:"
        first = f"{first} {one_line(lines[1])}"
        if m := re.search(r"full_key: (\S+)", msg):
            first += f" (at {m.group(1)})"
        first += "; fix that config file or override"
    if cause is not None and one_line(str(cause)) and one_line(str(cause)) not in first:
        first += f" ({one_line(str(cause))})"
    return first.rstrip(".")


def _yaml_sentence(e: BaseException, argv: list[str]) -> str:
    """A YAML file of the config could not be parsed: name it when it is in a --config-dir."""
    import yaml

    where = ""
    mark = getattr(e, "problem_mark", None)
    at = f", line {mark.line + 1} column {mark.column + 1}" if mark is not None else ""
    dirs = [argv[i + 1] for i, a in enumerate(argv[:-1]) if a in ("--config-dir", "-cd")]
    dirs += [a.split("=", 1)[1] for a in argv if a.startswith(("--config-dir=", "-cd="))]
    for d in dirs:
        for p in sorted(Path(d).rglob("*.yaml")):
            try:
                yaml.safe_load(p.read_text())
            except yaml.YAMLError as err:
                m = getattr(err, "problem_mark", None)
                where = f"{str(p)!r}" + (f" line {m.line + 1} column {m.column + 1}" if m is not None else "")
                break
            except OSError:
                continue
        if where:
            break
    what = f"the config file {where}" if where else f"a config YAML file{at}"
    return (f"{what} is not valid YAML ({type(e).__name__}: {one_line(getattr(e, 'problem', None) or str(e))}); "
            f"fix that file (tkc plugins --check lists the plugins' config packages)")


def group_options(group: str, config_name: str = "config") -> list[str]:
    """The option names of config group ``group`` (as Hydra lists them; [] if unknown), from
    Hydra's public config-loader API."""
    from hydra import initialize_config_module
    from hydra.core.global_hydra import GlobalHydra

    GlobalHydra.instance().clear()
    try:
        with initialize_config_module("tkc.conf", version_base="1.3"):
            return sorted(GlobalHydra.instance().config_loader().get_group_options(group, config_name=config_name))
    except Exception:  # a group Hydra cannot list has no options to offer
        return []
    finally:
        GlobalHydra.instance().clear()


_GROUP_VALUE = re.compile(r"^[A-Za-z_][\w.\-]*(,[A-Za-z_][\w.\-]*)*$")


def bad_group_override(argv: list[str], config_name: str = "config") -> str | None:
    """A sentence for the first override that sets a config group to something that is not an
    option name (``task=3``, ``descriptor=null``, ``=3``), else None."""
    for a in argv:
        if a.startswith("-") or "=" not in a:
            continue
        key, _, value = a.partition("=")
        key = key.lstrip("+~")
        if not key:
            return f"override {a!r} has no key; write key=value, e.g. task=gear or seed=3"
        shown = value if value.isprintable() and value.strip() == value else repr(value)
        if "." in key or "/" in key or (_GROUP_VALUE.match(value) and value != "null") or value.startswith(("choice(", "glob(")):
            continue
        opts = group_options(key, config_name)
        if opts:
            return f"{key}={shown} is not an option name of {key!r}; the options are {', '.join(opts)}"
    return None


#: Hydra's documented switch (hydra.cc, "Debugging"): with it set, ``@hydra.main`` raises its
#: errors instead of printing a block of text and exiting 1, so tkc words them in one sentence.
FULL_ERROR = "HYDRA_FULL_ERROR"


@contextlib.contextmanager
def hydra_errors(argv: list[str] | None = None, config_name: str = "config") -> Iterator[None]:
    """Around a ``@hydra.main`` app: Hydra's errors and output-folder failures as one TkcError."""
    from hydra.errors import HydraException
    from omegaconf.errors import OmegaConfBaseException

    saved = os.environ.get(FULL_ERROR)
    os.environ[FULL_ERROR] = "1"
    try:
        yield
    except TkcError:
        raise
    except KeyboardInterrupt as e:
        raise Interrupted.of(e, " outside a job (while Hydra composed or launched it)") from None
    except OSError as e:  # Hydra creating the output folder or writing .hydra/
        if isinstance(e, HydraException):  # MissingConfigException is an IOError too (--config-name, --config-dir)
            raise ConfigError(hydra_sentence(e)) from None
        where = e.filename or "the output folder"
        raise InputError(f"cannot write {str(where)!r} ({e.strerror or describe_exception(e)}); choose a writable "
                         f"output folder (hydra.run.dir=... or hydra.sweep.dir=...)") from None
    except Exception as e:  # Hydra composing the config, or its flag checks (--cfg with -m, ...)
        if s := bad_group_override(list(argv or []), config_name):
            raise ConfigError(s) from None
        if isinstance(e, (HydraException, OmegaConfBaseException)):
            raise ConfigError(hydra_sentence(e)) from None
        if type(e).__module__.startswith("yaml"):
            raise ConfigError(_yaml_sentence(e, list(argv or []))) from None
        if isinstance(e, ValueError):
            raise ConfigError(one_line(str(e)) or "invalid arguments; see 'tkc run --help'") from None
        raise ConfigError(f"Hydra could not compose the config from {' '.join(argv or []) or '(no overrides)'} "
                          f"({describe_exception(e)}); check the overrides") from None
    finally:
        if saved is None:
            os.environ.pop(FULL_ERROR, None)
        else:
            os.environ[FULL_ERROR] = saved


#: ``@hydra.main``'s command-line flags in hydra-core 1.3 (its parser is not public API): the
#: flags that take a value, and the choices of those that have them.
HYDRA_FLAGS: dict[tuple[str, ...], dict[str, Any]] = {
    ("--help", "-h"): {"action": "store_true"},
    ("--hydra-help",): {"action": "store_true"},
    ("--version",): {"action": "store_true"},
    ("--cfg", "-c"): {"choices": ["job", "hydra", "all"]},
    ("--resolve",): {"action": "store_true"},
    ("--package", "-p"): {},
    ("--run", "-r"): {"action": "store_true"},
    ("--multirun", "-m"): {"action": "store_true"},
    ("--shell-completion", "-sc"): {"action": "store_true"},
    ("--config-path", "-cp"): {},
    ("--config-name", "-cn"): {},
    ("--config-dir", "-cd"): {},
    ("--experimental-rerun",): {},
    ("--info", "-i"): {"const": "all", "nargs": "?",
                       "choices": ["all", "config", "defaults", "defaults-tree", "plugins", "searchpath"]},
}


def hydra_args_parser(prog: str) -> argparse.ArgumentParser:
    """A parser of the command line ``@hydra.main`` reads (its flags, then the overrides) whose
    errors are one ConfigError sentence instead of argparse's usage block."""

    parser = ArgumentParser(prog=prog, add_help=False)
    parser.add_argument("overrides", nargs="*")
    for flags, kw in HYDRA_FLAGS.items():
        parser.add_argument(*flags, **kw)
    return parser


def hydra_argv(argv: list[str], prog: str = "tkc run") -> list[str]:
    """``argv`` as Hydra's own parser reads it: flags anywhere among the overrides (``tkc eval
    dataset=D -m solver=a,b``) are moved in front of them; an argument Hydra's parser rejects is
    one ConfigError sentence instead of argparse's usage block."""
    parser = hydra_args_parser(prog)
    try:
        parser.parse_args(list(argv))
        return list(argv)
    except ConfigError:
        ns = parser.parse_intermixed_args(list(argv))  # raises the ConfigError if this fails too
    rest, overrides = list(argv), list(ns.overrides or [])
    for o in overrides:
        rest.remove(o)
    return [*rest, *overrides]
