"""The language server end to end: a real LSP client (pytest-lsp) talking to
`python -m fuzzydsl lsp` over stdio, on the bundled models."""

from __future__ import annotations

import asyncio
import os
import sys
from pathlib import Path

import pytest

pytest.importorskip("pygls", reason="the language server needs pygls: pip install '.[lsp]'")
pytest.importorskip("pytest_lsp", reason="these tests drive the server with pytest-lsp")

import pytest_lsp
from lsprotocol import types as lsp
from pytest_lsp import ClientServerConfig, LanguageClient

from fuzzydsl.lang import diagnostics as fzd
from fuzzydsl.review.fmt import format_checked

ROOT = Path(__file__).resolve().parent.parent
MODELS = ROOT / "models"
HIERARCHY = MODELS / "khepera_hierarchy.fz"
VELOCITY = MODELS / "rules" / "velocity.fz"
PUBLISH = lsp.TEXT_DOCUMENT_PUBLISH_DIAGNOSTICS
ENV = {**os.environ, "PYTHONPATH": str(ROOT)}


@pytest_lsp.fixture(scope="module", config=ClientServerConfig(
    server_command=[sys.executable, "-m", "fuzzydsl", "lsp"], server_env=ENV))
async def client(lsp_client: LanguageClient):  # type: ignore[no-untyped-def]
    lsp_client.protocol.fm.features[PUBLISH] = _record
    result = await lsp_client.initialize_session(lsp.InitializeParams(
        capabilities=lsp.ClientCapabilities(), root_uri=MODELS.as_uri()))
    provider = result.capabilities.semantic_tokens_provider
    assert isinstance(provider, lsp.SemanticTokensOptions)
    LEGEND[:] = provider.legend.token_types
    yield
    await lsp_client.shutdown_session()


LEGEND: list[str] = []  # the semantic token types the server announced


def uri(path: Path) -> str:
    return path.as_uri()


async def diagnostics(client: LanguageClient, path: Path, version: int
                      ) -> list[lsp.Diagnostic]:
    """The diagnostics published for `path` at `version` (waiting up to 30 s for them)."""
    async def wait() -> list[lsp.Diagnostic]:
        while PUBLISHED.get(uri(path), (-1, []))[0] != version:  # None: any, once published
            await asyncio.sleep(0.005)
        return PUBLISHED[uri(path)][1]
    return await asyncio.wait_for(wait(), 30)


# The last diagnostics published for each URI, with their version: recorded by our own
# handler, since notifications arriving back to back would slip past wait_for_notification.
PUBLISHED: dict[str, tuple[int | None, list[lsp.Diagnostic]]] = {}


def _record(params: lsp.PublishDiagnosticsParams) -> None:
    PUBLISHED[params.uri] = (params.version, list(params.diagnostics))
    HISTORY.setdefault(params.uri, []).append(params.version)


HISTORY: dict[str, list[int | None]] = {}  # every version published, per URI


def open_doc(client: LanguageClient, path: Path, text: str | None = None) -> str:
    text = path.read_text(encoding="utf-8") if text is None else text
    client.text_document_did_open(lsp.DidOpenTextDocumentParams(
        lsp.TextDocumentItem(uri(path), "fz", 1, text)))
    return text


def close_doc(client: LanguageClient, path: Path) -> None:
    PUBLISHED.pop(uri(path), None)
    client.text_document_did_close(lsp.DidCloseTextDocumentParams(
        lsp.TextDocumentIdentifier(uri(path))))


def change(client: LanguageClient, path: Path, version: int, text: str,
           at: tuple[int, int, int, int] | None = None) -> None:
    """A change: the whole text, or `text` over (line, col)-(line, col) when `at` is given."""
    if at is None:
        event: lsp.TextDocumentContentChangeEvent = lsp.TextDocumentContentChangeWholeDocument(
            text)
    else:
        event = lsp.TextDocumentContentChangePartial(
            range=lsp.Range(lsp.Position(at[0], at[1]), lsp.Position(at[2], at[3])), text=text)
    client.text_document_did_change(lsp.DidChangeTextDocumentParams(
        lsp.VersionedTextDocumentIdentifier(version=version, uri=uri(path)), [event]))


def expected(path: Path, text: str) -> list[tuple[str, int, int, str]]:
    """What `fuzzydsl compile` reports on `text`: (severity, line, column, message), 0-based."""
    import fuzzydsl
    try:
        loaded = fuzzydsl.load(path, text=text)
        diags = list(loaded.warnings)
        try:
            fuzzydsl.compile(loaded)
        except fzd.FuzzyDslError as exc:
            diags += exc.diagnostics
    except fzd.FuzzyDslError as exc:
        diags = exc.diagnostics
    return sorted((d.severity.value, d.span.line - 1, d.span.column - 1, d.message)
                  for d in diags if d.span and Path(d.span.file).resolve() == path.resolve())


def shown(diags: list[lsp.Diagnostic]) -> list[tuple[str, int, int, str]]:
    names = {lsp.DiagnosticSeverity.Error: "error", lsp.DiagnosticSeverity.Warning: "warning"}
    return sorted((names[d.severity], d.range.start.line, d.range.start.character, d.message)
                  for d in diags)


