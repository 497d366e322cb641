"""An internal error inside the language server, end to end over stdio (issue 16): a request
whose handler fails is answered with an error; a check that fails is logged and shown on its
file as one error; and the server keeps serving both kinds of work afterwards.

The faults are injected by starting the real server from a small wrapper (below) that
replaces two of its functions with failing versions before it serves: `features.hover`
fails on line 0 of any file, and `analyse` fails for a root named `explodes.fz`. Nothing in
the server knows about the test.
"""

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
from pygls.exceptions import JsonRpcException
from pytest_lsp import ClientServerConfig, LanguageClient

ROOT = Path(__file__).resolve().parent.parent
VELOCITY = ROOT / "models" / "rules" / "velocity.fz"
ENV = {**os.environ, "PYTHONPATH": str(ROOT)}

WRAPPER = """
from pathlib import Path
from fuzzydsl.editor.lsp import features, server

real_hover, real_analyse = features.hover, server.analyse

def hover(view, names, offset):
    if view.text[:offset].count("\\n") == 0:
        raise RuntimeError("injected fault in hover")
    return real_hover(view, names, offset)

def analyse(root, texts):
    if Path(root).name == "explodes.fz":
        raise RuntimeError("injected fault in analyse")
    return real_analyse(root, texts)

features.hover, server.analyse = hover, analyse
server.run()
"""

PUBLISHED: dict[str, int | None] = {}
SHOWN: dict[str, list[lsp.Diagnostic]] = {}


def _record(params: lsp.PublishDiagnosticsParams) -> None:
    PUBLISHED[params.uri] = params.version
    SHOWN[params.uri] = list(params.diagnostics)


@pytest_lsp.fixture(scope="module", config=ClientServerConfig(
    server_command=[sys.executable, "-c", WRAPPER], server_env=ENV))
async def client(lsp_client: LanguageClient):  # type: ignore[no-untyped-def]
    lsp_client.protocol.fm.features[lsp.TEXT_DOCUMENT_PUBLISH_DIAGNOSTICS] = _record
    await lsp_client.initialize_session(lsp.InitializeParams(
        capabilities=lsp.ClientCapabilities(), root_uri=VELOCITY.parent.as_uri()))
    yield
    await lsp_client.shutdown_session()


async def _published(uri: str, version: int) -> None:
    async def wait() -> None:
        while PUBLISHED.get(uri) != version:
            await asyncio.sleep(0.005)
    await asyncio.wait_for(wait(), 30)


def _open(client: LanguageClient, uri: str, text: str) -> None:
    client.text_document_did_open(lsp.DidOpenTextDocumentParams(
        lsp.TextDocumentItem(uri, "fz", 1, text)))


def _hover(client: LanguageClient, uri: str, line: int, col: int):  # type: ignore[no-untyped-def]
    return client.text_document_hover_async(lsp.HoverParams(
        lsp.TextDocumentIdentifier(uri), lsp.Position(line, col)))


@pytest.mark.asyncio(loop_scope="module")
async def test_a_failing_request_is_answered_as_an_error_and_serving_goes_on(
        client: LanguageClient) -> None:
    text = VELOCITY.read_text(encoding="utf-8")
    _open(client, VELOCITY.as_uri(), text)
    await _published(VELOCITY.as_uri(), 1)
    with pytest.raises(JsonRpcException, match="injected fault in hover"):
        await _hover(client, VELOCITY.as_uri(), 0, 0)
    # the same request elsewhere in the file is served: a constant's hover gives its value
    row = text.splitlines().index("  S  = 20")
    found = await _hover(client, VELOCITY.as_uri(), row, 2)
    assert found is not None
    assert isinstance(found.contents, lsp.MarkupContent)
    assert "20" in found.contents.value
    # and the failing one fails again, rather than having broken anything for good
    with pytest.raises(JsonRpcException):
        await _hover(client, VELOCITY.as_uri(), 0, 1)


@pytest.mark.asyncio(loop_scope="module")
async def test_a_failing_check_is_logged_and_other_files_are_still_checked(
        client: LanguageClient, tmp_path: Path) -> None:
    text = VELOCITY.read_text(encoding="utf-8")
    bad = (tmp_path / "explodes.fz").as_uri()
    _open(client, bad, text)
    # the check of explodes.fz fails inside the server; the next file is still checked and
    # its diagnostics published, version by version
    good = tmp_path / "fine.fz"
    _open(client, good.as_uri(), text)
    await _published(good.as_uri(), 1)
    client.text_document_did_change(lsp.DidChangeTextDocumentParams(
        lsp.VersionedTextDocumentIdentifier(version=2, uri=good.as_uri()),
        [lsp.TextDocumentContentChangeWholeDocument(text.replace("S  = 20", "S  = 21"))]))
    await _published(good.as_uri(), 2)
    # the failed file is not left silent: one error says the check failed, and why
    await _published(bad, 1)
    error = lsp.DiagnosticSeverity.Error
    assert [(d.code, d.severity) for d in SHOWN[bad]] == [("internal", error)]
    assert "injected fault in analyse" in SHOWN[bad][0].message
    assert SHOWN[good.as_uri()] == []
    symbols = await client.text_document_document_symbol_async(lsp.DocumentSymbolParams(
        lsp.TextDocumentIdentifier(bad)))
    assert symbols is not None and "VR" in [s.name for s in symbols]
