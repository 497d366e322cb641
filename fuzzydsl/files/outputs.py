"""Where a command may write: every output checked against the rules before any work starts.

The rules (docs/cli.md, "Files a command writes"):

- No output lands on a file the command reads (the model, a file it imports, the scenario,
  settings or resumed checkpoint file), not even with --force: paths are compared after
  following symlinks, and by device and inode, so a hard link does not get round it either.
  A rewrite in place (`fmt --in-place`, `tune --in-place`) is the one exception, for the file
  it rewrites.
- An existing file is replaced only with --force (a rewrite in place needs none).
- A symlink is written through: the file it points to gets the new content and the link
  stays. A dangling link creates the file it points to, and needs no --force.
- Missing folders on the way are created; the nearest existing one must be a writable folder.
- A folder, a device or pipe, or a symlink loop is refused; so are two outputs on one file.

`plan_outputs` reports every problem at once, one line each, as one FuzzyDslError.
"""

from __future__ import annotations

import errno
import os
import stat
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from ..lang.diagnostics import Diagnostic, FuzzyDslError, Severity
from .atomic import real_target

PathLike = str | os.PathLike[str]


@dataclass(frozen=True)
class Wanted:
    """An output a command means to write: the option that named it and the path given."""

    option: str
    path: PathLike
    in_place: bool = False  # rewrites the input it was read from (fmt/tune --in-place)


@dataclass(frozen=True)
class Output:
    """A checked output: the path as given (for messages) and the real file it writes."""

    option: str
    given: str
    target: Path
    exists: bool


@dataclass(frozen=True)
class _Read:
    role: str
    real: Path
    inode: tuple[int, int] | None


def _identity(path: Path) -> tuple[int, int] | None:
    try:
        st = os.stat(path)
    except OSError:
        return None
    return (st.st_dev, st.st_ino)


def _reads(reads: Mapping[PathLike, str]) -> list[_Read]:
    return [_Read(role, real_target(p), _identity(real_target(p))) for p, role in reads.items()]


def _read_hit(target: Path, inode: tuple[int, int] | None, reads: list[_Read]) -> _Read | None:
    for r in reads:
        if r.real == target or (inode is not None and r.inode == inode):
            return r
    return None


def shown_path(path: Path) -> str:
    """A path as messages show it: relative to the working folder when inside it."""
    try:
        rel = os.path.relpath(path)
    except ValueError:
        return str(path)
    return str(path) if rel.startswith("..") else rel


_FOLDER = "folder: "


def _folder_problem(folder: Path) -> str | None:
    """Why files cannot be made in `folder` (created if missing), or None."""
    while not os.path.lexists(folder):
        folder = folder.parent
    if not folder.is_dir():
        return f"{_FOLDER}'{shown_path(folder)}' is not a folder"
    if not os.access(folder, os.W_OK | os.X_OK):
        return f"{_FOLDER}the folder '{shown_path(folder)}' is not writable"
    return None


def _problem(w: Wanted, given: str, reads: list[_Read], force: bool
             ) -> tuple[str | None, Output | None]:
    """The one-line problem with one output, or the checked output."""
    if given == "-":
        # The outputs that can go to stdout take '-' before they get here (export, import,
        # eval); for the others, a file called '-' in the working folder was never meant.
        return (f"{w.option} '-': this output cannot go to stdout; give a file name "
                "(./- for a file called '-')"), None
    try:
        os.stat(given)
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            return f"{w.option} '{given}' is a symlink loop", None
    target = real_target(given)
    exists = os.path.lexists(target)
    inode = None
    if exists:
        try:
            st = os.stat(target)
        except OSError as exc:
            return f"{w.option} '{given}' cannot be checked: {exc.strerror}", None
        if stat.S_ISDIR(st.st_mode):
            return f"{w.option} '{given}' is a folder, not a file", None
        if not stat.S_ISREG(st.st_mode):
            return f"{w.option} '{given}' is not a regular file", None
        inode = (st.st_dev, st.st_ino)
    hit = _read_hit(target, inode, reads)
    if hit is not None and not w.in_place:
        return (f"{w.option} '{given}' would overwrite {hit.role} '{shown_path(hit.real)}', "
                "which this command reads; choose another file"), None
    if exists and not force and not w.in_place:
        return f"'{given}' exists; pass --force to overwrite it", None
    folder = _folder_problem(target.parent)
    if folder is not None:
        return folder, None
    return None, Output(w.option, given, target, exists)


def plan_outputs(wanted: Iterable[Wanted], reads: Mapping[PathLike, str], force: bool
                 ) -> list[Output]:
    """Check every output against the rules above; raise one error listing every problem.

    `reads` maps each file the command reads to what it is ("the model", "the scenario
    file", ...: the messages say "would overwrite the model 'm.fz'").
    """
    known = _reads(reads)
    problems: list[str] = []
    checked: list[Output] = []
    seen: dict[Path, Output] = {}
    folders: set[str] = set()
    for w in wanted:
        given = os.fspath(w.path)
        problem, out = _problem(w, given, known, force)
        if problem is not None and problem.startswith(_FOLDER):
            if problem in folders:
                continue  # one line per folder, however many outputs it was to hold
            folders.add(problem)
            problem = f"cannot write {w.option} '{given}': {problem[len(_FOLDER):]}"
        if problem is not None:
            problems.append(problem)
            continue
        assert out is not None
        if out.target in seen:
            first = seen[out.target]
            problems.append(f"{first.option} '{first.given}' and {out.option} '{given}' "
                            "are the same file")
            continue
        seen[out.target] = out
        checked.append(out)
    if problems:
        raise FuzzyDslError([Diagnostic(Severity.ERROR, "output", p, None)
                             for p in dict.fromkeys(problems)])
    return checked


def model_reads(files: Sequence[str], root: str) -> dict[PathLike, str]:
    """What each file of a loaded model is, for `plan_outputs` (root first, then imports)."""
    root_real = real_target(root)
    roles: dict[PathLike, str] = {}
    for f in files:
        roles[f] = "the model" if real_target(f) == root_real else "the imported file"
    return roles