@pytest.mark.asyncio(loop_scope="module")
async def test_clean_models_have_no_diagnostics(client: LanguageClient) -> None:
    for path in [HIERARCHY, MODELS / "khepera_flat.fz", MODELS / "target_flc.fz"]:
        open_doc(client, path)
        assert await diagnostics(client, path, 1) == [], path
        close_doc(client, path)


@pytest.mark.asyncio(loop_scope="module")
async def test_an_editing_session_introduces_and_fixes_errors(client: LanguageClient) -> None:
    text = open_doc(client, VELOCITY)
    assert await diagnostics(client, VELOCITY, 1) == []
    lines = text.splitlines()
    row = next(i for i, ln in enumerate(lines) if ln.startswith("  VS      | S   S"))
    # 1. a cell names a constant the set does not have
    change(client, VELOCITY, 2, "Q", (row, 12, row, 13))
    broken = fzd_text = text.replace("  VS      | S   S", "  VS      | Q   S", 1)
    got = shown(await diagnostics(client, VELOCITY, 2))
    assert got == expected(VELOCITY, broken) and got, got
    # 2. the table loses its closing brace
    cut = fzd_text.rindex("}")
    change(client, VELOCITY, 3, fzd_text[:cut])
    got = shown(await diagnostics(client, VELOCITY, 3))
    assert got == expected(VELOCITY, fzd_text[:cut]) and got, got
    # 3. everything typed back: clean again
    change(client, VELOCITY, 4, text)
    assert await diagnostics(client, VELOCITY, 4) == []
    close_doc(client, VELOCITY)


@pytest.mark.asyncio(loop_scope="module")
async def test_an_import_change_rechecks_the_file_importing_it(client: LanguageClient) -> None:
    open_doc(client, HIERARCHY)
    assert await diagnostics(client, HIERARCHY, 1) == []
    text = open_doc(client, VELOCITY)
    await diagnostics(client, VELOCITY, 1)
    # The speed constants renamed: every cell of VR and VL in velocity.fz is now wrong.
    renamed = text.replace("consts speed mm/s", "consts speeds mm/s")
    change(client, VELOCITY, 2, renamed)
    got = await diagnostics(client, VELOCITY, 2)
    assert got and all(d.severity == lsp.DiagnosticSeverity.Error for d in got)
    assert any("speed" in d.message for d in got)
    change(client, VELOCITY, 3, text)
    assert await diagnostics(client, VELOCITY, 3) == []
    close_doc(client, VELOCITY)
    close_doc(client, HIERARCHY)


def position_of(text: str, needle: str, skip: int = 0) -> lsp.Position:
    offset = text.index(needle) + skip
    line = text.count("\n", 0, offset)
    return lsp.Position(line, offset - (text.rfind("\n", 0, offset) + 1))


async def hover_at(client: LanguageClient, path: Path, pos: lsp.Position) -> str:
    result = await client.text_document_hover_async(lsp.HoverParams(
        lsp.TextDocumentIdentifier(uri(path)), pos))
    assert result is not None
    assert isinstance(result.contents, lsp.MarkupContent)
    return result.contents.value


@pytest.mark.asyncio(loop_scope="module")
async def test_hover(client: LanguageClient) -> None:
    open_doc(client, HIERARCHY)
    await diagnostics(client, HIERARCHY, 1)
    text = open_doc(client, VELOCITY)
    await diagnostics(client, VELOCITY, 1)
    # The first cell of Table I: d is VS, phi is NL, value S = 20 mm/s, a GA slot.
    cell = await hover_at(client, VELOCITY, position_of(text, "VS      | S", 10))
    assert cell.startswith("if d is VS and phi is NL then VR = S (20 mm/s)")
    assert "tunable slot `VR[VS,NL]` in [0, 120]" in cell
    const = await hover_at(client, VELOCITY, position_of(text, "  S  = 20", 2))
    assert const == "constant `speed.S` = 20 mm/s"
    htext = HIERARCHY.read_text(encoding="utf-8")
    var = await hover_at(client, HIERARCHY, position_of(htext, "input index", 6))
    assert var == "**input** `index` [0, 2]\n\nterms: Z, M, L"
    term = await hover_at(client, HIERARCHY, position_of(htext, "Z M L", 0))
    assert term.startswith("term `Z` of `index`: gauss(a=0, sigma=")
    close_doc(client, VELOCITY)
    close_doc(client, HIERARCHY)


@pytest.mark.asyncio(loop_scope="module")
async def test_definition_across_imports(client: LanguageClient) -> None:
    htext = open_doc(client, HIERARCHY)
    await diagnostics(client, HIERARCHY, 1)
    # `table VR` in controller sensor is declared in rules/velocity.fz.
    result = await client.text_document_definition_async(lsp.DefinitionParams(
        lsp.TextDocumentIdentifier(uri(HIERARCHY)), position_of(htext, "= table VR", 8)))
    assert isinstance(result, lsp.Location)
    assert result.uri == uri(VELOCITY.resolve())
    vtext = VELOCITY.read_text(encoding="utf-8")
    assert result.range.start == position_of(vtext, "table VR(d", 6)  # the name
    # An import path goes to the file.
    result = await client.text_document_definition_async(lsp.DefinitionParams(
        lsp.TextDocumentIdentifier(uri(HIERARCHY)), position_of(htext, '"rules/indices', 3)))
    assert isinstance(result, lsp.Location)
    assert result.uri == uri((MODELS / "rules" / "indices.fz").resolve())
    close_doc(client, HIERARCHY)


