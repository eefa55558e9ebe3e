"""tkc.errors: the exit codes of the user-facing errors and the wording of interruptions."""
from __future__ import annotations

import signal

import pytest

from tkc.errors import (ConfigError, FolderTaken, HardwareError, InputError, InternalError, Interrupted, PluginError,
                        SafetyError, Signalled, TkcError, signal_name)


@pytest.mark.parametrize("cls", [ConfigError, InputError, FolderTaken, SafetyError, HardwareError, PluginError])
def test_user_errors_exit_2_and_keep_their_sentence(cls):
    e = cls("descriptor 'x' is not installed")
    assert isinstance(e, TkcError)
    assert e.exit_code == 2
    assert str(e) == "descriptor 'x' is not installed"


def test_folder_taken_is_an_input_error():
    assert issubclass(FolderTaken, InputError)


def test_internal_error_exits_1():
    assert InternalError("boom").exit_code == 1
    assert TkcError.exit_code == 2  # the subclass does not change the base


def test_signal_name_names_known_signals_and_numbers_the_rest():
    assert signal_name(signal.SIGTERM) == "SIGTERM"
    assert signal_name(signal.SIGINT) == "SIGINT"
    assert signal_name(999) == "signal 999"


def test_signalled_is_a_keyboard_interrupt_named_after_its_signal():
    e = Signalled(signal.SIGTERM)
    assert isinstance(e, KeyboardInterrupt)
    assert e.signum == signal.SIGTERM
    assert str(e) == "SIGTERM"


@pytest.mark.parametrize("signum, code", [(2, 130), (15, 143), (1, 129)])
def test_interrupted_exit_code_is_128_plus_the_signal(signum, code):
    e = Interrupted("interrupted", signum)
    assert e.exit_code == code
    assert e.signal == signal_name(signum)


def test_interrupted_of_ctrl_c_does_not_name_the_signal():
    e = Interrupted.of(KeyboardInterrupt(), " after 2 iterations")
    assert str(e) == "interrupted after 2 iterations"
    assert e.exit_code == 130


def test_interrupted_of_a_signal_names_it():
    e = Interrupted.of(Signalled(signal.SIGTERM), "; the records so far are kept")
    assert str(e) == "interrupted by SIGTERM; the records so far are kept"
    assert e.signum == signal.SIGTERM and e.exit_code == 143


def test_interrupted_exit_code_is_per_instance():
    a, b = Interrupted("a", 15), Interrupted("b", 2)
    assert (a.exit_code, b.exit_code) == (143, 130)
