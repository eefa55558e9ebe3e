"""Subcommand arguments that fail in one sentence: :class:`ArgumentParser` raises a
:class:`~tkc.errors.ConfigError` (one line, exit 2) instead of printing argparse's usage block,
and the ``type=`` helpers range-check numbers (``--size abc``, ``--gross-mm -1``, ``--trials 0``)."""
from __future__ import annotations

import argparse
import math
from typing import Any, Callable

from tkc.errors import ConfigError


class ArgumentParser(argparse.ArgumentParser):
    """argparse with one-sentence errors (``tkc: error: tkc bench: --size: ...; see 'tkc bench --help'``;
    ``see_help=False``: without the hint). The one place a command's argument error becomes a
    :class:`~tkc.errors.ConfigError`."""

    def __init__(self, *args: Any, see_help: bool = True, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.see_help = see_help

    def error(self, message: str) -> Any:  # type: ignore[override]
        hint = f"; see '{self.prog} --help'" if self.see_help else ""
        raise ConfigError(f"{self.prog}: {message}{hint}")


def _number(kind: Callable[[str], Any], what: str, ok: Callable[[Any], bool]) -> Callable[[str], Any]:
    def parse(text: str) -> Any:
        try:
            v = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not {what}") from None
        if isinstance(v, float) and not math.isfinite(v) or not ok(v):
            raise argparse.ArgumentTypeError(f"{text!r} is not {what}")
        return v

    parse.__name__ = what  # argparse names the type in its messages
    return parse


positive_int = _number(int, "an integer >= 1", lambda v: v >= 1)
nonneg_int = _number(int, "an integer >= 0", lambda v: v >= 0)
positive_float = _number(float, "a number > 0", lambda v: v > 0)
nonneg_float = _number(float, "a number >= 0", lambda v: v >= 0)
seed_int = _number(int, "a seed in [0, 4294967296)", lambda v: 0 <= v < 2**32)  # what numpy accepts