@pytest.mark.asyncio(loop_scope="module")
async def test_symbols_and_folding(client: LanguageClient) -> None:
    open_doc(client, HIERARCHY)
    await diagnostics(client, HIERARCHY, 1)
    syms = await client.text_document_document_symbol_async(lsp.DocumentSymbolParams(
        lsp.TextDocumentIdentifier(uri(HIERARCHY))))
    assert syms is not None
    assert [s.name for s in syms] == ["index", "index_out", "V_wheel", "sensor", "flc_left",
                                      "flc_right", "flc_back", "flc_free", "khepera"]
    folds = await client.text_document_folding_range_async(lsp.FoldingRangeParams(
        lsp.TextDocumentIdentifier(uri(HIERARCHY))))
    assert folds is not None and len(folds) == 7  # index, the five controllers, the system
    close_doc(client, HIERARCHY)


@pytest.mark.asyncio(loop_scope="module")
async def test_formatting_is_fmt(client: LanguageClient) -> None:
    for path in sorted(MODELS.rglob("*.fz")):
        text = path.read_text(encoding="utf-8")
        messy = text.replace("  ", "   ")
        open_doc(client, path, messy)
        edits = await client.text_document_formatting_async(lsp.DocumentFormattingParams(
            lsp.TextDocumentIdentifier(uri(path)), lsp.FormattingOptions(2, True)))
        want = format_checked(messy, str(path))
        got = edits[0].new_text if edits else messy
        assert got == want, path
        close_doc(client, path)


@pytest.mark.asyncio(loop_scope="module")
async def test_completion(client: LanguageClient) -> None:
    text = "input d [0, 1] {\n  A B = tri_partition()\n}\noutput y [0, 1]\n" \
           "controller c(d) -> (y) {\n  rules {\n    if d is \n  }\n}\n"
    path = MODELS / "scratch_completion.fz"
    open_doc(client, path, text)
    result = await client.text_document_completion_async(lsp.CompletionParams(
        lsp.TextDocumentIdentifier(uri(path)), position_of(text, "if d is ", 8)))
    assert isinstance(result, lsp.CompletionList)
    assert [i.label for i in result.items] == ["A", "B"]
    close_doc(client, path)
    vtext = open_doc(client, VELOCITY)
    result = await client.text_document_completion_async(lsp.CompletionParams(
        lsp.TextDocumentIdentifier(uri(VELOCITY)), position_of(vtext, "VS      | S", 10)))
    assert isinstance(result, lsp.CompletionList)
    assert [i.label for i in result.items] == ["Z", "S", "M", "L", "VL"]
    close_doc(client, VELOCITY)


SNIPPETS = ["", "}", "{", "|", " is ", "table T(d, phi) : speed {\n", "\n", "~", "tunable [",
            "if", "é\U0001f600", "\r", "\r\n", "consts", "VS", "(", ")", "0.5", "#", '"']


@pytest.mark.asyncio(loop_scope="module")
async def test_random_edits_are_all_answered(client: LanguageClient) -> None:
    import random

    from pygls.exceptions import JsonRpcException

    rng = random.Random(16)
    text = open_doc(client, VELOCITY)
    open_doc(client, HIERARCHY)
    doc = VELOCITY
    ident = lsp.TextDocumentIdentifier(uri(doc))
    for version in range(2, 32):
        a, b = sorted(rng.randrange(len(text) + 1) for _ in range(2))
        b = min(b, a + rng.choice([0, 1, 5, 40]))
        new = rng.choice(SNIPPETS)
        lines = text[:b]
        end = lsp.Position(lines.count("\n"), b - (lines.rfind("\n") + 1))
        lines = text[:a]
        start = lsp.Position(lines.count("\n"), a - (lines.rfind("\n") + 1))
        if "\r" in text:  # positions above count \n only: send the whole text instead
            text = text[:a] + new + text[b:]
            change(client, doc, version, text)
        else:
            text = text[:a] + new + text[b:]
            change(client, doc, version, new, (start.line, start.character, end.line,
                                               end.character))
        pos = lsp.Position(rng.randrange(40), rng.randrange(60))
        await client.text_document_hover_async(lsp.HoverParams(ident, pos))
        await client.text_document_completion_async(lsp.CompletionParams(ident, pos))
        await client.text_document_definition_async(lsp.DefinitionParams(ident, pos))
        await client.text_document_document_symbol_async(lsp.DocumentSymbolParams(ident))
        await client.text_document_formatting_async(lsp.DocumentFormattingParams(
            ident, lsp.FormattingOptions(2, True)))
        await client.text_document_semantic_tokens_full_async(lsp.SemanticTokensParams(ident))
        await client.text_document_inlay_hint_async(lsp.InlayHintParams(
            ident, lsp.Range(lsp.Position(0, 0), lsp.Position(60, 0))))
        await client.text_document_references_async(lsp.ReferenceParams(
            text_document=ident, position=pos,
            context=lsp.ReferenceContext(include_declaration=True)))
        for request in (client.text_document_prepare_rename_async(
                            lsp.PrepareRenameParams(ident, pos)),
                        client.text_document_rename_async(lsp.RenameParams(ident, pos, "R2"))):
            try:
                await request
            except JsonRpcException as exc:  # refused: an answer, with the reason
                assert exc.code == -32803, exc
    # The server kept the same text as we did: its diagnostics are compile's on it.
    change(client, doc, 100, text)
    got = shown(await diagnostics(client, doc, 100))
    assert got == expected(doc, text)
    # A long paste (50 kB) is answered too.
    pasted = "consts big {\n" + "".join(f"  c{i} = {i}\n" for i in range(4_000)) + "}\n"
    change(client, doc, 101, VELOCITY.read_text(encoding="utf-8") + pasted)
    assert await diagnostics(client, doc, 101) == []
    await client.text_document_hover_async(lsp.HoverParams(ident, lsp.Position(3, 3)))
    close_doc(client, HIERARCHY)
    close_doc(client, VELOCITY)


