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

from fuzzydsl import diagnostics as fzd
from fuzzydsl.fmt import format_checked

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
    await lsp_client.initialize_session(lsp.InitializeParams(
        capabilities=lsp.ClientCapabilities(), root_uri=MODELS.as_uri()))
    yield
    await lsp_client.shutdown_session()


def uri(path: Path) -> str:
    return path.as_uri()


async def diagnostics(client: LanguageClient, path: Path, version: int
                      ) -> list[lsp.Diagnostic]:
    """The diagnostics published for `path` at `version` (waiting up to 30 s for them)."""
    async def wait() -> list[lsp.Diagnostic]:
        while PUBLISHED.get(uri(path), (None, []))[0] != version:
            await asyncio.sleep(0.005)
        return PUBLISHED[uri(path)][1]
    return await asyncio.wait_for(wait(), 30)


# The last diagnostics published for each URI, with their version: recorded by our own
# handler, since notifications arriving back to back would slip past wait_for_notification.
PUBLISHED: dict[str, tuple[int | None, list[lsp.Diagnostic]]] = {}


def _record(params: lsp.PublishDiagnosticsParams) -> None:
    PUBLISHED[params.uri] = (params.version, list(params.diagnostics))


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
