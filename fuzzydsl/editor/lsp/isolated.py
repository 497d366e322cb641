"""A check of a model tree holding a long text, in a child process a newer text kills.

A worker thread cannot be stopped: a 10 MB paste keeps the parser busy for seconds before
it reaches the token cap (`parser.MAX_TOKENS`), and the check of the text typed after it
would wait for that. In a child process the superseded check is killed instead. Short
texts stay on the server's thread (their parse cache is what keeps a keystroke's check
fast). The child gets (root, texts, long files) pickled on stdin and answers with the
Analysis and the long files' views; both ends are this package, so pickle is safe.
"""

from __future__ import annotations

import asyncio
import contextlib
import pickle
import sys
from collections.abc import Callable, Mapping
from pathlib import Path

from .analysis import Analysis, FileView, analyse, view

Result = tuple[Analysis, dict[Path, FileView]]


async def analyse_isolated(root: Path, texts: Mapping[Path, str], long: list[Path],
                           superseded: Callable[[], bool]) -> Result | None:
    """`analyse(root, texts)` and the views of `long`, or None once `superseded()`."""
    proc = await asyncio.create_subprocess_exec(
        sys.executable, "-m", "fuzzydsl.editor.lsp.isolated", stdin=asyncio.subprocess.PIPE,
        stdout=asyncio.subprocess.PIPE)
    task = asyncio.ensure_future(proc.communicate(pickle.dumps((root, dict(texts), long))))
    try:
        while not task.done():
            if superseded():
                return None
            await asyncio.wait({task}, timeout=0.05)
        out, _err = task.result()
    finally:
        if not task.done():
            proc.kill()
            with contextlib.suppress(Exception):
                await task
    if proc.returncode != 0:
        raise RuntimeError(f"the check of {root} exited with status {proc.returncode}")
    result: Result = pickle.loads(out)
    return result


def main() -> None:
    """The child: read the request on stdin, write the result on stdout."""
    root, texts, long = pickle.load(sys.stdin.buffer)
    result = analyse(root, texts)
    views = {path: view(path, texts[path]) for path in long}
    sys.stdout.buffer.write(pickle.dumps((result, views)))


if __name__ == "__main__":
    main()