@pytest.mark.asyncio(loop_scope="module")
async def test_a_did_you_mean_hint_is_a_quick_fix(client: LanguageClient) -> None:
    text = ("input x [0, 1] {\n  LO HI = tri_partition()\n}\noutput y [0, 1]\n"
            "controller c(x) -> (y) {\n  default 0\n  rules { if x is LOW then y = 1 }\n}\n")
    path = MODELS / "scratch_fix.fz"
    open_doc(client, path, text)
    (diag,) = await diagnostics(client, path, 1)
    assert diag.message == "'LOW' is not a term of 'x'"
    actions = await client.text_document_code_action_async(lsp.CodeActionParams(
        lsp.TextDocumentIdentifier(uri(path)), diag.range, lsp.CodeActionContext([diag])))
    assert actions is not None
    (action,) = actions
    assert isinstance(action, lsp.CodeAction) and action.edit and action.edit.changes
    (edit,) = action.edit.changes[uri(path)]
    assert edit.new_text == "LO"
    assert edit.range == lsp.Range(position_of(text, "LOW"), position_of(text, "LOW", 3))
    close_doc(client, path)


@pytest.mark.asyncio(loop_scope="module")
async def test_references_across_imports(client: LanguageClient) -> None:
    htext = open_doc(client, HIERARCHY)
    await diagnostics(client, HIERARCHY, 1)
    # The variable `index` of the hierarchy: its declaration and the 8 ports typed with it.
    found = await client.text_document_references_async(lsp.ReferenceParams(
        text_document=lsp.TextDocumentIdentifier(uri(HIERARCHY)),
        position=position_of(htext, "input index", 6),
        context=lsp.ReferenceContext(include_declaration=True)))
    assert found is not None
    assert {f.uri for f in found} == {uri(HIERARCHY)}
    assert len(found) == 1 + htext.count(": index,") + htext.count(": index)")
    # The table VR: declared in rules/velocity.fz, used in target_flc.fz and the hierarchy.
    found = await client.text_document_references_async(lsp.ReferenceParams(
        text_document=lsp.TextDocumentIdentifier(uri(HIERARCHY)),
        position=position_of(htext, "= table VR", 8),
        context=lsp.ReferenceContext(include_declaration=False)))
    assert found is not None
    assert sorted(Path(to_path(f.uri)).name for f in found) == ["khepera_hierarchy.fz",
                                                                  "target_flc.fz"]
    close_doc(client, HIERARCHY)


def to_path(u: str) -> str:
    from urllib.parse import unquote, urlparse
    return unquote(urlparse(u).path)


async def rename_edits(client: LanguageClient, path: Path, pos: lsp.Position, new: str
                       ) -> dict[str, list[lsp.TextEdit]]:
    result = await client.text_document_rename_async(lsp.RenameParams(
        lsp.TextDocumentIdentifier(uri(path)), pos, new))
    assert result is not None and result.changes is not None
    return result.changes


async def rename_refused(client: LanguageClient, path: Path, pos: lsp.Position, new: str
                         ) -> str:
    from pygls.exceptions import JsonRpcException
    with pytest.raises(JsonRpcException) as caught:
        await client.text_document_rename_async(lsp.RenameParams(
            lsp.TextDocumentIdentifier(uri(path)), pos, new))
    return str(caught.value.message)



def edit_places(changes: dict[str, list[lsp.TextEdit]]) -> set[tuple[str, int, int, int]]:
    """(file name, line, start column, end column) of each edit, all on one line."""
    out = set()
    for u, edits in changes.items():
        for e in edits:
            assert e.range.start.line == e.range.end.line
            out.add((Path(to_path(u)).name, e.range.start.line, e.range.start.character,
                     e.range.end.character))
    return out


def word_places(name: str, text: str, word: str, where: str = "") -> set[tuple[str, int, int, int]]:
    """(file, line, start, end) of `word` as a whole word on lines matching `where`,
    comments left out: what the test expects a rename to touch."""
    import re
    out = set()
    for i, line in enumerate(text.splitlines()):
        code = line.split("#", 1)[0]
        if re.search(where, code):
            for m in re.finditer(rf"(?<![A-Za-z_0-9]){word}(?![A-Za-z_0-9])", code):
                out.add((name, i, m.start(), m.end()))
    return out


