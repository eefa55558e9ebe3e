"""Output files that are either whole or absent, and output folders checked before work starts.

* :func:`atomic_write_text` / :func:`atomic_write_bytes` / :func:`atomic_path`: write to a
  temporary file in the same folder, then ``os.replace`` it over the target, so a crash, a full
  disk or Ctrl-C never leaves half a ``summary.json``, table or index file; the file's mode follows
  the umask (0644 under umask 022), as a plain ``open`` would give it.
* :func:`check_output_dir` / :func:`check_output_file`: one sentence (an :class:`InputError`,
  exit code 2) when a folder cannot be created or written - below a regular file, on a read-only
  filesystem, in ``/proc`` - before any work is done.
* :func:`inside` / :func:`make_dirs` / :func:`open_nofollow`: outputs stay inside their output
  folder: a path tkc writes below it (``images/``, ``demo/``, ``figures/``, a record file) is
  never a symbolic link (refused in one sentence), and a relative path read from a record,
  dataset or demonstration (:func:`relative_inside`) is neither absolute nor climbs out with ``..``.
* :func:`append_whole`: a record appended whole or not at all (a failed write, ENOSPC, is cut
  back), so a full disk never leaves a torn last line; :func:`disk_full` / :func:`disk_full_error`:
  a full disk (ENOSPC, EDQUOT) as one sentence naming the folder and what was kept.
* :func:`folder_lock`: one writer per run folder (an OS file lock, released on exit and on a crash).
* :func:`json_text`: standard JSON for records and summaries (NaN and inf written as ``null``).
* :func:`record_failure`: the traceback of an unexpected exception into ``error.txt`` of a run
  folder, and a one-sentence reason.
"""
from __future__ import annotations

import contextlib
import errno
import json
import math
import os
import tempfile
import traceback
from pathlib import Path
from typing import Any, Iterator, Mapping

from tkc.errors import FolderTaken, InputError


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yields a temporary path next to ``path``; on a clean exit it replaces ``path``, on an
    exception it is removed and ``path`` is left as it was."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp" + path.suffix, dir=path.parent)
    try:
        os.fchmod(fd, 0o666 & ~current_umask())  # mkstemp's 0600 would survive the replace
    finally:
        os.close(fd)
    try:
        yield Path(tmp)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def link_sentence(p: str | Path) -> str:
    """One sentence refusing to write through the symbolic link ``p``."""
    try:
        target = f" (to {os.readlink(p)!r})"
    except OSError:
        target = ""
    return (f"{str(p)!r} is a symbolic link{target}; tkc writes only inside its output folder and never through a "
            f"link: remove the link or choose another folder")


def relative_inside(rel: str | Path, where: str, expected: str) -> Path:
    """``rel`` as a path inside its folder, or one InputError sentence (``where holds 'rel'; expected
    ...``) when it is absolute or climbs out with ``..``."""
    p = Path(str(rel))
    if not str(rel) or p.is_absolute() or ".." in p.parts:
        raise InputError(f"{where} holds {str(rel)!r}; expected {expected} (an absolute path or '..' is refused: "
                         f"a file named there must lie inside that folder)")
    return p


def inside(root: str | Path, rel: str | Path) -> Path:
    """``root / rel`` for a file or folder tkc writes below its output folder ``root``: ``rel`` is
    relative without ``..`` and no existing part of it is a symbolic link (else one InputError)."""
    rel_p = relative_inside(rel, "an output path", "a path inside the output folder")
    p = Path(root)
    for part in rel_p.parts:
        p = p / part
        if p.is_symlink():
            raise InputError(link_sentence(p))
    return p


def make_dirs(root: str | Path, rel: str | Path) -> Path:
    """Create the folder ``root / rel`` (and those between) without following a symbolic link."""
    p = inside(root, rel)
    Path(root).mkdir(parents=True, exist_ok=True)
    q = Path(root)
    for part in Path(rel).parts:
        q = q / part
        try:
            q.mkdir()
        except FileExistsError:
            if q.is_symlink():  # planted since inside() looked
                raise InputError(link_sentence(q)) from None
            if not q.is_dir():
                raise
    return p


