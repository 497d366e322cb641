"""The pygls server: documents kept under the project's line rule, checks off the loop.

Every open document that no other open document imports is a root: checking it (load,
checks, compile, as `fuzzydsl compile` does) gives the diagnostics of every file in its
tree. A change re-checks the roots whose trees hold the changed file. Checks run on one
worker thread, newest text first: a change that arrives while a check runs supersedes it,
so requests never wait on a long check (they read the last finished one).
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

from lsprotocol import types as lsp
from pygls.exceptions import JsonRpcException
from pygls.lsp.server import LanguageServer
from pygls.protocol import LanguageServerProtocol, lsp_method
from pygls.uris import from_fs_path, to_fs_path

from ... import __version__
from ...lang.diagnostics import Diagnostic, FuzzyDslError, Severity, Span
from ...lang.loader import display_path
from ...lang.lower import FileDecls
from ...review.fmt import format_checked
from . import features, rename, semantic
from .analysis import Analysis, FileView, analyse, clean_text, file_of, view
from .isolated import analyse_isolated
from .positions import LineIndex

log = logging.getLogger("fuzzydsl.editor.lsp")
SYNC_PARSE_LIMIT = 200_000  # characters a request may parse itself (a few tens of ms)
R = TypeVar("R")


class Document:
    """An open document: its text (lone surrogates replaced), version and lines."""

    def __init__(self, uri: str, path: Path, text: str, version: int) -> None:
        self.uri, self.path, self.version = uri, path, version
        self._last_view: FileView | None = FileView("", None, FileDecls(display_path(path)))
        self.set_text(text)

    def set_text(self, text: str, lines: LineIndex | None = None) -> None:
        self.text = clean_text(text)
        self.lines = lines if lines is not None and self.text is text else LineIndex(self.text)
        self._view: FileView | None = None

    def apply(self, change: Any) -> None:
        if isinstance(change, lsp.TextDocumentContentChangePartial):
            start = self.lines.offset(change.range.start.line, change.range.start.character)
            end = max(start, self.lines.offset(change.range.end.line,
                                               change.range.end.character))
            lines = LineIndex.edited(self.lines, start, end, change.text)
            self.set_text(lines.text, lines)
        else:
            self.set_text(change.text)

    @property
    def view(self) -> FileView:
        """The parsed text; for a long text not parsed yet, the last one parsed (the worker
        parses it: a request never waits seconds on a 10 MB paste)."""
        if self._view is None:
            if len(self.text) > SYNC_PARSE_LIMIT and self._last_view is not None:
                return self._last_view
            self.set_view(self.text, view(self.path, self.text))
        assert self._view is not None
        return self._view

    def set_view(self, text: str, parsed: FileView) -> None:
        if text is self.text:
            self._view = self._last_view = parsed


class Protocol(LanguageServerProtocol):
    """pygls's protocol with its own document store left out: ours follows our line rule."""

    @lsp_method(lsp.TEXT_DOCUMENT_DID_OPEN)
    def lsp_text_document__did_open(self, params: lsp.DidOpenTextDocumentParams) -> Any:
        handler = self.fm.features.get(lsp.TEXT_DOCUMENT_DID_OPEN)
        if handler is not None:
            yield handler, (params,), None

    @lsp_method(lsp.TEXT_DOCUMENT_DID_CHANGE)
    def lsp_text_document__did_change(self, params: lsp.DidChangeTextDocumentParams) -> Any:
        handler = self.fm.features.get(lsp.TEXT_DOCUMENT_DID_CHANGE)
        if handler is not None:
            yield handler, (params,), None

    @lsp_method(lsp.TEXT_DOCUMENT_DID_CLOSE)
    def lsp_text_document__did_close(self, params: lsp.DidCloseTextDocumentParams) -> Any:
        handler = self.fm.features.get(lsp.TEXT_DOCUMENT_DID_CLOSE)
        if handler is not None:
            yield handler, (params,), None