def apply_changes(changes: dict[str, list[lsp.TextEdit]], root: Path) -> None:
    """The edits applied to the copies of the files under `root` (a copy of models/)."""
    for u, edits in changes.items():
        path = root / Path(to_path(u)).resolve().relative_to(MODELS.resolve())
        lines = path.read_text(encoding="utf-8").split("\n")
        for e in sorted(edits, key=lambda e: (e.range.start.line, e.range.start.character),
                        reverse=True):
            ln = lines[e.range.start.line]
            lines[e.range.start.line] = (ln[:e.range.start.character] + e.new_text
                                         + ln[e.range.end.character:])
        path.write_text("\n".join(lines), encoding="utf-8")


def compiles_clean(path: Path) -> None:
    import fuzzydsl
    loaded = fuzzydsl.load(path)
    assert not loaded.warnings
    fuzzydsl.compile(loaded)


@pytest.fixture
def models_copy(tmp_path: Path) -> Path:
    import shutil
    shutil.copytree(MODELS, tmp_path / "models")
    return tmp_path / "models"


@pytest.mark.asyncio(loop_scope="module")
async def test_rename_a_constant_renames_every_cell_naming_it(client: LanguageClient,
                                                             models_copy: Path) -> None:
    open_doc(client, HIERARCHY)
    await diagnostics(client, HIERARCHY, 1)
    vtext = open_doc(client, VELOCITY)
    await diagnostics(client, VELOCITY, 1)
    changes = await rename_edits(client, VELOCITY, position_of(vtext, "  S  = 20", 2), "SLOW")
    # The declaration, and every cell 'S' of Tables I and II (the row label S is a term).
    want = word_places("velocity.fz", vtext, "S", r"^\s+S\s+=")
    for place in word_places("velocity.fz", vtext, "S", r"\|"):
        line = vtext.splitlines()[place[1]]
        if place[2] > line.index("|"):
            want.add(place)
    assert edit_places(changes) == want and len(want) == 15
    assert {e.new_text for es in changes.values() for e in es} == {"SLOW"}
    apply_changes(changes, models_copy)
    compiles_clean(models_copy / "khepera_hierarchy.fz")
    assert "  SLOW  = 20\n" in (models_copy / "rules/velocity.fz").read_text(encoding="utf-8")
    close_doc(client, VELOCITY)
    close_doc(client, HIERARCHY)


@pytest.mark.asyncio(loop_scope="module")
async def test_rename_a_table_and_a_controller_across_imports(client: LanguageClient,
                                                              models_copy: Path) -> None:
    htext = open_doc(client, HIERARCHY)
    await diagnostics(client, HIERARCHY, 1)
    ttext = (MODELS / "target_flc.fz").read_text(encoding="utf-8")
    vtext = VELOCITY.read_text(encoding="utf-8")
    changes = await rename_edits(client, HIERARCHY, position_of(htext, "= table VR", 8),
                                 "V_right")
    # Declared in rules/velocity.fz, used by the target controller and by FLC 1-8; the
    # ports named VR stay.
    assert edit_places(changes) == (word_places("velocity.fz", vtext, "VR", r"^table VR")
                                    | word_places("target_flc.fz", ttext, "VR", r"table VR")
                                    | word_places("khepera_hierarchy.fz", htext, "VR",
                                                  r"table VR")) - {
        p for p in word_places("target_flc.fz", ttext, "VR", r"table VR")
        | word_places("khepera_hierarchy.fz", htext, "VR", r"table VR") if p[2] < 4}
    assert len(changes) == 3 and sum(len(e) for e in changes.values()) == 3
    apply_changes(changes, models_copy)
    compiles_clean(models_copy / "khepera_hierarchy.fz")
    # FLC 9: its declaration and the instance that calls it.
    changes = await rename_edits(client, HIERARCHY, position_of(htext, "flc_left(I1", 0),
                                 "flc_9")
    assert edit_places(changes) == word_places("khepera_hierarchy.fz", htext, "flc_left")
    assert len(edit_places(changes)) == 2
    close_doc(client, HIERARCHY)


@pytest.mark.asyncio(loop_scope="module")
async def test_rename_a_term_renames_the_three_input_grids(client: LanguageClient,
                                                           models_copy: Path) -> None:
    htext = open_doc(client, HIERARCHY)
    await diagnostics(client, HIERARCHY, 1)
    itext = (MODELS / "rules/indices.fz").read_text(encoding="utf-8")
    changes = await rename_edits(client, HIERARCHY, position_of(htext, "Z M L", 0), "ZERO")
    # The term Z of `index`: its declaration, and every header label Z of Tables IV-VIII
    # (row labels, column groups and each group's sub-columns; the cells are numbers).
    want = (word_places("khepera_hierarchy.fz", htext, "Z", r"Z M L =")
            | word_places("indices.fz", itext, "Z"))
    assert edit_places(changes) == want and len(want) == 23
    apply_changes(changes, models_copy)
    compiles_clean(models_copy / "khepera_hierarchy.fz")
    close_doc(client, HIERARCHY)


