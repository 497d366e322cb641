"""One model tree checked as `fuzzydsl compile` checks it, open documents read from memory.

The loader reads imports from disk; an import that is open in the editor is read from the
editor's text instead (`load_files(texts=...)`). Loads run one at a time (`_LOCK`): the
grammar's parser object is shared.

Parsing is most of a check's time, and a keystroke changes one file of a tree: the loader
is given a parser that remembers the last trees by (file, text), with the diagnostics they
gave (replayed on a hit). Lowering never changes a tree.
"""

from __future__ import annotations

import os
import threading
from collections import OrderedDict
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from lark import Token, Tree

from ... import api
from ...compiled import LoadedModel
from ...lang import loader
from ...lang.checks import check_model
from ...lang.diagnostics import Diagnostic, DiagnosticSink, FuzzyDslError
from ...lang.ir import Model
from ...lang.lower import FileDecls, Lowerer
from ...lang.parser import SourceText, parse_partial
from ...lang.slots import SlotTable, collect_slots

_LOCK = threading.Lock()


def file_of(shown: str) -> Path:
    """The absolute path behind a file name as diagnostics show it (relative to cwd)."""
    return Path(os.path.abspath(shown))


Parsed = tuple[Tree[Token] | None, bool, list[Diagnostic]]
_PARSED: OrderedDict[tuple[str, str], Parsed] = OrderedDict()
PARSE_CACHE_SIZE = 64
_PARSE_LOCK = threading.Lock()


def parse_cached(source: SourceText, sink: DiagnosticSink) -> tuple[Tree[Token] | None, bool]:
    """`parser.parse_partial`, remembering the last PARSE_CACHE_SIZE results."""
    key = (source.path, source.text)
    with _PARSE_LOCK:
        hit = _PARSED.get(key)
        if hit is not None:
            _PARSED.move_to_end(key)
    if hit is None:
        own = DiagnosticSink()
        tree, complete = parse_partial(source, own)
        hit = (tree, complete, own.items)
        with _PARSE_LOCK:
            _PARSED[key] = hit
            while len(_PARSED) > PARSE_CACHE_SIZE:
                _PARSED.popitem(last=False)
    sink.extend(hit[2])
    return hit[0], hit[1]


@dataclass
class Analysis:
    """What checking one root file found: diagnostics by file, and the model's parts."""

    root: Path
    diagnostics: dict[Path, list[Diagnostic]] = field(default_factory=dict)
    unplaced: list[Diagnostic] = field(default_factory=list)  # no span: shown on the root
    files: set[Path] = field(default_factory=set)
    decls: dict[Path, FileDecls] = field(default_factory=dict)
    model: Model | None = None
    slots: SlotTable | None = None


def clean_text(text: str) -> str:
    """`text` with lone surrogates (JSON allows them) replaced one for one."""
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:
        return text.encode("utf-8", "replace").decode("utf-8")
    return text


def analyse(root: Path, texts: Mapping[Path, str]) -> Analysis:
    """Load, check and compile `root` (as api.load and api.compile do), keeping diagnostics."""
    sink = DiagnosticSink()
    out = Analysis(root)
    diags: list[Diagnostic] = []
    with _LOCK:
        result = loader.load_files(root, sink, text=texts.get(root), texts=texts,
                                   parse=parse_cached)
    out.decls = {file_of(fd.path): fd for fd in result.files}
    model = result.model
    resolved = check_model(model, sink) if model is not None else {}
    diags = sink.sorted()
    if model is not None:
        out.model = model
        if not sink.errors:
            slots = collect_slots(model)
            out.slots = slots
            loaded = LoadedModel(model, slots, sink.warnings, result.sources, resolved)
            try:
                api.compile(loaded)
            except FuzzyDslError as exc:
                diags += [d for d in exc.diagnostics if d not in diags]
    # The files of the tree: those that parsed, and those that did not (they have errors).
    out.files = {root, *out.decls, *(file_of(d.span.file) for d in diags if d.span)}
    for d in diags:
        if d.span is None:
            out.unplaced.append(d)
        else:
            out.diagnostics.setdefault(file_of(d.span.file), []).append(d)
    return out


@dataclass
class FileView:
    """One open file parsed and lowered alone: its tree and declarations, errors or not."""

    text: str
    tree: Tree[Token] | None
    decls: FileDecls
    # (rule, name) of each top-level declaration -> its (start, end) offsets: IR spans
    # cover only a declaration's name.
    extents: dict[tuple[str, str], tuple[int, int]] = field(default_factory=dict)

    def extent(self, rule: str, name: str) -> tuple[int, int] | None:
        return self.extents.get((rule, name))


def view(path: Path, text: str) -> FileView:
    """Parse and lower `text` alone (what parses of it), for outline, hover and completion."""
    sink = DiagnosticSink()
    shown = loader.display_path(path)
    tree, _complete = parse_cached(SourceText(shown, text.removeprefix("\ufeff")), sink)
    decls = Lowerer(shown, sink).lower(tree) if tree is not None else FileDecls(shown)
    extents: dict[tuple[str, str], tuple[int, int]] = {}
    for item in tree.children if tree is not None else []:
        if isinstance(item, Tree) and not item.meta.empty:
            name = next((c for c in item.children
                         if isinstance(c, Token) and c.type == "NAME"), None)
            if name is not None:
                extents[(str(item.data), str(name))] = (item.meta.start_pos, item.meta.end_pos)
    return FileView(text, tree, decls, extents)
