"""Latency of the language server's diagnostics (issue 16).

    python bench/bench_lsp.py [--changes 100]

Starts `python -m fuzzydsl lsp`, opens models/khepera_hierarchy.fz and
models/rules/velocity.fz, then makes one-character changes to velocity.fz (the first cell
of Table I, S -> M and back: each version is a valid model, re-checked through the whole
hierarchy that imports it) and times, in wall-clock time, from sending each change to the
arrival of the diagnostics published for that version. Prints the median, 90th percentile
and maximum. One change at a time: the next is sent when the last one's diagnostics arrive.
"""

from __future__ import annotations

import argparse
import asyncio
import os
import statistics
import sys
import time
from pathlib import Path

from lsprotocol import types as lsp
from pygls.lsp.client import LanguageClient

ROOT = Path(__file__).resolve().parent.parent
HIERARCHY = (ROOT / "models" / "khepera_hierarchy.fz").resolve()
VELOCITY = (ROOT / "models" / "rules" / "velocity.fz").resolve()


async def run(changes: int) -> list[float]:
    client = LanguageClient("bench", "1")
    arrived: dict[tuple[str, int | None], float] = {}
    event = asyncio.Event()

    @client.feature(lsp.TEXT_DOCUMENT_PUBLISH_DIAGNOSTICS)
    def published(params: lsp.PublishDiagnosticsParams) -> None:
        arrived[(params.uri, params.version)] = time.perf_counter()
        event.set()

    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    await client.start_io(sys.executable, "-m", "fuzzydsl", "lsp", env=env)
    await client.initialize_async(lsp.InitializeParams(capabilities=lsp.ClientCapabilities()))
    client.initialized(lsp.InitializedParams())

    async def wait(uri: str, version: int) -> float:
        while (uri, version) not in arrived:
            event.clear()
            await asyncio.wait_for(event.wait(), 60)
        return arrived[(uri, version)]

    for path in (HIERARCHY, VELOCITY):
        client.text_document_did_open(lsp.DidOpenTextDocumentParams(lsp.TextDocumentItem(
            path.as_uri(), "fz", 1, path.read_text(encoding="utf-8"))))
        await wait(path.as_uri(), 1)
    text = VELOCITY.read_text(encoding="utf-8")
    offset = text.index("  VS      | S") + 12
    line = text.count("\n", 0, offset)
    col = offset - (text.rfind("\n", 0, offset) + 1)
    rng = lsp.Range(lsp.Position(line, col), lsp.Position(line, col + 1))
    latencies = []
    for k in range(changes):
        version = k + 2
        sent = time.perf_counter()
        client.text_document_did_change(lsp.DidChangeTextDocumentParams(
            lsp.VersionedTextDocumentIdentifier(version=version, uri=VELOCITY.as_uri()),
            [lsp.TextDocumentContentChangePartial(range=rng, text="M" if k % 2 == 0 else "S")]))
        latencies.append(await wait(VELOCITY.as_uri(), version) - sent)
    await client.shutdown_async(None)
    client.exit(None)
    await client.stop()
    return latencies


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--changes", type=int, default=100)
    args = parser.parse_args()
    ms = sorted(1000 * t for t in asyncio.run(run(args.changes)))
    p90 = ms[int(0.9 * (len(ms) - 1))]
    print(f"diagnostics after a one-character change in velocity.fz, khepera_hierarchy.fz open "
          f"({len(ms)} changes): median {statistics.median(ms):.1f} ms, "
          f"p90 {p90:.1f} ms, max {ms[-1]:.1f} ms")


if __name__ == "__main__":
    main()