@pytest.mark.asyncio(loop_scope="module")
async def test_a_rename_is_refused_with_its_reason(client: LanguageClient) -> None:
    htext = open_doc(client, HIERARCHY)
    await diagnostics(client, HIERARCHY, 1)
    vtext = open_doc(client, VELOCITY)
    await diagnostics(client, VELOCITY, 1)
    const = position_of(vtext, "  S  = 20", 2)
    msg = await rename_refused(client, VELOCITY, const, "M")
    assert msg.startswith("cannot rename 'S' to 'M': constant set 'speed' already has a "
                          "constant 'M' (at ") and msg.endswith("velocity.fz:9)"), msg
    assert await rename_refused(client, VELOCITY, const, "2fast") == \
        "'2fast' is not a name: a letter or '_', then letters, digits or '_'"
    assert await rename_refused(client, VELOCITY, const, "table") == \
        "'table' is a keyword of the language"
    msg = await rename_refused(client, HIERARCHY, position_of(htext, "= table VR", 8), "VL")
    assert msg.startswith("cannot rename 'VR' to 'VL': a table 'VL' is already declared")
    msg = await rename_refused(client, HIERARCHY, position_of(htext, "flc_left(I1", 0),
                               "khepera")
    assert msg.startswith("cannot rename 'flc_left' to 'khepera': a system 'khepera' is "
                          "already declared")
    # Table I's rows are terms of d for the target controller and of d_obs for FLC 1-8:
    # renaming d's VS alone would break FLC 1-8, so the re-check refuses it.
    msg = await rename_refused(client, VELOCITY, position_of(vtext, "  VS      | S", 2), "VS2")
    assert msg.startswith("renaming term 'VS' to 'VS2' would break the model: ")
    assert "'d_obs'" in msg and "velocity.fz:17: " in msg
    # Refusals are answers: the server goes on serving, the model unchanged.
    assert await diagnostics(client, VELOCITY, 1) == []
    assert await hover_at(client, VELOCITY, const) == "constant `speed.S` = 20 mm/s"
    close_doc(client, VELOCITY)
    close_doc(client, HIERARCHY)


@pytest.mark.asyncio(loop_scope="module")
async def test_prepare_rename(client: LanguageClient) -> None:
    from pygls.exceptions import JsonRpcException
    open_doc(client, HIERARCHY)
    await diagnostics(client, HIERARCHY, 1)
    vtext = open_doc(client, VELOCITY)
    await diagnostics(client, VELOCITY, 1)
    ident = lsp.TextDocumentIdentifier(uri(VELOCITY))
    cell = position_of(vtext, "VS      | S", 10)
    got = await client.text_document_prepare_rename_async(lsp.PrepareRenameParams(ident, cell))
    assert got == lsp.PrepareRenamePlaceholder(
        lsp.Range(cell, lsp.Position(cell.line, cell.character + 1)), "S")
    for pos, message in [
            (position_of(vtext, "table VR"), "nothing to rename here: put the cursor on the "
             "name of a term, constant, table or controller"),
            (position_of(vtext, "phi) : speed", 0), "'phi' is a variable: only terms, "
             "constants, tables and controllers are renamed"),
            (position_of(vtext, "speed tunable", 0), "'speed' is a const set: only terms, "
             "constants, tables and controllers are renamed")]:
        with pytest.raises(JsonRpcException) as caught:
            await client.text_document_prepare_rename_async(lsp.PrepareRenameParams(ident, pos))
        assert caught.value.message == message
    close_doc(client, VELOCITY)
    close_doc(client, HIERARCHY)


def decoded(text: str, data: list[int], legend: list[str]) -> list[tuple[int, str, str]]:
    """(line, token text, token type) from LSP's relative encoding (ASCII text)."""
    lines = text.splitlines()
    out = []
    line = col = 0
    for i in range(0, len(data), 5):
        dl, dc, length, kind, _mods = data[i:i + 5]
        line += dl
        col = col + dc if dl == 0 else dc
        out.append((line, lines[line][col:col + length], legend[kind]))
    return out


async def semantic(client: LanguageClient, path: Path, text: str
                   ) -> list[tuple[int, str, str]]:
    result = await client.text_document_semantic_tokens_full_async(lsp.SemanticTokensParams(
        lsp.TextDocumentIdentifier(uri(path))))
    assert result is not None
    return decoded(text, list(result.data), LEGEND)


def on_line(tokens: list[tuple[int, str, str]], text: str, start: str) -> list[tuple[str, str]]:
    line = next(i for i, ln in enumerate(text.splitlines()) if ln.startswith(start))
    return [(t, k) for n, t, k in tokens if n == line]