class FzServer(LanguageServer):
    def __init__(self) -> None:
        super().__init__("fuzzydsl", __version__, protocol_cls=Protocol,
                         text_document_sync_kind=lsp.TextDocumentSyncKind.Incremental)
        self.docs: dict[str, Document] = {}
        self.analyses: dict[Path, Analysis] = {}
        self.published: dict[str, list[lsp.Diagnostic]] = {}
        # roots whose last check failed inside the server: the error's one-line text, shown
        # on the file so the user is not left with stale or no diagnostics and no reason
        self.failed: dict[Path, str] = {}
        self._dirty: set[Path] = set()
        self._running = False

    # ---- documents ------------------------------------------------------------------
    def doc_at(self, path: Path) -> Document | None:
        return next((d for d in self.docs.values() if d.path == path), None)

    def texts(self) -> dict[Path, str]:
        return {d.path: d.text for d in self.docs.values()}

    def roots(self) -> set[Path]:
        """Open documents no other open document's tree holds."""
        paths = {d.path for d in self.docs.values()}
        held = {f for a in self.analyses.values() if a.root in paths
                for f in a.files if f != a.root}
        return {p for p in paths if p not in held}

    def tree_views(self, doc: Document) -> list[FileView]:
        """The parsed files of every checked tree holding `doc` (open ones from memory)."""
        trees = [a for a in self.analyses.values() if doc.path in a.files]
        paths = sorted({p for a in trees for p in a.files} | {doc.path})
        views = []
        for path in paths:
            open_doc = self.doc_at(path)
            views.append(open_doc.view if open_doc is not None
                         else view(path, self.text_of(path)))
        return views

    def names_for(self, doc: Document) -> features.Names:
        tree = next((a for a in self.analyses.values() if doc.path in a.files), None)
        decls = [fd for p, fd in tree.decls.items() if p != doc.path] if tree else []
        return features.Names.of([*decls, doc.view.decls], tree.slots if tree else None)

    # ---- checking -------------------------------------------------------------------
    def changed(self, path: Path) -> None:
        """Schedule a check of every root whose tree holds `path`."""
        self._dirty.add(path)
        if not self._running:
            self._running = True
            asyncio.get_running_loop().create_task(self._check_loop())

    async def _check_loop(self) -> None:
        loop = asyncio.get_running_loop()
        try:
            while self._dirty:
                dirty, self._dirty = self._dirty, set()
                roots = self.roots()
                todo = {r for r in roots if r in dirty or r not in self.analyses
                        or self.analyses[r].files & dirty}
                texts = self.texts()
                for root in sorted(todo):
                    if root in self._dirty:
                        continue  # superseded: the next round checks the newer text
                    try:
                        result = await self._analyse(root, texts)
                    except Exception as exc:  # an internal error: logged, the server goes on
                        log.exception("checking %s failed", root)
                        self.analyses.pop(root, None)
                        self.failed[root] = f"{type(exc).__name__}: {exc}"
                        continue
                    if result is None:
                        continue  # superseded: the next round checks the newer text
                    self.failed.pop(root, None)
                    if root in {d.path for d in self.docs.values()}:
                        self.analyses[root] = result
                if not self._dirty:
                    for stale in set(self.analyses) - self.roots():
                        del self.analyses[stale]
                    for stale in set(self.failed) - self.roots():
                        del self.failed[stale]
                    self.publish()
                    for doc in list(self.docs.values()):
                        if doc._view is None and not self._dirty:
                            text = doc.text
                            try:
                                parsed = await loop.run_in_executor(None, view, doc.path, text)
                            except Exception:
                                log.exception("parsing %s failed", doc.path)
                                continue
                            doc.set_view(text, parsed)
        finally:
            self._running = False
            if self._dirty:
                self.changed(next(iter(self._dirty)))

    async def _analyse(self, root: Path, texts: dict[Path, str]) -> Analysis | None:
        """`analyse` on the worker thread; with a long open text, in a child process that a
        change to the tree kills (None then)."""
        long = [p for p, t in texts.items() if len(t) > SYNC_PARSE_LIMIT]
        if not long:
            return await asyncio.get_running_loop().run_in_executor(None, analyse, root, texts)
        tree = {root} | (self.analyses[root].files if root in self.analyses else set())
        sent = dict(texts)
        done = await analyse_isolated(root, texts, long, lambda: bool(self._dirty & tree))
        if done is None:
            return None
        result, views = done
        for path, parsed in views.items():
            doc = self.doc_at(path)
            if doc is not None and doc.text == sent[path]:
                doc.set_view(doc.text, parsed)
        return result

    def publish(self) -> None:
        by_file: dict[Path, list[Diagnostic]] = {}
        for a in self.analyses.values():
            for path, diags in a.diagnostics.items():
                into = by_file.setdefault(path, [])
                into += [d for d in diags if d not in into]
            if a.unplaced:
                into = by_file.setdefault(a.root, [])
                into += [d for d in a.unplaced if d not in into]
        for path, reason in self.failed.items():
            by_file.setdefault(path, []).append(Diagnostic(
                Severity.ERROR, "internal", f"internal error of the language server while "
                f"checking this file ({reason}); its log has the details, and `fuzzydsl "
                "compile` may say more", None))
        fresh: dict[str, list[lsp.Diagnostic]] = {}
        for path, diags in by_file.items():
            uri = from_fs_path(str(path)) or path.as_uri()
            fresh[uri] = [self.to_lsp(path, d) for d in diags]
        open_uris = {d.uri for d in self.docs.values()}
        for uri in set(self.published) | set(fresh) | open_uris:
            new = fresh.get(uri, [])
            if uri in open_uris or self.published.get(uri) != new:
                version = next((d.version for d in self.docs.values() if d.uri == uri), None)
                self.text_document_publish_diagnostics(lsp.PublishDiagnosticsParams(
                    uri=uri, diagnostics=new, version=version))
        self.published = fresh

    def text_of(self, path: Path) -> str:
        doc = self.doc_at(path)
        if doc is not None:
            return doc.text
        try:
            return path.read_bytes().decode("utf-8", errors="replace")
        except OSError:
            return ""

    def range_of(self, path: Path, span: Span | None) -> lsp.Range:
        if span is None:
            return lsp.Range(lsp.Position(0, 0), lsp.Position(0, 0))
        text = self.text_of(path)
        doc = self.doc_at(path)
        lines = doc.lines if doc is not None else LineIndex(text)
        bom = 1 if text.startswith("\ufeff") else 0  # the loader's offsets skip it
        s = lines.position(span.start + bom)
        e = lines.position(max(span.end, span.start) + bom)
        return lsp.Range(lsp.Position(*s), lsp.Position(*e))

    def to_lsp(self, path: Path, d: Diagnostic) -> lsp.Diagnostic:
        rng = self.range_of(path, d.span)
        related = None
        if d.hint:
            uri = from_fs_path(str(path)) or path.as_uri()
            related = [lsp.DiagnosticRelatedInformation(lsp.Location(uri, rng),
                                                        f"hint: {d.hint}")]
        severity = {Severity.ERROR: lsp.DiagnosticSeverity.Error,
                    Severity.WARNING: lsp.DiagnosticSeverity.Warning}.get(
                        d.severity, lsp.DiagnosticSeverity.Information)
        return lsp.Diagnostic(range=rng, message=d.message, severity=severity, code=d.code,
                              source="fuzzydsl", related_information=related)

    def location(self, span: Span) -> lsp.Location:
        path = file_of(span.file)
        return lsp.Location(from_fs_path(str(path)) or path.as_uri(), self.range_of(path, span))


