"""Output files that lose nothing: checked before any work, written under a temporary name, renamed when done.

Rules (docs/scenario-format.md, "Outputs"):

- **Where.** A path given on the command line (``--out``, ``--rrd``, ``--plot``) is used as given. A path written
  in a file (a scenario's ``run.output``) is relative to that file's folder and may not leave it
  (:func:`file_output`): an absolute path, a ``..`` or a symbolic link that leads out is an error naming the key.
- **No silent overwrite.** An existing file is replaced only with ``force`` (``--force``); a folder, a special
  file (a device, a pipe) or a path under a file is never an output (:func:`check_output`).
- **Whole or marked.** :class:`OutputFile` writes to ``.NAME.flexflight-PID-RANDOM.part`` in the same folder
  and renames it onto ``NAME`` when the command succeeds, so ``NAME`` holds either a complete output or what it
  held before. When the command fails or is interrupted, what was written is kept as ``STEM.partial.SUFFIX``
  (``hale_gust.partial.csv``; ``STEM.partial-2.SUFFIX`` and so on when that exists: a partial never replaces
  anything) and a CSV gets a last line ``# partial: WHY`` (:data:`PARTIAL_MARK`). Nothing written, nothing kept.
- **Killed writers.** The ``.part`` file is locked (``flock``) while its writer lives. A writer killed outright
  (SIGKILL, a power cut) leaves it behind, unlocked: the next :class:`OutputFile` in that folder turns it into a
  partial (``# partial: left unfinished by a process that was killed``) (:func:`recover_stale`).
"""

from __future__ import annotations

import os
import re
import secrets
import time
from pathlib import Path

from flexflight.errors import InputError
from flexflight.interrupts import deferred

try:
    import fcntl
except ImportError:  # pragma: no cover - not POSIX: no locks, no recovery of killed writers' files
    fcntl = None

#: the first characters of the last line of a partial CSV
PARTIAL_MARK = "# partial: "
#: suffixes of outputs that get the trailer (text tables); others are only renamed
TEXT_SUFFIXES = (".csv",)
_PART = re.compile(r"^\.(?P<name>.+)\.flexflight-\d+-[0-9a-f]{8}\.part$")
#: an unlocked in-progress file younger than this may be one whose writer is still taking its lock
_STALE_AGE_S = 2.0


def file_output(value, *, source: str, key: str, base_dir) -> Path:
    """The output path ``value`` named at ``key`` of the file ``source``: relative to ``base_dir`` (the file's
    folder) and inside it; anything else is one InputError naming the key."""
    expected = ("a path relative to the file's folder that stays inside it (no absolute path, no '..'; "
                "give other places on the command line, e.g. --out)")
    if not isinstance(value, str) or not value or "\x00" in value:
        raise InputError(source, key, expected, value, has_got=True)
    p = Path(value)
    if p.is_absolute() or ".." in p.parts or value.startswith("~"):
        raise InputError(source, key, expected, value)
    base = Path(base_dir).resolve()
    full = base / p
    if not full.resolve().is_relative_to(base):
        raise InputError(source, key, "a path that stays inside the file's folder (it leads out through a "
                         "symbolic link)", value)
    return full


def check_output(path, *, source: str = "command line", key: str = "--out", force: bool = False) -> Path:
    """``path`` as an output file, checked before any work: its folder exists and is writable, it is no folder
    or special file, and it does not exist unless ``force``. The null device (``/dev/null``) is always accepted:
    it asks for the output to be discarded. Returns it as an absolute path."""
    path = Path(os.path.abspath(os.fspath(path)))
    got = str(path)
    if is_null(path):
        return path
    if path.is_dir():
        raise InputError(source, key, "a file name, not a folder", got)
    folder = path.parent
    if not folder.is_dir():
        up = folder
        while not up.exists() and up != up.parent:
            up = up.parent
        if up.exists() and not up.is_dir():
            raise InputError(source, key, f"a file in a folder ({up} is a file)", got)
        raise InputError(source, key, f"a file in an existing folder ({folder} does not exist)", got)
    if not os.access(folder, os.W_OK | os.X_OK):
        raise InputError(source, key, f"a file in a folder you can write to ({folder} is not writable)", got)
    if path.exists() or path.is_symlink():
        if not force:
            raise InputError(source, key, "a file that does not exist yet (it does: --force replaces it)", got)
        if path.exists() and not path.is_file():
            raise InputError(source, key, "a regular file to replace (not a device, pipe or socket)", got)
    return path