@pytest.mark.asyncio(loop_scope="module")
async def test_semantic_tokens_on_the_hierarchy(client: LanguageClient) -> None:
    htext = open_doc(client, HIERARCHY)
    await diagnostics(client, HIERARCHY, 1)
    tokens = await semantic(client, HIERARCHY, htext)
    assert on_line(tokens, htext, "input index") == [
        ("input", "keyword"), ("index", "variable"), ("0", "number"), ("2", "number")]
    assert on_line(tokens, htext, "  Z M L") == [
        ("Z", "term"), ("M", "term"), ("L", "term"), ("=", "operator"),
        ("gauss_partition", "function")]
    assert on_line(tokens, htext, "controller sensor") == [
        ("controller", "keyword"), ("sensor", "controller"), ("d", "parameter"),
        ("d_obs", "variable"), ("phi", "parameter"), ("->", "operator"),
        ("I0", "parameter"), ("index_out", "variable"), ("VR", "parameter"),
        ("V_R", "variable"), ("VL", "parameter"), ("V_L", "variable")]
    assert on_line(tokens, htext, "  VR = table VR") == [
        ("VR", "parameter"), ("=", "operator"), ("table", "keyword"), ("VR", "table")]
    assert on_line(tokens, htext, "  const k_rep") == [
        ("const", "keyword"), ("k_rep", "constant"), ("=", "operator"), ("1", "number"),
        ("tunable", "keyword"), ("0", "number"), ("2", "number")]
    assert on_line(tokens, htext, "  left ") == [
        ("left", "parameter"), ("=", "operator"), ("flc_left", "controller"),
        ("sensor", "parameter"), ("1", "number"), (".", "operator"), ("I0", "parameter"),
        ("sensor", "parameter"), ("2", "number"), (".", "operator"), ("I0", "parameter"),
        ("sensor", "parameter"), ("3", "number"), (".", "operator"), ("I0", "parameter"),
        ("# FLC 9", "comment")]
    assert on_line(tokens, htext, 'import "rules/indices') == [
        ("import", "keyword"), ('"rules/indices.fz"', "string")]
    comments = [t for _n, t, k in tokens if k == "comment"]
    assert comments == [ln[ln.index("#"):] for ln in htext.splitlines() if "#" in ln]
    vtext = open_doc(client, VELOCITY)
    await diagnostics(client, VELOCITY, 1)
    tokens = await semantic(client, VELOCITY, vtext)
    assert on_line(tokens, vtext, "  VS      | S   S") == [
        ("VS", "term"), ("|", "operator"),
        *[(c, "constant") for c in ("S", "S", "Z", "Z", "S", "M", "L")]]
    assert on_line(tokens, vtext, "  d \\ phi") == [
        ("d", "variable"), ("\\", "operator"), ("phi", "variable"), ("|", "operator"),
        *[(t, "term") for t in ("NL", "NM", "NS", "Z", "PS", "PM", "PL")]]
    close_doc(client, VELOCITY)
    close_doc(client, HIERARCHY)


@pytest.mark.asyncio(loop_scope="module")
async def test_semantic_tokens_classify_every_bundled_model(client: LanguageClient) -> None:
    import re
    for path in sorted(MODELS.rglob("*.fz")):
        text = open_doc(client, path)
        await diagnostics(client, path, 1)
        tokens = await semantic(client, path, text)
        for _n, t, kind in tokens:
            if kind == "number":
                float(t)
            elif kind == "comment":
                assert t.startswith("#")
            elif kind == "operator":
                assert re.fullmatch(r"->|\.\.|[\\|~=+\-*/^%.]", t), t
            else:
                assert re.fullmatch(r'[A-Za-z_]\w*|"[^"]*"', t), (path, t, kind)
        # Every number of the text outside comments is a number token.
        code = "\n".join(ln.split("#", 1)[0] for ln in text.splitlines())
        numbers = re.findall(r"(?<![A-Za-z_0-9])\d+(?:\.\d+)?(?:[eE][+-]?\d+)?", code)
        assert [t for _n, t, k in tokens if k == "number"] == numbers, path
        close_doc(client, path)


@pytest.mark.asyncio(loop_scope="module")
async def test_inlay_hints_show_each_constant_cells_value(client: LanguageClient) -> None:
    import re
    vtext = open_doc(client, VELOCITY)
    await diagnostics(client, VELOCITY, 1)
    values = dict(re.findall(r"^  (\w+)\s+= (\d+)$", vtext, re.MULTILINE))
    assert values == {"Z": "0", "S": "20", "M": "40", "L": "60", "VL": "80"}
    want = []
    for i, line in enumerate(vtext.splitlines()):
        if "|" in line and "\\" not in line:
            bar = line.index("|")
            for m in re.finditer(r"\w+", line[bar:]):
                want.append((i, bar + m.end(), "=" + values[m.group()]))
    assert len(want) == 70  # Tables I and II, 5 x 7 cells each
    ident = lsp.TextDocumentIdentifier(uri(VELOCITY))
    everything = lsp.Range(lsp.Position(0, 0), lsp.Position(len(vtext.splitlines()), 0))
    hints = await client.text_document_inlay_hint_async(lsp.InlayHintParams(ident, everything))
    assert hints is not None
    assert [(h.position.line, h.position.character, h.label) for h in hints] == want
    assert hints[0].tooltip == "speed.S = 20 mm/s"
    # Only the cells in the range asked for: the first row of Table I.
    row = want[0][0]
    hints = await client.text_document_inlay_hint_async(lsp.InlayHintParams(
        ident, lsp.Range(lsp.Position(row, 0), lsp.Position(row, 80))))
    assert hints is not None
    assert [h.label for h in hints] == ["=20", "=20", "=0", "=0", "=20", "=40", "=60"]
    close_doc(client, VELOCITY)


