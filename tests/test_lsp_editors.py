"""The editor packages: the VS Code manifest points at files that exist, and its TextMate
grammar (read with a small scanner: leftmost match wins, the first pattern on a tie)
scopes every word of every bundled model and knows every keyword of fz.lark."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
VSCODE = ROOT / "editors" / "vscode"
GRAMMAR = json.loads((VSCODE / "syntaxes" / "fz.tmLanguage.json").read_text(encoding="utf-8"))
MODELS = sorted([*(ROOT / "models").rglob("*.fz"), *(ROOT / "tests/fixtures/valid").rglob("*.fz")])


def patterns() -> list[tuple[str, re.Pattern[str]]]:
    out = []
    for include in GRAMMAR["patterns"]:
        rule = GRAMMAR["repository"][include["include"].lstrip("#")]
        name = rule.get("name") or rule["captures"]["1"]["name"]
        out.append((name, re.compile(rule["match"])))
    return out


def scopes(line: str) -> list[tuple[str, str]]:
    """(text, scope) pieces of one line; unscoped text gets the scope ''."""
    pats = patterns()
    out: list[tuple[str, str]] = []
    pos = 0
    while pos < len(line):
        best: tuple[int, int, str, re.Match[str]] | None = None
        for order, (name, pat) in enumerate(pats):
            m = pat.search(line, pos)
            if m and m.end() > m.start() and (best is None or (m.start(), order) < best[:2]):
                best = (m.start(), order, name, m)
        if best is None:
            out.append((line[pos:], ""))
            break
        start, _, name, m = best
        if start > pos:
            out.append((line[pos:start], ""))
        out.append((m.group(), name))
        pos = m.end()
    return out


def test_the_manifest_names_files_that_exist() -> None:
    manifest = json.loads((VSCODE / "package.json").read_text(encoding="utf-8"))
    (lang,) = manifest["contributes"]["languages"]
    assert lang["id"] == "fz" and lang["extensions"] == [".fz"]
    assert (VSCODE / lang["configuration"]).is_file()
    (grammar,) = manifest["contributes"]["grammars"]
    assert grammar["scopeName"] == GRAMMAR["scopeName"]
    assert (VSCODE / grammar["path"]).resolve() == (VSCODE / "syntaxes/fz.tmLanguage.json")
    assert (VSCODE / manifest["main"]).is_file()
    json.loads((VSCODE / "language-configuration.json").read_text(encoding="utf-8"))


def test_every_keyword_of_the_grammar_is_scoped_a_keyword() -> None:
    words = set(re.findall(r'"([a-z]+)"', (ROOT / "fuzzydsl/lang/fz.lark").read_text()))
    for word in words:
        ((_text, scope),) = scopes(word)
        assert scope.startswith(("keyword.", "storage.")), (word, scope)


@pytest.mark.parametrize("path", MODELS, ids=lambda p: str(p.relative_to(ROOT)))
def test_only_blanks_and_brackets_are_left_unscoped(path: Path) -> None:
    for line in path.read_text(encoding="utf-8").splitlines():
        left = "".join(t for t, s in scopes(line) if not s)
        assert re.fullmatch(r"[\s\[\](){},:]*", left), (line, left)


def test_a_comment_hides_what_follows_and_numbers_are_numbers() -> None:
    assert scopes("  S = 20  # table VR") == [
        ("  ", ""), ("S", "variable.other.fz"), (" ", ""), ("=", "keyword.operator.fz"),
        (" ", ""), ("20", "constant.numeric.fz"), ("  ", ""),
        ("# table VR", "comment.line.number-sign.fz")]


def test_the_textmate_grammar_names_every_registered_shape() -> None:
    """The grammar lists the shapes by hand: a shape added to the registry must be added there."""
    import json
    import re

    from fuzzydsl.lang.membership import SHAPES

    grammar = json.loads((ROOT / "editors" / "vscode" / "syntaxes" / "fz.tmLanguage.json")
                         .read_text(encoding="utf-8"))
    text = json.dumps(grammar)
    (names,) = re.findall(r"\(gauss\|([a-z0-9_|]+)\)", text)
    assert set(SHAPES) <= {"gauss", *names.split("|")}


def test_every_bundled_model_has_a_grammar_snapshot() -> None:
    """vscode-tmgrammar-snap (run by .ci/run where Node.js is) reads each bundled model
    through a link under editors/vscode/tests/snap/ and compares it with its .snap."""
    snap = VSCODE / "tests" / "snap"
    models = sorted(p.relative_to(ROOT) for p in (ROOT / "models").rglob("*.fz"))
    links = sorted(p.relative_to(snap) for p in snap.rglob("*.fz"))
    assert links == models
    for rel in models:
        link = snap / rel
        assert link.is_symlink() and link.resolve() == (ROOT / rel).resolve(), rel
        assert (snap / f"{rel}.snap").is_file(), rel


def test_the_grammar_tester_is_pinned() -> None:
    manifest = json.loads((VSCODE / "package.json").read_text(encoding="utf-8"))
    version = manifest["devDependencies"]["vscode-tmgrammar-test"]
    assert re.fullmatch(r"\d+\.\d+\.\d+", version), version
    lock = json.loads((VSCODE / "package-lock.json").read_text(encoding="utf-8"))
    assert lock["packages"]["node_modules/vscode-tmgrammar-test"]["version"] == version
    assert "tests/unit/*.test.fz" in manifest["scripts"]["test:grammar"]