server = FzServer()


def _doc(ls: FzServer, uri: str) -> Document | None:
    return ls.docs.get(uri)


@server.feature(lsp.TEXT_DOCUMENT_DID_OPEN)
def did_open(ls: FzServer, params: lsp.DidOpenTextDocumentParams) -> None:
    td = params.text_document
    path = Path(to_fs_path(td.uri) or td.uri).resolve()
    ls.docs[td.uri] = Document(td.uri, path, td.text, td.version)
    ls.changed(path)


@server.feature(lsp.TEXT_DOCUMENT_DID_CHANGE)
def did_change(ls: FzServer, params: lsp.DidChangeTextDocumentParams) -> None:
    doc = _doc(ls, params.text_document.uri)
    if doc is None:
        return
    for change in params.content_changes:
        doc.apply(change)
    doc.version = params.text_document.version
    ls.changed(doc.path)


@server.feature(lsp.TEXT_DOCUMENT_DID_SAVE)
def did_save(ls: FzServer, params: lsp.DidSaveTextDocumentParams) -> None:
    doc = _doc(ls, params.text_document.uri)
    if doc is not None:
        ls.changed(doc.path)


@server.feature(lsp.TEXT_DOCUMENT_DID_CLOSE)
def did_close(ls: FzServer, params: lsp.DidCloseTextDocumentParams) -> None:
    doc = ls.docs.pop(params.text_document.uri, None)
    if doc is not None:
        ls.analyses.pop(doc.path, None)
        ls.changed(doc.path)


