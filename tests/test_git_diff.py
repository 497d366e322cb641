"""The git external diff driver, exercised through real `git diff` and `git log -p` runs."""

from __future__ import annotations

import os
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from fuzzydsl.cli.review import git_external_diff

ROOT = Path(__file__).resolve().parent.parent
DRIVER = f"{shlex.quote(sys.executable)} -m fuzzydsl git-diff"
ROW = "  VS      | S   S   Z   Z   S   M   L"
NEW_ROW = "  VS      | S   S   S   Z   S   M   L"

pytestmark = pytest.mark.skipif(shutil.which("git") is None, reason="git is not installed")


def git(repo: Path, *args: str) -> str:
    """Run git in `repo` with our driver configured; its stdout."""
    env = {**os.environ, "GIT_CONFIG_NOSYSTEM": "1", "GIT_CONFIG_GLOBAL": os.devnull,
           "HOME": str(repo), "GIT_PAGER": "cat"}
    done = subprocess.run(
        ["git", "-c", f"diff.fuzzydsl.command={DRIVER}", "-c", "user.name=t",
         "-c", "user.email=t@example.com", *args],
        cwd=repo, env=env, capture_output=True, text=True, check=True)
    return done.stdout


@pytest.fixture()
def repo(tmp_path: Path) -> Path:
    """A repository holding target_flc.fz and the velocity tables it imports."""
    (tmp_path / "rules").mkdir()
    shutil.copy(ROOT / "models" / "target_flc.fz", tmp_path / "target_flc.fz")
    shutil.copy(ROOT / "models" / "rules" / "velocity.fz", tmp_path / "rules" / "velocity.fz")
    (tmp_path / ".gitattributes").write_text("*.fz diff=fuzzydsl\n")
    git(tmp_path, "init", "-q")
    git(tmp_path, "add", "-A")
    git(tmp_path, "commit", "-q", "-m", "models")
    return tmp_path


def edit(path: Path, old: str, new: str) -> None:
    text = path.read_text()
    assert old in text
    path.write_text(text.replace(old, new, 1))


def test_git_diff_shows_the_cell_change(repo: Path) -> None:
    edit(repo / "rules" / "velocity.fz", ROW, NEW_ROW)
    out = git(repo, "diff")
    assert "fuzzydsl diff a/rules/velocity.fz b/rules/velocity.fz" in out
    assert "table VR: 1 cell changed" in out
    assert "  VS      | .   .   Z -> S  .  .   .   ." in out
    assert "@@" not in out  # git's own line diff was replaced


def test_git_log_shows_the_diff_of_a_commit(repo: Path) -> None:
    edit(repo / "rules" / "velocity.fz", ROW, NEW_ROW)
    git(repo, "commit", "-q", "-am", "fix a cell")
    out = git(repo, "log", "-p", "--ext-diff", "-1")
    assert "fix a cell" in out
    assert "Z -> S" in out


def test_importing_file_resolves_imports_from_the_working_tree(repo: Path) -> None:
    edit(repo / "target_flc.fz", "default 0", "default 5")
    out = git(repo, "diff")
    assert "~ controller target: default VR: 0 -> 5" in out
    assert "cannot compare" not in out


def test_formatting_only_change(repo: Path) -> None:
    edit(repo / "rules" / "velocity.fz", "  S  = 20\n", "  S   =    20   # re-spaced\n")
    out = git(repo, "diff")
    assert "fuzzydsl diff a/rules/velocity.fz b/rules/velocity.fz\nno semantic change\n" in out


def test_added_file_shows_every_declaration_as_added(repo: Path) -> None:
    (repo / "extra.fz").write_text("output w [0, 1]\n")
    git(repo, "add", "extra.fz")
    out = git(repo, "diff", "--cached")
    assert "+ variable w: output w [0, 1]" in out


def test_broken_version_falls_back_to_a_line_diff(repo: Path) -> None:
    edit(repo / "rules" / "velocity.fz", "consts speed mm/s {", "consts speed mm/s {{")
    out = git(repo, "diff")
    assert "cannot compare the models; a line diff follows" in out
    assert "+consts speed mm/s {{" in out


def test_driver_arguments() -> None:
    assert git_external_diff(["a.fz"]) == "* Unmerged path a.fz\n"
    assert "expected git's 7 arguments" in git_external_diff(["a", "b", "c"])