def is_null(path) -> bool:
    """Whether ``path`` is the null device: an output that is discarded."""
    return os.fspath(path) == os.devnull


def partial_name(path, tag: str = "partial") -> Path:
    """The first free name of ``STEM.TAG.SUFFIX``, ``STEM.TAG-2.SUFFIX``, ... beside ``path`` (a partial's)."""
    path = Path(path)
    for k in range(1, 10000):
        cand = path.with_name(f"{path.stem}.{tag}{'' if k == 1 else f'-{k}'}{path.suffix}")
        if not (cand.exists() or cand.is_symlink()):
            return cand
    raise InputError(str(path.parent), "<folder>", f"fewer than 10000 {tag} outputs of one name")


def reason_of(exc) -> str:
    """Why a command stopped, for a partial's trailer."""
    if exc is None:
        return "stopped"
    status = getattr(exc, "exit_status", None)
    text = str(exc) or type(exc).__name__
    if type(exc).__name__ == "Interrupted" or isinstance(exc, KeyboardInterrupt):
        text = text if str(exc) else "interrupted"
    elif status is None:
        text = f"failed: {type(exc).__name__}: {text}"
    return text + (f" (exit status {status})" if status is not None else "")


def _lock(fd) -> bool:
    """An exclusive lock on ``fd`` without waiting; False when another process holds it."""
    if fcntl is None:
        return True
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        return True
    except OSError:
        return False


def _mark(fd, reason: str) -> None:
    """Append the partial trailer to the text file open at ``fd`` (after a newline if the last row lacks one)."""
    size = os.lseek(fd, 0, os.SEEK_END)
    head = b""
    if size:
        os.lseek(fd, size - 1, os.SEEK_SET)
        if os.read(fd, 1) != b"\n":
            head = b"\n"
        os.lseek(fd, 0, os.SEEK_END)
    os.write(fd, head + (PARTIAL_MARK + " ".join(reason.split()) + "\n").encode())


def recover_stale(folder) -> list[Path]:
    """Turn the in-progress files of killed writers in ``folder`` into partials; returns the partials made."""
    made = []
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return made
    for e in entries:
        m = _PART.match(e.name)
        if m is None or not e.is_file(follow_symlinks=False):
            continue
        try:
            if time.time() - e.stat(follow_symlinks=False).st_mtime < _STALE_AGE_S:
                continue
            fd = os.open(e.path, os.O_RDWR | getattr(os, "O_NOFOLLOW", 0))
        except OSError:
            continue
        try:
            if not _lock(fd):
                continue  # its writer is alive
            target = Path(folder) / m.group("name")
            if os.fstat(fd).st_size == 0:
                os.unlink(e.path)
                continue
            if target.suffix.lower() in TEXT_SUFFIXES:
                _mark(fd, "left unfinished by a process that was killed (found by a later flexflight command)")
            dest = partial_name(target)
            os.rename(e.path, dest)
            made.append(dest)
        except OSError:
            continue
        finally:
            os.close(fd)
    return made