@server.feature(lsp.WORKSPACE_DID_CHANGE_WATCHED_FILES)
def did_change_watched(ls: FzServer, params: lsp.DidChangeWatchedFilesParams) -> None:
    for change in params.changes:
        ls.changed(Path(to_fs_path(change.uri) or change.uri).resolve())


def _with_doc(uri: str, fn: Callable[[Document], R], default: R) -> R:
    doc = server.docs.get(uri)
    return fn(doc) if doc is not None else default


@server.feature(lsp.TEXT_DOCUMENT_HOVER)
def hover(ls: FzServer, params: lsp.HoverParams) -> lsp.Hover | None:
    def run(doc: Document) -> lsp.Hover | None:
        offset = doc.lines.offset(params.position.line, params.position.character)
        found = features.hover(doc.view, ls.names_for(doc), offset)
        if found is None:
            return None
        text, target = found
        s, e = doc.lines.position(target.start), doc.lines.position(target.end)
        return lsp.Hover(lsp.MarkupContent(lsp.MarkupKind.Markdown, text),
                         lsp.Range(lsp.Position(*s), lsp.Position(*e)))
    return _with_doc(params.text_document.uri, run, None)


@server.feature(lsp.TEXT_DOCUMENT_DEFINITION)
def definition(ls: FzServer, params: lsp.DefinitionParams) -> lsp.Location | None:
    def run(doc: Document) -> lsp.Location | None:
        offset = doc.lines.offset(params.position.line, params.position.character)
        target = features.target_at(doc.view.tree, doc.view.decls, offset, doc.view.extents)
        if target is not None and target.kind == "file":
            path = (doc.path.parent / target.name).resolve()
            return lsp.Location(from_fs_path(str(path)) or path.as_uri(),
                                lsp.Range(lsp.Position(0, 0), lsp.Position(0, 0)))
        span = features.definition(doc.view, ls.names_for(doc), offset)
        return ls.location(span) if span is not None else None
    return _with_doc(params.text_document.uri, run, None)


_KINDS = {"variable": lsp.SymbolKind.Variable, "term": lsp.SymbolKind.EnumMember,
          "const_set": lsp.SymbolKind.Enum, "const": lsp.SymbolKind.Constant,
          "table": lsp.SymbolKind.Struct, "controller": lsp.SymbolKind.Class,
          "port": lsp.SymbolKind.Field, "system": lsp.SymbolKind.Module,
          "instance": lsp.SymbolKind.Object}


