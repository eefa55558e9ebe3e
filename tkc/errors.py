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


class PluginError(TkcError):
    """A plugin broke its contract at run time (:mod:`tkc.contracts`); the message names the
    plugin and suggests ``tkc plugins --check``."""


class Signalled(KeyboardInterrupt):
    """SIGTERM or SIGHUP (a process manager, a scheduler, a closed terminal), raised in the main
    thread where Ctrl-C raises KeyboardInterrupt, so that both end a command the same way
    (:func:`tkc.jobguard.signals_interrupt`)."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal_name(signum))
        self.signum = signum


def signal_name(signum: int) -> str:
    import signal

    try:
        return signal.Signals(signum).name
    except ValueError:
        return f"signal {signum}"


class Interrupted(TkcError):
    """Ctrl-C (SIGINT), SIGTERM or SIGHUP; what was done so far is kept (exit code 128 + the
    signal's number: 130, 143, 129)."""

    def __init__(self, message: str, signum: int = 2) -> None:
        super().__init__(message)
        self.signum = signum
        self.exit_code = 128 + signum

    @property
    def signal(self) -> str:
        return signal_name(self.signum)

    @classmethod
    def of(cls, e: BaseException, rest: str) -> "Interrupted":
        """``interrupted<rest>`` for the KeyboardInterrupt ``e``; a signal other than SIGINT is
        named: ``interrupted by SIGTERM<rest>``."""
        signum = getattr(e, "signum", 2)
        by = "" if signum == 2 else f" by {signal_name(signum)}"
        return cls(f"interrupted{by}{rest}", signum)


class InternalError(TkcError):
    """An unexpected exception (a bug in tkc or a plugin, or the environment); its traceback is
    saved in the run folder's error.txt and not printed (exit code 1)."""

    exit_code = 1
