"""Files to one model: read the root file, follow its imports, merge what they declare.

Imports resolve relative to the importing file and must stay inside the root file's
folder tree: a model can never read files outside the folder it was handed in.
"""

from __future__ import annotations

import errno
import os
import stat
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, TypeVar

if TYPE_CHECKING:
    from lark import Token, Tree

from . import ir
from .diagnostics import DiagnosticSink, SourceCache, Span
from .lower import FileDecls, Lowerer
from .parser import SourceText, decode_source, parse_partial

MAX_FILE_BYTES = 64 * 1024 * 1024


@dataclass
class LoadResult:
    """The merged model (None when a file could not be read or parsed) and its sources."""

    model: ir.Model | None
    files: list[FileDecls] = field(default_factory=list)
    sources: SourceCache = field(default_factory=SourceCache)


def display_path(path: Path) -> str:
    """A path as users see it in messages: relative to the working folder when inside it."""
    try:
        return os.path.relpath(path)
    except ValueError:
        return str(path)


class Unreadable(Exception):
    """A file `read_source` refuses; str() says why, a phrase for after "cannot read X: "."""


class NotARegularFile(Unreadable):
    """A pipe, socket or device: reading it could block forever or never end."""

    def __init__(self) -> None:
        super().__init__("not a regular file (a pipe, socket or device is never read)")


class FileTooLarge(Unreadable):
    """Larger than MAX_FILE_BYTES."""

    def __init__(self) -> None:
        super().__init__(f"larger than {MAX_FILE_BYTES >> 20} MiB")


def why_unreadable(exc: Unreadable | OSError) -> str:
    """Why `read_source` gave no bytes, as a phrase: every reader words it the same way."""
    return str(exc) if isinstance(exc, Unreadable) else exc.strerror or str(exc)


def source_read_error(shown: str, exc: Unreadable | OSError) -> str:
    """The message for a model file (or one `fmt` and `diff` read) that cannot be read."""
    if isinstance(exc, NotARegularFile):
        return (f"'{shown}' is not a regular file (a pipe, socket or device is never read as "
                "a model)")
    if isinstance(exc, Unreadable):
        return f"'{shown}' is {exc}"
    return f"cannot read '{shown}': {exc.strerror}"


def _resolve(path: Path) -> Path | None:
    """`path` with every symbolic link followed; None when the links loop."""
    try:
        return path.resolve()
    except (RuntimeError, OSError):  # RuntimeError until Python 3.13, OSError (ELOOP) after
        return None


def read_source(path: Path) -> bytes:
    """The bytes of a regular file; raises NotARegularFile, FileTooLarge or OSError.

    Opened without blocking and checked on the open descriptor: a named pipe opened
    for reading would otherwise wait for a writer forever.
    """
    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    with os.fdopen(fd, "rb") as f:
        info = os.fstat(fd)
        if stat.S_ISDIR(info.st_mode):
            raise IsADirectoryError(errno.EISDIR, os.strerror(errno.EISDIR), str(path))
        if not stat.S_ISREG(info.st_mode):
            raise NotARegularFile
        if info.st_size > MAX_FILE_BYTES:
            raise FileTooLarge
        data = f.read(MAX_FILE_BYTES + 1)
    if len(data) > MAX_FILE_BYTES:  # it grew after the check
        raise FileTooLarge
    return data


Parse = Callable[[SourceText, DiagnosticSink], "tuple[Tree[Token] | None, bool]"]


