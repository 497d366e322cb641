"""The CLI reference (docs/cli.md), generated from the argparse definitions themselves.

`python -m fuzzydsl.cli.reference > docs/cli.md` regenerates it; a test fails when the
checked-in file differs, so the reference cannot drift from the commands.
"""

from __future__ import annotations

import argparse
import os

from .main import COMMANDS, build_parser

EXIT_STATUS: dict[str, str] = {
    "compile": "0 compiled; 2 the model (or an option) has an error",
    "run": "0 simulated (whether or not every robot reached); 2 bad model, scenarios or option",
    "eval": "0 every row evaluated and written; 2 bad model, data file, output or option "
            "(every bad cell reported at its line and column; nothing written to -o)",
    "tune": "0 tuned and written; 2 bad model, scenarios, settings, output or option; "
            "130 interrupted (the best so far is written and reported)",
    "graph": "0 drawn or printed; 2 no system, bad model or option",
    "fmt": "0 formatted (with --check: nothing would change); 1 with --check: some files "
           "would change; 2 a file has errors",
    "diff": "0 the models mean the same; 1 they differ; 2 error",
    "explain": "0 explained; 2 bad model, input or option",
    "git-diff": "0 even when a side does not load, so that git goes on with the next file "
                "(errors are printed, and a line diff follows); 2 a file git names is missing "
                "or not a regular file",
    "plot": "0 drawn; 2 bad model or option",
    "export": "0 exported; 2 the model cannot be expressed in the format, or bad input",
    "import": "0 imported; 2 the file has an error (reported at its own line and column)",
    "check": "0 analysed, whether or not there are warnings; 2 with --strict: some finding "
             "(reported as an error), or a bad model or option",
    "lsp": "0 the client ended the session; 2 pygls or lsprotocol is missing "
           "(`pip install '.[lsp]'`)",
}


# The rules of fuzzydsl/files/outputs.py, as users read them.
FILES_WRITTEN = [
    "## Files a command writes", "",
    "Every output a command will write (`compile --emit`, `export -o`, `import -o`, "
    "`fmt --in-place`, `plot -o`, `graph -o`, `run --plot`, `eval -o`, `tune -o`, `--in-place`, "
    "`--report`, `--checkpoint`, `--plot`) is checked before any work starts (before the "
    "first generation of `tune`); every problem is reported at once, one line each, with "
    "exit status 2, and nothing is written.", "",
    "- No output lands on a file the command reads: the model, a file it imports, the "
    "scenario, settings, data or `--resume` file. Not even with `--force`: paths are compared "
    "after following symlinks, and as device and inode, so a link does not get round it. "
    "`fmt --in-place` and `tune --in-place` rewrite their own input, as asked.",
    "- An existing file is replaced only with `--force` (rewrites in place need none).",
    "- A symlink is written through: the file it points to gets the new content and the link "
    "stays a link. A dangling symlink creates the file it points to, without `--force` "
    "(nothing is overwritten). Symlinked folders on the way are followed, as the system "
    "does; `tune -o LINK.fz` puts the imported files beside the link's target, where "
    "loading the link finds them.",
    "- Missing folders are created; the nearest existing one must be a writable folder. A "
    "folder, a device or pipe, a symlink loop, or two outputs on one file are refused.",
    "- `tune` with no output at all (no `-o`, `--in-place`, `--report`, `--checkpoint` or "
    "`--plot`) is refused before it starts. Its model files (`-o` writes the root and every "
    "import, `--in-place` the changed ones) are written all or none.",
    "",
]


def _usage(parser: argparse.ArgumentParser) -> str:
    return parser.format_usage().replace("usage: ", "").strip()


def _option_rows(parser: argparse.ArgumentParser) -> list[tuple[str, str]]:
    rows = []
    for action in parser._actions:  # argparse keeps no public list of its actions
        if isinstance(action, argparse._HelpAction):
            continue
        names = ", ".join(action.option_strings) or action.dest
        if action.option_strings and action.nargs != 0:
            metavar = action.metavar or action.dest.upper()
            if isinstance(metavar, tuple):
                metavar = " ".join(metavar)
            names += f" {metavar}"
        text = (action.help or "").replace("|", "\\|")
        if action.choices:
            text += f" (one of: {', '.join(map(str, action.choices))})"
        if action.default not in (None, False, argparse.SUPPRESS) and action.option_strings:
            text += f" (default: {action.default})"
        rows.append((names, text.strip()))
    return rows


def reference() -> str:
    """The whole reference as Markdown."""
    os.environ["COLUMNS"] = "100"  # argparse wraps usage to the terminal: fix the width
    parser = build_parser()
    subparsers = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    lines = ["# CLI reference", "",
             "Generated by `python -m fuzzydsl.cli.reference` from the command definitions; "
             "do not edit by hand.", "",
             "Every command prints model errors as `file:line:col: error: message`, the source "
             "line and a caret, all errors of a run at once, and exits with status 2; it never "
             "overwrites a file it was not asked to write, and writes atomically.", "",
             *FILES_WRITTEN]
    # Registration order depends on which modules were imported first: fix the order here.
    order = [n for n in EXIT_STATUS if n in COMMANDS]
    order += sorted(n for n in COMMANDS if n not in order)
    for name in order:
        sub = subparsers.choices[name]
        doc = (COMMANDS[name][1].__doc__ or "").strip().splitlines()
        lines += [f"## `fuzzydsl {name}`", ""]
        if doc:
            lines += [doc[0], ""]
        lines += ["```", _usage(sub), "```", "", "| argument | meaning |", "|---|---|"]
        lines += [f"| `{n}` | {t} |" for n, t in _option_rows(sub)]
        lines += ["", f"Exit status: {EXIT_STATUS.get(name, '0 success; 2 error')}.", ""]
    return "\n".join(lines)


if __name__ == "__main__":
    print(reference(), end="")
