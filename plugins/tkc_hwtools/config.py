"""Config for the hardware commands: Hydra compose (:func:`tkc.app.compose`) with the same
groups and overrides as ``tkc run`` (``descriptor=... sensor=... robot=... task=...``), never a
launcher; the rig and the plugins' context come from :mod:`tkc.app`."""
from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any, Sequence

from tkc.app import compose
from tkc.errors import ConfigError
from tkc.settings import validate

NO_LAUNCHER = ("this command drives the configured sensor and robot once and never runs under a launcher "
               "(hardware must not run in parallel); drop -m / hydra/launcher=...")


def compose_config(overrides: Sequence[str], config_dir: str | None = None) -> dict[str, Any]:
    """The composed tkc config (resolved dict) for Hydra ``overrides``.

    Args:
        overrides: ``key=value`` / ``group=option`` strings as for ``tkc run``.
        config_dir: an extra folder of config groups searched first (like ``--config-dir``),
            e.g. one holding ``sensor/my_mini.yaml`` written by ``tkc calibrate``.
    Raises:
        ConfigError: a malformed override, an unknown option, or a multirun request.
    """
    overrides = list(overrides)
    if any(o in ("-m", "--multirun") or o.startswith("hydra/launcher=") for o in overrides):
        raise ConfigError(NO_LAUNCHER)
    bad = [o for o in overrides if o.startswith("-")]
    if bad:
        raise ConfigError(f"unknown option(s) {bad}; see --help")
    if config_dir and not Path(config_dir).expanduser().is_dir():
        raise ConfigError(f"--config-dir {str(Path(config_dir).expanduser().resolve())!r} is not a folder")
    try:
        c = compose("config", overrides, config_dir)
    except ConfigError as e:  # Hydra's override parser and composition errors: one sentence
        raise ConfigError(f"bad config or override: {e}") from None
    validate(c)  # the typed schema, as for tkc run: one sentence naming a bad key
    return c


def add_common(p: argparse.ArgumentParser) -> None:
    p.add_argument("overrides", nargs="*", metavar="KEY=VALUE",
                   help="Hydra overrides as for 'tkc run', e.g. sensor=gelsight_mini robot=franka robot.ip=172.16.0.2")
    p.add_argument("--config-dir", default=None, help="extra folder of config groups (sensor/NAME.yaml, ...)")
    p.add_argument("-m", "--multirun", action="store_true", help=argparse.SUPPRESS)


def parse(p: argparse.ArgumentParser, argv: Sequence[str]) -> argparse.Namespace:
    """Parse ``p`` (a :class:`tkc.cliargs.ArgumentParser`: an argument error is one ConfigError
    sentence; ``--help`` still exits 0)."""
    a = p.parse_intermixed_args(list(argv))
    if getattr(a, "multirun", False):
        raise ConfigError(NO_LAUNCHER)
    return a
