"""Every command in the docs is run, and its printed output compared, so the docs cannot rot.

Convention in docs/*.md and README.md:
- a fenced block opened with ```console holds `$ command` lines, each followed by the
  output it prints (stdout and stderr together). `$ echo $?` prints the previous exit
  status. A line `...` in an expected output matches any run of lines; a line ending in
  ` ...` matches any line that starts with the text before it (for timings).
- a fenced block opened with ```fz file=NAME (or ```yaml, ```csv or ```c file=NAME) is written
  to NAME in the working folder before the commands of that document run.
Commands run in a temporary copy of the repository's models/ and docs/ folders, with
`fuzzydsl` meaning this checkout's CLI.
"""

from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
FENCE = re.compile(r"^```(\w+)([^\n]*)\n(.*?)^```", re.MULTILINE | re.DOTALL)


@dataclass
class Step:
    command: str
    expected: list[str]


def _blocks(text: str) -> tuple[dict[str, str], list[list[Step]]]:
    files: dict[str, str] = {}
    sessions: list[list[Step]] = []
    for lang, info, body in FENCE.findall(text):
        m = re.search(r"file=(\S+)", info)
        if lang in ("fz", "yaml", "csv", "c") and m:
            files[m.group(1)] = body
        elif lang == "console":
            steps: list[Step] = []
            continued = False
            for line in body.splitlines():
                if continued:  # a command continued with a trailing backslash
                    steps[-1].command = steps[-1].command[:-1] + " " + line.strip()
                elif line.startswith("$ "):
                    steps.append(Step(line[2:], []))
                elif steps:
                    steps[-1].expected.append(line)
                continued = bool(steps) and not steps[-1].expected and \
                    steps[-1].command.endswith("\\")
            sessions.append(steps)
    return files, sessions


def _matches(expected: list[str], got: list[str]) -> bool:
    """Line-by-line equality, where a `...` line matches any run of lines."""
    if not expected:
        return not got
    if expected[0] == "...":
        return any(_matches(expected[1:], got[k:]) for k in range(len(got) + 1))
    return bool(got) and _line_matches(expected[0], got[0]) and _matches(expected[1:], got[1:])


def _line_matches(expected: str, got: str) -> bool:
    """Equal lines; an expected line ending in ` ...` matches any line with that start."""
    if expected.endswith(" ...") and expected.strip() != "...":
        return got.startswith(expected[:-3])
    return got.rstrip() == expected.rstrip()


DOC_CASES = [d for d in DOCS if "```console" in d.read_text()]


@pytest.mark.parametrize("doc", DOC_CASES, ids=[d.name for d in DOC_CASES])
def test_doc_commands(doc: Path, tmp_path: Path) -> None:
    files, sessions = _blocks(doc.read_text())
    work = tmp_path / "repo"
    shutil.copytree(ROOT / "models", work / "models")
    shutil.copytree(ROOT / "docs", work / "docs")
    for name, body in files.items():
        (work / name).parent.mkdir(parents=True, exist_ok=True)
        (work / name).write_text(body)
    bindir = tmp_path / "bin"
    bindir.mkdir()
    shim = bindir / "fuzzydsl"
    shim.write_text(f"#!/bin/sh\nexec {shlex.quote(sys.executable)} -m fuzzydsl \"$@\"\n")
    shim.chmod(0o755)
    env = {**os.environ, "PATH": f"{bindir}{os.pathsep}{os.environ['PATH']}",
           "COLUMNS": "100", "NO_COLOR": "1"}
    for steps in sessions:
        status = 0
        for step in steps:
            if step.command.strip() == "echo $?":
                got = [str(status)]
            else:
                proc = subprocess.run(["bash", "-c", step.command], cwd=work, env=env,
                                      capture_output=True, text=True, timeout=900,
                                      check=False)
                status = proc.returncode
                got = (proc.stdout + proc.stderr).splitlines()
            assert _matches(step.expected, got), (
                f"{doc.name}: `{step.command}` printed:\n" + "\n".join(got)
                + "\n--- the docs expect:\n" + "\n".join(step.expected))


def test_cli_reference_is_current() -> None:
    """docs/cli.md is what `python -m fuzzydsl.cli.reference` generates today."""
    from fuzzydsl.cli.reference import reference

    assert (ROOT / "docs" / "cli.md").read_text() == reference(), (
        "docs/cli.md is out of date: run `python -m fuzzydsl.cli.reference > docs/cli.md`")


# ---- the README's quick start: one line each, its own venv, the test line is what CI runs ----

VENV = "python3 -m venv .venv && . .venv/bin/activate && "


def _quick_start() -> list[str]:
    """The README's ```sh blocks, each one command on one line."""
    blocks = [body for lang, _info, body in FENCE.findall((ROOT / "README.md").read_text())
              if lang == "sh"]
    lines = [[line for line in body.splitlines() if line.strip()] for body in blocks]
    assert all(len(block) == 1 for block in lines), f"a quick-start block is not one line: {lines}"
    return [block[0] for block in lines]


def _ci_commands() -> list[str]:
    """The command lines of .ci/run, without comments, blank lines and the shebang."""
    text = (ROOT / ".ci" / "run").read_text()
    return [line for line in text.splitlines() if line.strip() and not line.startswith("#")]


def test_quick_start_commands_make_their_own_venv() -> None:
    """Each line works where the system Python refuses pip outside a venv (PEP 668)."""
    commands = _quick_start()
    assert len(commands) == 2, commands
    for cmd in commands:
        assert cmd.startswith(VENV + "pip install "), cmd
    assert commands[0].endswith(
        " && fuzzydsl run models/khepera_hierarchy.fz --plot out.png --force")
    assert commands[1].endswith(" && python -m pytest")


def test_ci_runs_the_readme_test_command() -> None:
    """.ci/run builds the peer environment, then runs the README's test line verbatim, last."""
    ci = _ci_commands()
    assert ci[-1] == _quick_start()[1], f".ci/run ends with {ci[-1]!r}"
    assert "bash .ci/peer-env.sh --with-cli" in ci[:-1]
    assert "export FUZZYDSL_REQUIRE_PEER=1" in " ".join(ci[:-1])


def test_quick_start_run_command(tmp_path: Path) -> None:
    """The first line's `fuzzydsl run ...`, after its install steps, works and draws the paths."""
    command = _quick_start()[0].split(" && ")[-1]
    shutil.copytree(ROOT / "models", tmp_path / "models")
    argv = shlex.split(command)
    assert argv[0] == "fuzzydsl"
    proc = subprocess.run([sys.executable, "-m", "fuzzydsl", *argv[1:]], cwd=tmp_path,
                          capture_output=True, text=True, timeout=900, check=False,
                          env={**os.environ, "NO_COLOR": "1"})
    assert proc.returncode == 0, proc.stderr
    assert "7/7 reached their target without collision" in proc.stdout
    assert (tmp_path / "out.png").read_bytes().startswith(b"\x89PNG")
    # Run again, as a user re-running the quick start does: --force redraws the picture.
    again = subprocess.run([sys.executable, "-m", "fuzzydsl", *argv[1:]], cwd=tmp_path,
                           capture_output=True, text=True, timeout=900, check=False)
    assert again.returncode == 0, again.stderr
