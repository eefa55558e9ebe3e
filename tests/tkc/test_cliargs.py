"""A subcommand's arguments fail in one sentence (tkc/cliargs.py): a ConfigError naming the
command, the argument and what it accepts, never argparse's usage block."""
from __future__ import annotations

import pytest

from tkc.cliargs import ArgumentParser, nonneg_float, positive_int, seed_int
from tkc.errors import ConfigError


def _parser() -> ArgumentParser:
    p = ArgumentParser(prog="tkc thing")
    p.add_argument("--trials", type=positive_int, default=1)
    p.add_argument("--gross-mm", type=nonneg_float, default=0.0)
    p.add_argument("--seed", type=seed_int, default=0)
    return p


def test_good_values_are_parsed():
    a = _parser().parse_args(["--trials", "3", "--gross-mm", "0", "--seed", "4294967295"])
    assert (a.trials, a.gross_mm, a.seed) == (3, 0.0, 2**32 - 1)


@pytest.mark.parametrize("argv, what", [
    (["--trials", "0"], "--trials: '0' is not an integer >= 1"),
    (["--trials", "abc"], "--trials: 'abc' is not an integer >= 1"),
    (["--gross-mm", "-1"], "--gross-mm: '-1' is not a number >= 0"),
    (["--gross-mm", "nan"], "--gross-mm: 'nan' is not a number >= 0"),
    (["--seed", "4294967296"], "--seed: '4294967296' is not a seed in [0, 4294967296)"),
])
def test_a_bad_value_is_one_sentence_naming_the_argument(argv, what):
    with pytest.raises(ConfigError) as e:
        _parser().parse_args(argv)
    assert str(e.value) == f"tkc thing: argument {what}; see 'tkc thing --help'"


def test_an_unknown_argument_is_one_sentence():
    with pytest.raises(ConfigError, match=r"^tkc thing: unrecognized arguments: --nope; see 'tkc thing --help'$"):
        _parser().parse_args(["--nope"])


def test_without_the_help_hint_the_sentence_ends_at_the_error():
    p = ArgumentParser(prog="tkc shape calibrate", see_help=False)
    p.add_argument("--n", type=int)
    with pytest.raises(ConfigError) as e:
        p.parse_args(["--n", "x"])
    assert str(e.value) == "tkc shape calibrate: argument --n: invalid int value: 'x'"
