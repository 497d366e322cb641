"""Atomic file writes: a temporary file in the target's folder, then a rename.

A symlink is written through: the new content replaces the file the link points to (a
dangling link creates it) and the link itself stays. Several files are written all or
nothing (`write_files_atomic`). A failed write raises `WriteError`, one line naming the file.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import stat
import tempfile
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import TextIO

from ..lang.diagnostics import Diagnostic, FuzzyDslError, Severity


class WriteError(FuzzyDslError):
    """A file could not be written; nothing of it was left behind."""

    def __init__(self, path: str | os.PathLike[str], exc: OSError) -> None:
        reason = exc.strerror or str(exc)
        super().__init__([Diagnostic(Severity.ERROR, "io-write",
                                     f"cannot write '{os.fspath(path)}': {reason}", None)])


def real_target(path: str | os.PathLike[str]) -> Path:
    """Where writing `path` puts the bytes: every symlink on the way followed, made absolute."""
    return Path(os.path.realpath(os.path.abspath(os.fspath(path))))


def write_bytes_atomic(path: str | os.PathLike[str], data: bytes) -> None:
    """Write `data` to `path` so that readers see either the old or the new file, never half."""
    write_files_atomic([(path, data)])


def write_text_atomic(path: str | os.PathLike[str], text: str) -> None:
    """Write UTF-8 text atomically (see `write_bytes_atomic`)."""
    write_bytes_atomic(path, text.encode("utf-8"))


def write_files_atomic(files: Sequence[tuple[str | os.PathLike[str], bytes]]) -> None:
    """Write every (path, data) or none: all are staged as temporary files before any rename.

    Should a rename fail half way (a full disk cannot: the data is already on it), the files
    already replaced get their old content back from hard-linked backups.
    """
    created: list[Path] = []  # folders made for the outputs, removed again on failure
    staged: list[tuple[str | os.PathLike[str], Path, str]] = []
    try:
        for given, data in files:
            target = real_target(given)
            try:
                created += _make_folders(target.parent)
                staged.append((given, target, _stage(target, data)))
            except OSError as exc:
                raise WriteError(given, exc) from None
        _replace_all(staged)
    except BaseException:
        for _given, _target, tmp in staged:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
        for folder in reversed(created):
            with contextlib.suppress(OSError):
                folder.rmdir()
        raise


def _make_folders(folder: Path) -> list[Path]:
    """Create `folder` and its missing parents; the ones created, outermost first."""
    missing: list[Path] = []
    while not folder.exists():
        missing.append(folder)
        folder = folder.parent
    for f in reversed(missing):
        f.mkdir()
    return list(reversed(missing))


def _stage(target: Path, data: bytes) -> str:
    """The data in a temporary file beside `target`, with the mode `target` will have."""
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        # mkstemp makes the file 0600: give it the mode the target had (or a new file's).
        os.chmod(tmp, _mode_for(target))
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    return tmp


@contextlib.contextmanager
def open_text_atomic(path: str | os.PathLike[str]) -> Iterator[TextIO]:
    """A text stream that becomes `path` (through its symlinks) when the block ends without
    an exception, and leaves nothing behind when it raises: for outputs written in pieces,
    too large to hold in memory. OS errors become WriteError."""
    target = real_target(path)
    try:
        _make_folders(target.parent)
        mode = _mode_for(target)
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    except OSError as exc:
        raise WriteError(path, exc) from None
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="") as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, mode)  # mkstemp makes the file 0600
        os.replace(tmp, target)
    except BaseException as exc:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        if isinstance(exc, OSError):
            raise WriteError(path, exc) from None
        raise


def _replace_all(staged: list[tuple[str | os.PathLike[str], Path, str]]) -> None:
    """Rename every staged file over its target; on a failure, undo the renames done."""
    done: list[tuple[Path, str | None]] = []  # (target, backup of its old content)
    try:
        for given, target, tmp in staged:
            backup = None
            try:
                backup = _backup(target) if len(staged) > 1 else None
                os.replace(tmp, target)
            except OSError as exc:
                if backup is not None:
                    os.unlink(backup)
                raise WriteError(given, exc) from None
            done.append((target, backup))
    except BaseException:
        for target, backup in reversed(done):
            with contextlib.suppress(OSError):
                if backup is None:
                    os.unlink(target)
                else:
                    os.replace(backup, target)
        raise
    for _target, backup in done:
        if backup is not None:
            with contextlib.suppress(OSError):
                os.unlink(backup)


def _backup(target: Path) -> str | None:
    """A hard link to `target`'s current content (None when there is none to keep)."""
    if not target.exists():
        return None
    name = tempfile.mktemp(prefix=f".{target.name}.", suffix=".old", dir=target.parent)
    try:
        os.link(target, name)
    except OSError:  # a file system without hard links: keep a copy instead
        shutil.copy2(target, name)
    return name


def _mode_for(target: Path) -> int:
    try:
        return stat.S_IMODE(target.stat().st_mode)
    except FileNotFoundError:
        umask = os.umask(0)
        os.umask(umask)
        return 0o666 & ~umask