def load_files(root: str | os.PathLike[str], sink: DiagnosticSink,
               text: str | None = None, *, texts: Mapping[Path, str] | None = None,
               parse: Parse = parse_partial) -> LoadResult:
    """Parse `root` and every file it imports, reporting problems to `sink`.

    `text` is the root's text, `texts` any file's (by resolved path: an editor's unsaved
    buffers), read instead of the disk; `parse` turns a source into a tree (an editor
    passes one that remembers trees it parsed before)."""
    resolved = _resolve(Path(root))
    if resolved is None:
        sink.error("io", f"'{os.fspath(root)}' is a symbolic link that loops", None)
        return LoadResult(None)
    root_path = resolved
    tree_root = root_path.parent
    sources = SourceCache()
    decls: dict[Path, FileDecls] = {}
    order: list[Path] = []
    failed = False

    def visit(path: Path, chain: list[Path], at: Span | None, override: str | None) -> None:
        nonlocal failed
        if path in chain:
            loop = " -> ".join(display_path(p) for p in [*chain[chain.index(path):], path])
            sink.error("import-cycle", f"import cycle: {loop}", at)
            return
        if path in decls:
            return
        shown = display_path(path)
        if override is not None:
            data = override.encode("utf-8")
        else:
            try:
                data = read_source(path)
            except FileNotFoundError:
                sink.error("import-missing" if at else "io", f"file not found: '{shown}'", at)
                failed = True
                return
            except (Unreadable, OSError) as exc:
                sink.error("io", source_read_error(shown, exc), at)
                failed = True
                return
        source = decode_source(shown, data, sink)
        if source is None:
            failed = True
            return
        sources.add(shown, source.text)
        tree, complete = parse(source, sink)
        if not complete:
            # Lower what parsed, for its local errors; the model is not checked as a whole.
            failed = True
            if tree is not None:
                Lowerer(shown, sink).lower(tree)
            return
        assert tree is not None
        fd = Lowerer(shown, sink).lower(tree)
        decls[path] = fd
        for rel, span in fd.imports:
            target = _resolve(path.parent / rel)
            if target is None:
                sink.error("io", f"import '{rel}' is a symbolic link that loops", span)
                failed = True
                continue
            if not target.is_relative_to(tree_root):
                sink.error("import-escape", f"import '{rel}' leaves the model's folder "
                           f"'{display_path(tree_root)}'", span,
                           "imports must stay inside the folder of the root model file")
                continue
            if not rel.endswith(".fz"):
                sink.error("import-missing", f"import '{rel}' is not a .fz file", span)
                continue
            visit(target, [*chain, path], span, (texts or {}).get(target))
        order.append(path)

    visit(root_path, [], None, text if text is not None else (texts or {}).get(root_path))
    files = [decls[p] for p in order]
    if failed or not files:
        return LoadResult(None, files, sources)
    return LoadResult(merge(files, display_path(root_path), sink), files, sources)


N = TypeVar("N", bound=ir.Node)


def merge(files: list[FileDecls], root: str, sink: DiagnosticSink) -> ir.Model:
    """One model from every file's declarations; a name declared twice is an error."""
    variables: dict[str, ir.Variable] = {}
    const_sets: dict[str, ir.ConstSet] = {}
    tables: dict[str, ir.Table] = {}
    controllers: dict[str, ir.Controller] = {}
    systems: dict[str, ir.System] = {}
    first_seen: dict[str, Span | None] = {}

    def add(kind: str, name: str, node: N, into: dict[str, N]) -> None:
        key = f"{kind}:{name}"
        if key in first_seen:
            prev = first_seen[key]
            where = f" (first at {prev.file}:{prev.line})" if prev else ""
            sink.error("duplicate", f"{kind} '{name}' is declared twice{where}", node.span)
            return
        first_seen[key] = node.span
        into[name] = node

    for fd in files:
        for v in fd.variables:
            add("variable", v.name, v, variables)
        for c in fd.const_sets:
            add("constant set", c.name, c, const_sets)
        for t in fd.tables:
            add("table", t.name, t, tables)
        for k in fd.controllers:
            add("controller", k.name, k, controllers)
        for s in fd.systems:
            add("system", s.name, s, systems)
    root_decls = files[-1]  # the root file is visited last (imports first)
    main = None
    if root_decls.systems:
        main = root_decls.systems[-1].name
    elif root_decls.controllers:
        main = root_decls.controllers[-1].name
    elif systems:
        main = list(systems)[-1]
    elif controllers:
        main = list(controllers)[-1]
    return ir.Model(
        root=root, files=[fd.path for fd in files], variables=variables,
        const_sets=const_sets, tables=tables, controllers=controllers, systems=systems,
        main=main, broken_tables=frozenset(n for fd in files for n in fd.broken_tables),
        expectations=[e for fd in files for e in fd.expectations],
        constraints=[c for fd in files for c in fd.constraints],
    )