@server.feature(lsp.TEXT_DOCUMENT_DOCUMENT_SYMBOL)
def document_symbols(ls: FzServer, params: lsp.DocumentSymbolParams
                     ) -> list[lsp.DocumentSymbol]:
    def run(doc: Document) -> list[lsp.DocumentSymbol]:
        def rng(start: int, end: int) -> lsp.Range:
            return lsp.Range(lsp.Position(*doc.lines.position(start)),
                             lsp.Position(*doc.lines.position(end)))
        out = []
        for name, kind, span, (start, end), children in features.symbols(doc.view):
            kids = [lsp.DocumentSymbol(n, _KINDS[k], rng(s.start, s.end), rng(s.start, s.end))
                    for n, k, s in children]
            out.append(lsp.DocumentSymbol(name, _KINDS[kind], rng(start, end),
                                          rng(span.start, span.end), children=kids or None))
        return out
    return _with_doc(params.text_document.uri, run, [])


@server.feature(lsp.TEXT_DOCUMENT_FORMATTING)
async def formatting(ls: FzServer, params: lsp.DocumentFormattingParams) -> list[lsp.TextEdit]:
    """`fuzzydsl fmt`'s text as one edit, formatted off the loop (a long text takes its
    parse seconds: the other requests are answered meanwhile)."""
    doc = ls.docs.get(params.text_document.uri)
    if doc is None:
        return []
    text, lines = doc.text, doc.lines
    try:
        out = await asyncio.get_running_loop().run_in_executor(
            None, format_checked, text, display_path(doc.path))
    except FuzzyDslError:
        return []  # the diagnostics already say why
    if out == text:
        return []
    return [lsp.TextEdit(lsp.Range(lsp.Position(0, 0), lsp.Position(*lines.end())), out)]


_COMPLETION_KINDS = {"term": lsp.CompletionItemKind.EnumMember,
                     "constant": lsp.CompletionItemKind.Constant,
                     "shape": lsp.CompletionItemKind.Function,
                     "keyword": lsp.CompletionItemKind.Keyword}


@server.feature(lsp.TEXT_DOCUMENT_COMPLETION,
                lsp.CompletionOptions(trigger_characters=[" ", "|"]))
def completion(ls: FzServer, params: lsp.CompletionParams) -> lsp.CompletionList:
    def run(doc: Document) -> lsp.CompletionList:
        offset = doc.lines.offset(params.position.line, params.position.character)
        items = [lsp.CompletionItem(label, kind=_COMPLETION_KINDS[kind], detail=detail or None,
                                    sort_text=f"{i:04d}")
                 for i, (label, kind, detail) in
                 enumerate(features.completions(doc.view, ls.names_for(doc), offset))]
        return lsp.CompletionList(is_incomplete=False, items=items)
    return _with_doc(params.text_document.uri, run, lsp.CompletionList(False, []))


@server.feature(lsp.TEXT_DOCUMENT_FOLDING_RANGE)
def folding(ls: FzServer, params: lsp.FoldingRangeParams) -> list[lsp.FoldingRange]:
    def run(doc: Document) -> list[lsp.FoldingRange]:
        out = []
        for _name, _kind, _span, (start, end), _children in features.symbols(doc.view):
            first, last = doc.lines.position(start)[0], doc.lines.position(end)[0]
            if last > first:
                out.append(lsp.FoldingRange(first, last))
        return out
    return _with_doc(params.text_document.uri, run, [])


