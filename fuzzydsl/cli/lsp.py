"""`fuzzydsl lsp`: the language server, over stdin and stdout (needs `pip install '.[lsp]'`)."""

from __future__ import annotations

import argparse
import importlib.util
import sys

from .main import ExitCode, command


def _options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--stdio", action="store_true",
                   help="talk over stdin and stdout (the default and only transport; "
                   "accepted because editors pass it)")


@command("lsp", _options)
def cmd_lsp(args: argparse.Namespace) -> int:
    """Run the Language Server Protocol server for .fz files over stdin and stdout."""
    if importlib.util.find_spec("pygls") is None or importlib.util.find_spec("lsprotocol") is None:
        print("fuzzydsl: error: `fuzzydsl lsp` needs pygls and lsprotocol: "
              "pip install '.[lsp]'", file=sys.stderr)
        return ExitCode.ERROR
    from ..editor.lsp.server import run

    run()
    return ExitCode.OK