def open_nofollow(path: str | Path, append: bool = False, newline: str | None = None, binary: bool = False) -> Any:
    """``open(path, "a" or "w")`` that refuses (one InputError) when ``path`` is a symbolic link
    instead of writing into its target (``O_NOFOLLOW``)."""
    flags = os.O_WRONLY | os.O_CREAT | os.O_CLOEXEC | getattr(os, "O_NOFOLLOW", 0)
    flags |= os.O_APPEND if append else os.O_TRUNC
    try:
        fd = os.open(path, flags, 0o666)
    except OSError as e:
        if os.path.islink(path):
            raise InputError(link_sentence(path)) from None
        raise
    if binary:
        return os.fdopen(fd, "ab" if append else "wb", buffering=0)
    return os.fdopen(fd, "a" if append else "w", newline=newline)


def disk_full(e: BaseException) -> bool:
    """Whether ``e`` (or what it wraps) is "no space left on device" or "disk quota exceeded"."""
    while e is not None:
        if isinstance(e, OSError) and e.errno in (errno.ENOSPC, errno.EDQUOT):
            return True
        e = e.__cause__ or e.__context__  # type: ignore[assignment]
    return False


def disk_full_error(folder: str | Path, kept: str = "", hint: str = "choose another folder") -> InputError:
    """The one sentence of a full disk while writing into ``folder``; ``kept`` says what was kept."""
    return InputError(f"no space left on the disk of {str(folder)!r} (No space left on device)"
                      + (f"; {kept}" if kept else "") + f"; free some space or {hint}")


def append_whole(f: Any, data: bytes) -> None:
    """Append ``data`` to the open file ``f`` as one record: flushed and synced, or, when the write
    fails (a full disk), the file is cut back to its length before, never left with a torn record."""
    f.flush()
    fd = f.fileno()
    size = os.fstat(fd).st_size
    try:
        view = memoryview(data)
        while view:
            n = os.write(fd, view)
            view = view[n:]
        os.fsync(fd)
    except BaseException:
        with contextlib.suppress(OSError):
            os.ftruncate(fd, size)
        raise


def current_umask() -> int:
    """The process's umask (read by setting it and putting it back)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    path = Path(path)
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
    return path


def atomic_write_text(path: str | Path, text: str) -> Path:
    return atomic_write_bytes(path, text.encode())


#: the lock file of an output folder (:func:`folder_lock`)
LOCK_NAME = ".tkc-lock"
_HELD: dict[str, int] = {}  # folders this process has locked: real path -> the lock file's descriptor


@contextlib.contextmanager
def folder_lock(folder: str | Path, what: str = "run folder", hint: str = "give a new hydra.run.dir") -> Iterator[None]:
    """Hold an exclusive OS lock (``fcntl.flock``) on ``folder/.tkc-lock`` while the block runs, so
    that one process at a time writes into ``folder``; a second is refused in one sentence
    (:class:`~tkc.errors.FolderTaken`) before it writes anything. The OS releases the lock when the
    process ends, also on a crash or SIGKILL. Re-entrant within one process; the lock file holds the
    holder's pid."""
    try:
        import fcntl
    except ImportError:  # not POSIX: no lock
        yield
        return
    key = os.path.realpath(folder)
    if key in _HELD:
        yield
        return
    try:
        Path(folder).mkdir(parents=True, exist_ok=True)
        fd = os.open(os.path.join(folder, LOCK_NAME), os.O_RDWR | os.O_CREAT | os.O_CLOEXEC | getattr(os, "O_NOFOLLOW", 0),
                     0o666 & ~current_umask())
    except OSError as e:
        raise InputError(f"cannot lock the {what} {str(folder)!r} ({_why(e)}); {hint}") from None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        holder = os.pread(fd, 32, 0).decode(errors="replace").strip()
        os.close(fd)

        by = f"another tkc process (pid {holder})" if holder.isdigit() else "another tkc process"
        raise FolderTaken(f"the {what} {str(folder)!r} is in use by {by}; {hint} or wait for it to end") from None
    os.ftruncate(fd, 0)
    os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
    _HELD[key] = fd
    try:
        yield
    finally:
        del _HELD[key]
        os.close(fd)