@server.feature(lsp.TEXT_DOCUMENT_REFERENCES)
def references(ls: FzServer, params: lsp.ReferenceParams) -> list[lsp.Location]:
    """Every use of the declaration under the cursor in the files of its model tree."""
    def run(doc: Document) -> list[lsp.Location]:
        offset = doc.lines.offset(params.position.line, params.position.character)
        names = ls.names_for(doc)
        decl = features.definition(doc.view, names, offset)
        if decl is None:
            return []
        found = features.references(ls.tree_views(doc), names, decl,
                                    params.context.include_declaration)
        out = []
        for shown, start, end in found:
            path = file_of(shown)
            span = Span(file=shown, line=1, column=1, end_line=1, end_column=1, start=start,
                        end=end)
            out.append(lsp.Location(from_fs_path(str(path)) or path.as_uri(),
                                    ls.range_of(path, span)))
        return out
    return _with_doc(params.text_document.uri, run, [])


@server.feature(lsp.TEXT_DOCUMENT_CODE_ACTION,
                lsp.CodeActionOptions(code_action_kinds=[lsp.CodeActionKind.QuickFix]))
def code_action(ls: FzServer, params: lsp.CodeActionParams) -> list[lsp.CodeAction]:
    """The "did you mean" fixes of the diagnostics under the cursor, one click each."""
    def run(doc: Document) -> list[lsp.CodeAction]:
        out = []
        for diag in params.context.diagnostics:
            for info in diag.related_information or []:
                start = doc.lines.offset(diag.range.start.line, diag.range.start.character)
                end = doc.lines.offset(diag.range.end.line, diag.range.end.character)
                fix = features.quick_fix(doc.text, start, end, diag.message, info.message)
                if fix is None:
                    continue
                a, b, name = fix
                edit = lsp.TextEdit(lsp.Range(lsp.Position(*doc.lines.position(a)),
                                              lsp.Position(*doc.lines.position(b))), name)
                out.append(lsp.CodeAction(
                    f"Change to '{name}'", kind=lsp.CodeActionKind.QuickFix,
                    diagnostics=[diag], is_preferred=True,
                    edit=lsp.WorkspaceEdit(changes={doc.uri: [edit]})))
        return out
    return _with_doc(params.text_document.uri, run, [])


# LSP's RequestFailed: the request was valid but is refused (the message says why).
REQUEST_FAILED = -32803


def _refused(exc: rename.RenameRefused) -> JsonRpcException:
    return JsonRpcException(str(exc), code=REQUEST_FAILED)


@server.feature(lsp.TEXT_DOCUMENT_PREPARE_RENAME)
def prepare_rename(ls: FzServer, params: lsp.PrepareRenameParams
                   ) -> lsp.PrepareRenamePlaceholder | None:
    """The name a rename at the cursor renames, or an error saying why none is."""
    def run(doc: Document) -> lsp.PrepareRenamePlaceholder:
        offset = doc.lines.offset(params.position.line, params.position.character)
        try:
            target, _node = rename.subject(doc.view, ls.names_for(doc), offset)
        except rename.RenameRefused as exc:
            raise _refused(exc) from None
        rng = lsp.Range(lsp.Position(*doc.lines.position(target.start)),
                        lsp.Position(*doc.lines.position(target.end)))
        return lsp.PrepareRenamePlaceholder(rng, target.name)
    return _with_doc(params.text_document.uri, run, None)