class OutputFile:
    """An output written under a temporary name in its folder (see the module docstring).

    ``with OutputFile(path, force=...) as out:`` write to ``out.fh`` (text with ``newline=""``, or binary with
    ``text=False``) or have another library write to ``out.temp``; the block's normal end renames the file onto
    ``path`` (:meth:`commit`), an exception keeps what was written as a partial (:meth:`keep_partial`) and adds it
    to the exception's ``partial_outputs``. ``source`` and ``key`` name the option in errors.
    """

    def __init__(self, path, *, force: bool = False, text: bool | None = None, source: str = "command line",
                 key: str = "--out"):
        self.path = check_output(path, source=source, key=key, force=force)
        self.force, self.source, self.key = force, source, key
        if text is None:  # by the suffix; the null device takes what a history is written as: text
            text = is_null(self.path) or self.path.suffix.lower() in TEXT_SUFFIXES
        self.text = text
        self.state = "open"  # then "committed", "partial" or "discarded" (nothing was written)
        self.final = None  # where the output ended: path, a partial, or None
        self._mode = None
        if is_null(self.path):  # discarded: written straight to the device, nothing renamed or kept
            self.recovered, self.temp = [], self.path
            self.fh = open(self.path, "w", newline="", encoding="utf-8") if self.text else open(self.path, "wb")
            return
        self.recovered = recover_stale(self.path.parent)
        name = f".{self.path.name}.flexflight-{os.getpid()}-{secrets.token_hex(4)}.part"
        self.temp = self.path.with_name(name)
        try:
            fd = os.open(self.temp, os.O_RDWR | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0), 0o666)
        except OSError as exc:
            raise InputError(source, key, f"a file that can be created ({exc.strerror})", str(self.path)) from None
        _lock(fd)
        if self.path.is_file():  # a replaced file keeps its permissions
            self._mode = self.path.stat().st_mode & 0o7777
        self.fh = os.fdopen(fd, "w", newline="", encoding="utf-8") if self.text else os.fdopen(fd, "wb")

    def __enter__(self):
        return self

    def __exit__(self, et, ev, tb):
        if et is None:
            self.commit()
        else:
            kept = self.keep_partial(reason_of(ev))
            if kept is not None and ev is not None:
                try:
                    ev.partial_outputs = (*getattr(ev, "partial_outputs", ()), kept)
                except AttributeError:  # pragma: no cover - an exception without a __dict__
                    pass
        return False

    def _close(self) -> int:
        """Flush and sync the file (it stays open: its lock); its size."""
        fh = self.fh
        fh.flush()
        os.fsync(fh.fileno())
        if self._mode is not None:
            os.chmod(fh.fileno(), self._mode)
        return os.fstat(fh.fileno()).st_size

    def _place(self) -> bool:
        """The temporary file onto ``path``; False when ``path`` exists and may not be replaced."""
        if self.force:
            os.replace(self.temp, self.path)
            return True
        try:
            os.link(self.temp, self.path)  # fails if the name exists: no overwrite, even in a race
        except FileExistsError:
            return False
        except OSError:  # a file system without hard links
            if self.path.exists():
                return False
            os.replace(self.temp, self.path)
            return True
        os.unlink(self.temp)
        return True

    def commit(self) -> Path:
        """The finished output onto its name: atomically, and only over an existing file with ``force``."""
        if self.state != "open":
            return self.final
        if is_null(self.path):
            self.fh.close()
            self.state, self.final = "committed", self.path
            return self.path
        with deferred():
            self._close()
            placed = self._place()
            if not placed:
                kept = partial_name(self.path, "new")
                os.replace(self.temp, kept)
            self.fh.close()
        self.state, self.final = ("committed", self.path) if placed else ("partial", kept)
        if not placed:
            raise InputError(self.source, self.key, f"a file nobody else creates while this command runs (it "
                             f"appeared meanwhile and is left as it is; this output is in {kept})", str(self.path))
        return self.path

    def keep_partial(self, reason: str) -> Path | None:
        """Keep what was written as a partial marked with ``reason``; None (and no file) when nothing was."""
        if self.state != "open":
            return self.final if self.state == "partial" else None
        if is_null(self.path):
            self.fh.close()
            self.state = "discarded"
            return None
        with deferred():
            size = self._close()
            if size == 0:
                self.fh.close()
                os.unlink(self.temp)
                self.state = "discarded"
                return None
            if self.text:
                _mark(self.fh.fileno(), reason)
            self.fh.close()
            kept = partial_name(self.path)
            os.rename(self.temp, kept)
        self.state, self.final = "partial", kept
        return kept


class OutputStream:
    """A text stream the caller owns (a sweep case's history in memory) behind the :class:`OutputFile` interface:
    an exception appends the partial trailer to it when anything was written, and nothing is renamed."""

    text = True

    def __init__(self, fh):
        self.fh = fh
        self.path = None

    def __enter__(self):
        return self

    def __exit__(self, et, ev, tb):
        if et is not None and self.fh.tell() > 0:
            self.fh.write(PARTIAL_MARK + " ".join(reason_of(ev).split()) + "\n")
        return False


def write_atomic(path, data) -> Path:
    """``data`` (text or bytes) to ``path`` through a temporary file in its folder, renamed over it: a small file
    the caller owns (a sweep's manifest, a case's history, an envelope plot) is replaced whole, never half-written."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.flexflight-{os.getpid()}-{secrets.token_hex(4)}.part")
    binary = isinstance(data, (bytes, bytearray))
    with deferred():
        try:
            with open(tmp, "xb" if binary else "x", **({} if binary else {"encoding": "utf-8", "newline": ""})) as fh:
                _lock(fh.fileno())  # not a killed writer's leftover (recover_stale)
                fh.write(data)
                fh.flush()
                os.fsync(fh.fileno())
            os.replace(tmp, path)
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise
    return path


__all__ = ["OutputFile", "OutputStream", "check_output", "file_output", "partial_name", "recover_stale", "reason_of",
           "write_atomic", "PARTIAL_MARK"]