def end_of(text: str) -> tuple[int, int, int, int]:
    """The empty range at the end of `text` (lines end at \\n here)."""
    line = text.count("\n")
    col = len(text) - (text.rfind("\n") + 1)
    return line, col, line, col


@pytest.mark.asyncio(loop_scope="module")
async def test_typing_a_table_row_by_row(client: LanguageClient) -> None:
    """A scripted session: a table typed a line at a time, a typo made and fixed; after
    each step the diagnostics are exactly `fuzzydsl compile`'s on the text so far."""
    path = MODELS / "scratch_session.fz"
    text = ("input d [0, 1] {\n  N F = tri_partition()\n}\n"
            "input a [0, 1] {\n  L R = tri_partition()\n}\n"
            "output v [0, 10]\n"
            "consts speed {\n  S = 1\n  M = 5\n}\n"
            "controller c(d, a) -> (v) {\n  default 0\n  v = table T\n}\n")
    open_doc(client, path, text)
    first = shown(await diagnostics(client, path, 1))
    assert first == expected(path, text) and first  # table T is not declared yet
    steps = ["table T(d, a) : speed {\n", "  d \\ a | L  R\n", "  N     | S  M\n",
             "  F     | M  Q\n", "}\n"]
    for version, typed in enumerate(steps, start=2):
        change(client, path, version, typed, end_of(text))
        text += typed
        got = shown(await diagnostics(client, path, version))
        assert got == expected(path, text), (typed, got)
        assert got, typed  # unclosed, then one row short, then the typo Q
    assert any("'Q'" in m for *_pos, m in got)
    q = text.rindex("Q")
    line = text.count("\n", 0, q)
    col = q - (text.rfind("\n", 0, q) + 1)
    change(client, path, 7, "S", (line, col, line, col + 1))
    assert await diagnostics(client, path, 7) == []
    close_doc(client, path)


@pytest.mark.asyncio(loop_scope="module")
async def test_a_10_mb_paste_is_superseded_and_blocks_no_request(client: LanguageClient
                                                                 ) -> None:
    open_doc(client, HIERARCHY)
    await diagnostics(client, HIERARCHY, 1)
    text = open_doc(client, VELOCITY)
    await diagnostics(client, VELOCITY, 1)
    ident = lsp.TextDocumentIdentifier(uri(VELOCITY))
    pasted = "consts big {\n" + "".join(f"  c{i} = {i}\n" for i in range(600_000)) + "}\n"
    assert len(pasted) > 10_000_000
    HISTORY.pop(uri(VELOCITY), None)
    change(client, VELOCITY, 2, pasted, end_of(text))
    # While the long text is checked, requests are answered (from the last parsed text).
    const = position_of(text, "  S  = 20", 2)
    assert await hover_at(client, VELOCITY, const) == "constant `speed.S` = 20 mm/s"
    await client.text_document_document_symbol_async(lsp.DocumentSymbolParams(ident))
    await client.text_document_semantic_tokens_full_async(lsp.SemanticTokensParams(ident))
    await client.text_document_completion_async(lsp.CompletionParams(ident, const))
    # The paste undone: its check is superseded, never published; the text is clean.
    change(client, VELOCITY, 3, text)
    assert await diagnostics(client, VELOCITY, 3) == []
    assert 2 not in HISTORY[uri(VELOCITY)]
    assert await hover_at(client, VELOCITY, const) == "constant `speed.S` = 20 mm/s"
    close_doc(client, VELOCITY)
    close_doc(client, HIERARCHY)


@pytest.mark.asyncio(loop_scope="module")
async def test_an_import_of_invalid_utf8_is_a_diagnostic(client: LanguageClient,
                                                         tmp_path: Path) -> None:
    (tmp_path / "bad.fz").write_bytes(b"input x [0, 1] {\n  A B = tri_partition()\n}\n"
                                      b"# caf\xe9 \xff\xfe\n")
    root = tmp_path / "root.fz"
    text = ('import "bad.fz"\noutput y [0, 1]\n'
            "controller c(x) -> (y) {\n  default 0\n  rules { if x is A then y = 1 }\n}\n")
    root.write_text(text, encoding="utf-8")
    open_doc(client, root)
    got = shown(await diagnostics(client, root, 1))
    bad = await diagnostics(client, tmp_path / "bad.fz", None)  # not open: no version
    import fuzzydsl
    with pytest.raises(fzd.FuzzyDslError) as caught:
        fuzzydsl.load(root)
    want = sorted((d.severity.value, d.span.line - 1, d.span.column - 1, d.message)
                  for d in caught.value.diagnostics if d.span)
    assert got + shown(bad) == want and want
    assert "UTF-8" in want[0][3]
    # The server goes on: the import fixed on disk and announced, the root is clean.
    (tmp_path / "bad.fz").write_text("input x [0, 1] {\n  A B = tri_partition()\n}\n",
                                     encoding="utf-8")
    client.workspace_did_change_watched_files(lsp.DidChangeWatchedFilesParams([
        lsp.FileEvent(uri(tmp_path / "bad.fz"), lsp.FileChangeType.Changed)]))
    change(client, root, 2, text)
    assert await diagnostics(client, root, 2) == []
    close_doc(client, root)
