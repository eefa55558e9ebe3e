"""User-facing errors: each carries one sentence that says what is wrong and what to do.

The CLI prints ``tkc: error: <message>`` and exits non-zero for any :class:`TkcError`;
anything else (a bug in tkc or a plugin) becomes an :class:`InternalError`: one line on stderr,
the traceback in the run folder's ``error.txt``.
"""
from __future__ import annotations


class TkcError(Exception):
    """Base class of errors shown to the user as a single sentence (exit code 2)."""

    exit_code = 2


class ConfigError(TkcError):
    """A config value, override or plugin name is wrong."""


class InputError(TkcError):
    """An input file (demonstration, image, keypoints, checkpoint) is missing or invalid."""


class FolderTaken(InputError):
    """The output folder belongs to another run (it holds its records, or another process holds its
    lock): nothing is written into it, not even a summary."""


class SafetyError(TkcError):
    """A computed motion exceeds a configured bound, or a step is not confident enough."""


class HardwareError(TkcError):
    """The sensor or the robot failed; the loop has stopped."""


class Interrupted(TkcError):
    """The user pressed Ctrl-C (SIGINT); what was done so far is kept (exit code 130)."""

    exit_code = 130


class InternalError(TkcError):
    """An unexpected exception (a bug in tkc or a plugin, or the environment); its traceback is
    saved in the run folder's error.txt and not printed (exit code 1)."""

    exit_code = 1