def folder_locked(folder: str | Path) -> bool:
    """Whether a live process holds ``folder``'s lock (:func:`folder_lock`): its run is still going."""
    try:
        import fcntl

        fd = os.open(os.path.join(folder, LOCK_NAME), os.O_RDONLY | os.O_CLOEXEC | getattr(os, "O_NOFOLLOW", 0))
    except (ImportError, OSError):
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        return False
    except OSError:
        return True
    finally:
        os.close(fd)


def finite_json(obj: Any) -> Any:
    """``obj`` with every non-finite float (NaN, inf, also numpy's) replaced by None, tuples as
    lists: what :func:`json_text` writes (standard JSON has no NaN or Infinity)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, Mapping):
        return {k: finite_json(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [finite_json(v) for v in obj]
    if type(obj).__module__ == "numpy" and hasattr(obj, "item") and getattr(obj, "ndim", None) == 0:
        return finite_json(obj.item())  # a numpy scalar (np.float32(nan), np.int64(3))
    return obj


def json_text(obj: Any, indent: int | None = None) -> str:
    """Standard JSON of ``obj`` (non-finite numbers written as ``null``; never a NaN token)."""
    return json.dumps(finite_json(obj), indent=indent, allow_nan=False)


def _why(e: OSError) -> str:
    return e.strerror or type(e).__name__


def check_output_dir(path: str | Path, what: str = "output folder") -> Path:
    """Create ``path`` (with parents) and check a file can be written in it, or raise InputError."""
    p = Path(path)
    for parent in [p, *p.parents]:  # a regular file on the way
        if parent.exists() and not parent.is_dir():
            raise InputError(f"the {what} {str(p)!r} cannot be created: {str(parent)!r} is a file, not a folder; "
                             f"choose another path")
    try:
        p.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".tkc-write-test.", dir=p)
        os.close(fd)
        os.unlink(probe)
    except OSError as e:
        raise InputError(f"the {what} {str(p)!r} is not writable ({_why(e)}); choose a folder you can write to") from None
    return p


def check_output_file(path: str | Path, what: str = "output file") -> Path:
    """Check ``path`` can be written as a file: not a folder, its folder creatable and writable."""
    p = Path(path)
    if p.is_dir():
        raise InputError(f"the {what} {str(p)!r} is a folder; give a file name such as {str(p / 'out.png')!r}")
    check_output_dir(p.parent if str(p.parent) else Path("."), f"folder of the {what}")
    if p.exists() and not os.access(p, os.W_OK):
        raise InputError(f"the {what} {str(p)!r} exists and is not writable; choose another path")
    return p


def one_line(text: str, limit: int = 300) -> str:
    """The first non-empty line of ``text``, cut at a word boundary if longer than ``limit``."""
    line = next((s.strip() for s in str(text).splitlines() if s.strip()), "")
    if len(line) > limit:
        line = line[:limit].rsplit(" ", 1)[0] + " ..."
    return line


def describe_exception(e: BaseException) -> str:
    msg = one_line(str(e))
    return f"{type(e).__name__}: {msg}" if msg else type(e).__name__


def record_failure(folder: str | Path, e: BaseException) -> Path | None:
    """Write the traceback of ``e`` to ``folder/error.txt``; returns its path (None if it could not
    be written)."""
    p = Path(folder) / "error.txt"
    try:
        atomic_write_text(p, "".join(traceback.format_exception(type(e), e, e.__traceback__)))
    except OSError:
        return None
    return p


@contextlib.contextmanager
def quiet_native_stderr() -> Iterator[None]:
    """Silence what C libraries write to file descriptor 2 (libpng's "libpng error: ..." before
    tkc's own sentence about an unreadable image)."""
    import sys

    try:
        sys.stderr.flush()
        saved = os.dup(2)
    except (OSError, ValueError):  # no real fd 2 (embedded interpreters): nothing to silence
        yield
        return
    try:
        with open(os.devnull, "wb") as null:
            os.dup2(null.fileno(), 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)