@server.feature(lsp.TEXT_DOCUMENT_RENAME, lsp.RenameOptions(prepare_provider=True))
async def rename_symbol(ls: FzServer, params: lsp.RenameParams) -> lsp.WorkspaceEdit | None:
    """Every occurrence of a term, constant, table or controller in its model tree, renamed;
    refused when the new name is taken, not a name, or would add an error."""
    doc = ls.docs.get(params.text_document.uri)
    if doc is None:
        return None
    offset = doc.lines.offset(params.position.line, params.position.character)
    names = ls.names_for(doc)
    new = params.new_name
    try:
        _target, node = rename.subject(doc.view, names, offset)
        rename.check_new_name(names, node, new)
    except rename.RenameRefused as exc:
        raise _refused(exc) from None
    assert node.span is not None  # subject() gives only declarations it can place
    found = [(file_of(shown), a, b) for shown, a, b in
             features.references(ls.tree_views(doc), names, node.span, True)]
    if new == node.name or not found:
        return lsp.WorkspaceEdit(changes={})
    texts = {path: ls.text_of(path) for path, _a, _b in found}
    renamed = rename.renamed_texts(texts, found, new)
    loop = asyncio.get_running_loop()
    for before in [a for a in list(ls.analyses.values()) if a.files & set(renamed)]:
        after = await loop.run_in_executor(None, analyse, before.root,
                                           {**ls.texts(), **renamed})
        broken = rename.added_errors(before, after)
        if broken:
            d = broken[0]
            where = f"{d.span.file}:{d.span.line}: " if d.span else ""
            raise _refused(rename.RenameRefused(
                f"renaming {rename.what(node)} '{node.name}' to '{new}' would break the "
                f"model: {where}{d.message}"))
    changes: dict[str, list[lsp.TextEdit]] = {}
    for path, start, end in sorted(found):
        span = Span(file=display_path(path), line=1, column=1, end_line=1, end_column=1,
                    start=start, end=end)
        target_doc = ls.doc_at(path)
        u = target_doc.uri if target_doc is not None else from_fs_path(str(path)) \
            or path.as_uri()
        changes.setdefault(u, []).append(lsp.TextEdit(ls.range_of(path, span), new))
    return lsp.WorkspaceEdit(changes=changes)


SEMANTIC_LEGEND = lsp.SemanticTokensLegend(token_types=list(semantic.TOKEN_TYPES),
                                           token_modifiers=[])


@server.feature(lsp.TEXT_DOCUMENT_SEMANTIC_TOKENS_FULL, SEMANTIC_LEGEND)
def semantic_tokens(ls: FzServer, params: lsp.SemanticTokensParams) -> lsp.SemanticTokens:
    """Every token of the document, classified (none for a text too long to parse here:
    the TextMate grammar still colours it)."""
    def run(doc: Document) -> lsp.SemanticTokens:
        if len(doc.text) > SYNC_PARSE_LIMIT:
            return lsp.SemanticTokens(data=[])
        tokens = semantic.classify(doc.view, ls.names_for(doc))
        return lsp.SemanticTokens(data=semantic.encode(doc.text, tokens))
    return _with_doc(params.text_document.uri, run, lsp.SemanticTokens(data=[]))


@server.feature(lsp.TEXT_DOCUMENT_INLAY_HINT)
def inlay_hints(ls: FzServer, params: lsp.InlayHintParams) -> list[lsp.InlayHint]:
    """A named constant's value after each table cell in the range that names it."""
    def run(doc: Document) -> list[lsp.InlayHint]:
        r = params.range
        bom = 1 if doc.text.startswith("\ufeff") else 0  # the view's offsets skip it
        start = doc.lines.offset(r.start.line, r.start.character) - bom
        end = doc.lines.offset(r.end.line, r.end.character) - bom
        return [lsp.InlayHint(lsp.Position(*doc.lines.position(at + bom)), label,
                              kind=lsp.InlayHintKind.Parameter, tooltip=tip)
                for at, label, tip in
                features.constant_hints(doc.view, ls.names_for(doc), start, end)]
    return _with_doc(params.text_document.uri, run, [])


class RefusalsUnlogged(logging.Filter):
    """pygls logs every error answer with its traceback; a refused rename is an answer,
    not a failure of the server."""

    def filter(self, record: logging.LogRecord) -> bool:
        exc = record.exc_info[1] if record.exc_info else None
        return not (isinstance(exc, JsonRpcException) and exc.code == REQUEST_FAILED)


def run() -> None:
    """Serve over stdin and stdout until the client says exit."""
    logging.basicConfig(level=logging.WARNING, format="fuzzydsl lsp: %(message)s")
    for handler in logging.getLogger().handlers:
        handler.addFilter(RefusalsUnlogged())
    server.start_io()
