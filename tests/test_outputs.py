"""Every file-writing option of every command, pointed where it must not write or may.

Each refused case exits 2 with one line per problem and leaves every file of the tree as it
was (bytes, mtimes, symlinks); each allowed case writes exactly the expected content, through
a symlink to its target, with the link kept. The rules are in `fuzzydsl/files/outputs.py`.

The read-only folder: the tests run as root, which ignores permission bits, so the folder is
made immutable with `chattr +i` (root cannot create files in it either, and `os.access`
reports it not writable); without root, `chmod 0555` does the same. Where neither works the
read-only cases are skipped.
"""

from __future__ import annotations

import os
import shutil
import stat
import subprocess
import sys
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

from fuzzydsl.cli import tune as cli_tune
from fuzzydsl.cli.main import main
from fuzzydsl.files.atomic import WriteError, write_files_atomic

ROOT = Path(__file__).resolve().parents[1]
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"

SCENARIOS = """
defaults: {t_max: 3}
scenarios:
  - {name: near, start: [0, 0], heading: 0, target: [60, 20]}
"""


# ---- the tree and its snapshot --------------------------------------------------------


@dataclass
class Tree:
    root: Path

    @property
    def model(self) -> Path:
        return self.root / "m" / "khepera_hierarchy.fz"

    @property
    def imported(self) -> Path:
        return self.root / "m" / "rules" / "velocity.fz"

    @property
    def scenarios(self) -> Path:
        return self.root / "s" / "scen.yaml"

    @property
    def fll(self) -> Path:
        return self.root / "in" / "target.fll"


def _make_read_only(folder: Path) -> Callable[[], None] | None:
    """Make `folder` unwritable for this process; the undo, or None when impossible."""
    if os.geteuid() != 0:
        folder.chmod(0o555)
        return lambda: folder.chmod(0o755)
    if shutil.which("chattr") is None:
        return None
    if subprocess.run(["chattr", "+i", str(folder)], capture_output=True).returncode != 0:
        return None

    def undo() -> None:
        subprocess.run(["chattr", "-i", str(folder)], check=True)

    return undo


@pytest.fixture()
def tree(tmp_path: Path) -> Iterator[Tree]:
    """The model with its imports and scenarios, an FLL file, and things to write onto."""
    m = tmp_path / "m"
    m.mkdir()
    for name in ("khepera_hierarchy.fz", "target_flc.fz"):
        shutil.copy(ROOT / "models" / name, m / name)
    shutil.copytree(ROOT / "models" / "rules", m / "rules")
    (tmp_path / "s").mkdir()
    (tmp_path / "s" / "scen.yaml").write_text(SCENARIOS)
    (tmp_path / "in").mkdir()
    assert main(["export", str(m / "target_flc.fz"), "-o", str(tmp_path / "in" / "target.fll")]
                ) == 0
    (tmp_path / "dir").mkdir()
    (tmp_path / "plain").write_text("a plain file\n")
    (tmp_path / "real").mkdir()
    (tmp_path / "ro").mkdir()
    undo = _make_read_only(tmp_path / "ro")
    yield Tree(tmp_path)
    if undo is not None:
        undo()


def snapshot(root: Path) -> dict[str, tuple[object, ...]]:
    """Every entry under `root`: kind, then link target or bytes and mtime."""
    out: dict[str, tuple[object, ...]] = {}
    for folder, dirs, files in os.walk(root):
        for name in [*dirs, *files]:
            p = Path(folder) / name
            st = p.lstat()
            if p.is_symlink():
                out[str(p)] = ("link", os.readlink(p))
            elif p.is_dir():
                out[str(p)] = ("dir",)
            elif stat.S_ISREG(st.st_mode):
                out[str(p)] = ("file", p.read_bytes(), st.st_mtime_ns)
            else:  # a pipe: reading it would block
                out[str(p)] = ("other", st.st_mode, st.st_mtime_ns)
    return out


# ---- the writers: every file-writing option of every command -------------------------------


@dataclass(frozen=True)
class Writer:
    name: str
    ext: str
    args: Callable[[Tree, str], list[str]]
    reads_scenarios: bool = False

    def __str__(self) -> str:
        return self.name


def _tune(t: Tree, option: str, out: str) -> list[str]:
    return ["tune", str(t.model), "--scenarios", str(t.scenarios), "--generations", "100000",
            "--population", "4", "--slots", "VR[S,*", option, out]


WRITERS = [
    Writer("compile --emit", ".py",
           lambda t, o: ["compile", str(t.model), "--emit", "python", o]),
    Writer("export -o", ".fll", lambda t, o: ["export", str(t.model), "--controller", "target",
                                               "--to", "fll", "-o", o]),
    Writer("import -o", ".fz", lambda t, o: ["import", str(t.fll), "-o", o]),
    Writer("plot -o", ".svg", lambda t, o: ["plot", str(t.model), "-o", o]),
    Writer("graph -o", ".svg", lambda t, o: ["graph", str(t.model), "-o", o]),
    Writer("run --plot", ".png", lambda t, o: ["run", str(t.model), "--scenarios",
                                               str(t.scenarios), "--backend", "numpy",
                                               "--plot", o], reads_scenarios=True),
    Writer("tune -o", ".fz", lambda t, o: _tune(t, "-o", o), reads_scenarios=True),
    Writer("tune --report", ".md", lambda t, o: _tune(t, "--report", o), reads_scenarios=True),
    Writer("tune --checkpoint", ".json", lambda t, o: _tune(t, "--checkpoint", o),
           reads_scenarios=True),
    Writer("tune --plot", ".png", lambda t, o: _tune(t, "--plot", o), reads_scenarios=True),
]


@pytest.fixture(autouse=True)
def no_ga(monkeypatch: pytest.MonkeyPatch) -> None:
    """A refused tune must stop before its first simulation: any simulation fails the test."""

    def started(*_args: object, **_kw: object) -> None:
        raise AssertionError("tune started simulating before refusing its outputs")

    monkeypatch.setattr(cli_tune.TuneProblem, "simulate", started)
    monkeypatch.setattr(cli_tune, "run_ga", started)


# ---- where the writers point: each gives the path and the message's key phrase -------------


def _alias(t: Tree, w: Writer, to: Path, kind: str) -> str:
    """A symlink or hard link with the writer's extension onto `to`."""
    p = t.root / f"alias-{kind}{w.ext}"
    if kind == "symlink":
        p.symlink_to(to)
    else:
        os.link(to, p)
    return str(p)


def _model(t: Tree, w: Writer) -> str:
    # Picture writers check the extension first, so they meet the model through a link.
    return str(t.model) if w.ext == ".fz" else _alias(t, w, t.model, "symlink")


def _loop(t: Tree, w: Writer) -> str:
    p = t.root / f"loop{w.ext}"
    p.symlink_to(p.name)
    return str(p)


def _folder(t: Tree, w: Writer) -> str:
    p = t.root / f"folder{w.ext}"  # the extension the writer wants, on a folder
    p.mkdir()
    return str(p)


def _under_file(t: Tree, w: Writer) -> str:
    return str(t.root / "plain" / f"x{w.ext}")


REFUSED: dict[str, tuple[Callable[[Tree, Writer], str], str]] = {
    "the model": (_model, "would overwrite the model '"),
    "an import": (lambda t, w: _alias(t, w, t.imported, "symlink"),
                  "would overwrite the imported file '"),
    "a hard link to the model": (lambda t, w: _alias(t, w, t.model, "hard"),
                                 "would overwrite the model '"),
    "a read-only folder": (lambda t, w: str(t.root / "ro" / f"out{w.ext}"),
                           "' is not writable"),
    "a folder": (_folder, "' is a folder, not a file"),
    "a symlink loop": (_loop, "' is a symlink loop"),
    "a path through a file": (_under_file, "/plain' is not a folder"),
}


def _needs_read_only(case: str, t: Tree) -> None:
    if case == "a read-only folder" and os.access(t.root / "ro", os.W_OK):
        pytest.skip("no way to make a read-only folder here")


def _refused(t: Tree, argv: list[str], phrase: str, capsys: pytest.CaptureFixture[str],
             lines: int = 1) -> None:
    """Exit 2, `lines` one-line errors (the first with `phrase`), and nothing changed."""
    before = snapshot(t.root)
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == lines, err
    assert all(e.startswith("fuzzydsl: error: ") for e in err), err
    assert phrase in err[0], err[0]
    assert snapshot(t.root) == before


@pytest.mark.parametrize("force", [False, True], ids=["", "force"])
@pytest.mark.parametrize("case", list(REFUSED))
@pytest.mark.parametrize("writer", WRITERS, ids=str)
def test_refused_even_with_force(tree: Tree, writer: Writer, case: str, force: bool,
                                 capsys: pytest.CaptureFixture[str]) -> None:
    _needs_read_only(case, tree)
    where, phrase = REFUSED[case]
    if writer.name == "import -o" and case == "an import":
        pytest.skip("import reads no model")
    if writer.name == "import -o" and case in ("the model", "a hard link to the model"):
        where = lambda t, w: str(t.fll)  # noqa: E731  (import reads the FLL file, not a model)
        phrase = "would overwrite the input file '"
    if writer.name == "tune -o" and case == "the model":
        # The root holds no tuned slot (its copy onto itself is skipped); the tuned copy of
        # rules/velocity.fz would land on the original.
        phrase = "-o (tuned copy of an import) '"
    if writer.name == "tune -o" and case == "a hard link to the model":
        where = lambda t, w: _alias(t, w, t.imported, "hard")  # noqa: E731  (a tuned file)
        phrase = "would overwrite the imported file '"
    argv = writer.args(tree, where(tree, writer)) + (["--force"] if force else [])
    _refused(tree, argv, phrase, capsys)


@pytest.mark.parametrize("writer", [w for w in WRITERS if w.reads_scenarios], ids=str)
def test_never_over_the_scenario_file(tree: Tree, writer: Writer,
                                      capsys: pytest.CaptureFixture[str]) -> None:
    target = str(tree.scenarios) if writer.ext == ".fz" else _alias(
        tree, writer, tree.scenarios, "symlink")
    argv = [*writer.args(tree, target), "--force"]
    _refused(tree, argv, "would overwrite the scenario file '", capsys)


@pytest.mark.parametrize("writer", WRITERS, ids=str)
def test_existing_file_needs_force(tree: Tree, writer: Writer,
                                   capsys: pytest.CaptureFixture[str]) -> None:
    existing = tree.root / f"old{writer.ext}"
    existing.write_text("old\n")
    _refused(tree, writer.args(tree, str(existing)), "' exists; pass --force to overwrite it",
             capsys)


@pytest.mark.parametrize("writer", WRITERS, ids=str)
def test_existing_symlink_target_needs_force(tree: Tree, writer: Writer,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    (tree.root / "real" / f"t{writer.ext}").write_text("old\n")
    link = tree.root / f"link{writer.ext}"
    link.symlink_to(tree.root / "real" / f"t{writer.ext}")
    _refused(tree, writer.args(tree, str(link)), "exists; pass --force", capsys)


def test_all_problems_at_once(tree: Tree, capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["tune", str(tree.model), "--scenarios", str(tree.scenarios), "--report",
            str(tree.model), "--checkpoint", str(tree.root / "dir"), "--plot",
            str(tree.root / "plain.png"), "-o", str(tree.root / "new" / "x.fz")]
    (tree.root / "plain.png").write_text("old")
    before = snapshot(tree.root)
    assert main(argv) == 2
    assert capsys.readouterr().err.splitlines() == [
        f"fuzzydsl: error: --report '{tree.model}' would overwrite the model "
        f"'{tree.model}', which this command reads; choose another file",
        f"fuzzydsl: error: --checkpoint '{tree.root / 'dir'}' is a folder, not a file",
        f"fuzzydsl: error: '{tree.root / 'plain.png'}' exists; pass --force to overwrite it",
    ]
    assert snapshot(tree.root) == before


# ---- allowed: the exact content, through symlinks --------------------------------------


def _expected(writer: Writer, tree: Tree, capsys: pytest.CaptureFixture[str]) -> bytes | None:
    """What the writer writes, from the same command printing to stdout (None: a picture)."""
    if writer.name == "compile --emit":
        assert main(["compile", str(tree.model), "--emit", "python"]) == 0
        return capsys.readouterr().out.encode()
    if writer.name == "export -o":
        assert main(["export", str(tree.model), "--controller", "target", "--to", "fll"]) == 0
        return capsys.readouterr().out.encode()
    return None


FAST = [w for w in WRITERS if not w.name.startswith(("tune", "run"))]


def _written(tree: Tree, writer: Writer, out: str, target: Path,
             capsys: pytest.CaptureFixture[str], *extra: str) -> None:
    """Run the writer onto `out`; only `target` (and what the writer adds) may change."""
    expected = _expected(writer, tree, capsys)
    before = snapshot(tree.root)
    assert main([*writer.args(tree, out), *extra]) == 0
    capsys.readouterr()
    data = target.read_bytes()
    if writer.name == "import -o":
        assert main(["import", str(tree.fll), "-o", "-"]) == 0
        expected = capsys.readouterr().out.encode()
    if expected is not None:
        assert data == expected
    elif writer.ext == ".svg":
        assert b"<svg" in data
    else:
        assert data.startswith(PNG_MAGIC)
    after = snapshot(tree.root)
    changed = {k for k in before.keys() | after.keys() if before.get(k) != after.get(k)}
    assert changed == {str(target)}


@pytest.mark.parametrize("writer", FAST, ids=str)
def test_symlink_is_written_through_and_kept(tree: Tree, writer: Writer,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    target = tree.root / "real" / f"t{writer.ext}"
    target.write_text("old\n")
    link = tree.root / f"link{writer.ext}"
    link.symlink_to(target)
    _written(tree, writer, str(link), target, capsys, "--force")
    assert link.is_symlink() and link.resolve() == target


@pytest.mark.parametrize("writer", FAST, ids=str)
def test_dangling_symlink_creates_its_target_without_force(
        tree: Tree, writer: Writer, capsys: pytest.CaptureFixture[str]) -> None:
    target = tree.root / "real" / f"new{writer.ext}"
    link = tree.root / f"dangling{writer.ext}"
    link.symlink_to(target)
    _written(tree, writer, str(link), target, capsys)
    assert link.is_symlink() and link.resolve() == target


@pytest.mark.parametrize("writer", FAST, ids=str)
def test_existing_file_replaced_with_force(tree: Tree, writer: Writer,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    existing = tree.root / f"old{writer.ext}"
    existing.write_text("old\n")
    _written(tree, writer, str(existing), existing, capsys, "--force")


def test_run_plot_through_a_symlink(tree: Tree, capsys: pytest.CaptureFixture[str]) -> None:
    target = tree.root / "real" / "t.png"
    link = tree.root / "link.png"
    link.symlink_to(target)
    writer = next(w for w in WRITERS if w.name == "run --plot")
    _written(tree, writer, str(link), target, capsys)
    assert link.is_symlink()


# ---- write failures after the checks, and all-or-nothing --------------------------------


def test_a_failing_write_is_one_line(tree: Tree, monkeypatch: pytest.MonkeyPatch,
                                     capsys: pytest.CaptureFixture[str]) -> None:
    """The checks are fooled (os.access says yes); the real write into `ro` then fails."""
    _needs_read_only("a read-only folder", tree)
    monkeypatch.setattr(os, "access", lambda *_a, **_k: True)
    out = tree.root / "ro" / "x.fll"
    before = snapshot(tree.root)
    assert main(["export", str(tree.model), "--controller", "target", "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"fuzzydsl: error: cannot write '{out}': ")
    assert snapshot(tree.root) == before


def test_several_files_all_or_nothing_when_staging_fails(tree: Tree) -> None:
    _needs_read_only("a read-only folder", tree)
    before = snapshot(tree.root)
    with pytest.raises(WriteError, match="cannot write"):
        write_files_atomic([(tree.root / "plain", b"new"), (tree.root / "a" / "b" / "c", b"x"),
                            (tree.root / "ro" / "z", b"z")])
    assert snapshot(tree.root) == before  # no file replaced, no folder or temporary left


def test_several_files_all_or_nothing_when_a_rename_fails(
        tree: Tree, monkeypatch: pytest.MonkeyPatch) -> None:
    before = snapshot(tree.root)
    real_replace = os.replace
    calls = {"n": 0}

    def flaky(src: str, dst: str) -> None:
        calls["n"] += 1
        if calls["n"] == 2:
            raise OSError(28, "No space left on device")
        real_replace(src, dst)

    monkeypatch.setattr(os, "replace", flaky)
    with pytest.raises(WriteError, match="No space left on device"):
        write_files_atomic([(tree.root / "plain", b"new"), (tree.root / "dir" / "n", b"x")])
    monkeypatch.setattr(os, "replace", real_replace)
    after = snapshot(tree.root)
    # The first file got its old content back (a new inode: compare bytes, not mtimes).
    assert after[str(tree.root / "plain")][1] == before[str(tree.root / "plain")][1]
    assert set(after) == set(before)


# ---- tune: before the GA, and its multi-file write-back ---------------------------------


def _tune_small(tree: Tree, *extra: str) -> int:
    return main(["tune", str(tree.root / "m" / "target_flc.fz"), "--scenarios",
                 str(tree.scenarios), "--generations", "1", "--population", "4", "--seed", "1",
                 "--slots", "VR[S,*", "--backend", "numpy", *extra])


def test_tune_without_outputs_refuses_before_the_ga(tree: Tree,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    before = snapshot(tree.root)
    assert _tune_small(tree) == 2
    assert capsys.readouterr().err.strip() == (
        "fuzzydsl: error: tune would write nothing: give -o FILE.fz or --in-place for the "
        "tuned model (or --report, --checkpoint, --plot)")
    assert snapshot(tree.root) == before


def test_second_tune_refuses_before_the_ga_and_writes_nothing(
        tree: Tree, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    """The issue's case: o2/target_flc.fz exists, so o2/rules/velocity.fz is not written."""
    (tree.root / "o2").mkdir()
    (tree.root / "o2" / "target_flc.fz").write_text("old\n")
    before = snapshot(tree.root)
    assert _tune_small(tree, "-o", str(tree.root / "o2" / "target_flc.fz")) == 2
    assert "exists; pass --force" in capsys.readouterr().err
    assert snapshot(tree.root) == before


def test_tune_copy_of_an_import_onto_itself_is_refused(
        tree: Tree, capsys: pytest.CaptureFixture[str]) -> None:
    # -o beside the original root puts the tuned rules/velocity.fz onto the original.
    _refused(tree, ["tune", str(tree.root / "m" / "target_flc.fz"), "--scenarios",
                    str(tree.scenarios), "-o", str(tree.root / "m" / "t.fz")],
             "-o (tuned copy of an import) '", capsys)


def test_tune_copy_through_a_symlinked_folder_onto_an_import_is_refused(
        tree: Tree, capsys: pytest.CaptureFixture[str]) -> None:
    """out/rules is a link to the model's own rules: the tuned copy would land on them."""
    (tree.root / "out").mkdir()
    (tree.root / "out" / "rules").symlink_to(tree.root / "m" / "rules")
    _refused(tree, ["tune", str(tree.root / "m" / "target_flc.fz"), "--scenarios",
                    str(tree.scenarios), "-o", str(tree.root / "out" / "t.fz"), "--force"],
             "would overwrite the imported file '", capsys)


def test_tune_writes_through_a_symlink(tree: Tree, monkeypatch: pytest.MonkeyPatch,
                                       capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.undo()  # this one runs the GA
    (tree.root / "real" / "t.fz").write_text("old\n")
    (tree.root / "t.fz").symlink_to(tree.root / "real" / "t.fz")
    assert _tune_small(tree, "-o", str(tree.root / "t.fz"), "--force") == 0
    assert (tree.root / "t.fz").is_symlink()
    assert (tree.root / "real" / "t.fz").read_text() == (tree.root / "m" /
                                                         "target_flc.fz").read_text()
    # The imports go beside the link's target, where loading the link looks for them.
    assert (tree.root / "real" / "rules" / "velocity.fz").exists()
    assert not (tree.root / "rules").exists()


def test_tune_resume_file_is_never_overwritten(tree: Tree,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    ck = tree.root / "ck.json"
    ck.write_text("{}")
    _refused(tree, ["tune", str(tree.model), "--scenarios", str(tree.scenarios), "--resume",
                    str(ck), "--checkpoint", str(ck), "--force"],
             "would overwrite the --resume checkpoint '", capsys)


# ---- fmt --in-place, git-diff, sim.layouts -------------------------------------------------


FMT = ROOT / "tests" / "fixtures" / "fmt"


def test_fmt_in_place_writes_through_a_symlink(tree: Tree) -> None:
    target = tree.root / "real" / "u.fz"
    shutil.copy(FMT / "comments.in.fz", target)
    link = tree.root / "link.fz"
    link.symlink_to(target)
    assert main(["fmt", "--in-place", str(link)]) == 0
    assert link.is_symlink() and link.resolve() == target
    assert target.read_text() == (FMT / "comments.out.fz").read_text()


def test_fmt_in_place_read_only_folder(tree: Tree, capsys: pytest.CaptureFixture[str]) -> None:
    folder = tree.root / "ro2"
    folder.mkdir()
    shutil.copy(FMT / "comments.in.fz", folder / "u.fz")
    undo = _make_read_only(folder)
    if undo is None:
        pytest.skip("no way to make a read-only folder here")
    try:
        _refused(tree, ["fmt", "--in-place", str(folder / "u.fz")], "' is not writable",
                 capsys)
    finally:
        undo()


def test_fmt_in_place_leaves_canonical_files_alone(tree: Tree) -> None:
    """A file that would not change is not an output: its read-only folder is no problem."""
    folder = tree.root / "ro3"
    folder.mkdir()
    shutil.copy(FMT / "comments.out.fz", folder / "u.fz")
    undo = _make_read_only(folder)
    if undo is None:
        pytest.skip("no way to make a read-only folder here")
    try:
        before = snapshot(tree.root)
        assert main(["fmt", "--in-place", str(folder / "u.fz")]) == 0
        assert snapshot(tree.root) == before
    finally:
        undo()


@pytest.mark.parametrize("bad", ["missing.fz", "dir"])
def test_git_diff_with_a_missing_or_folder_file(tree: Tree, bad: str,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    path = str(tree.root / bad)
    assert main(["git-diff", "m.fz", str(tree.model), "0" * 7, "100644", path, "0" * 7,
                 "100644"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"fuzzydsl: error: cannot read '{path}': ")


@pytest.mark.parametrize(("args", "message"), [
    (["--count", "0", "--seed", "1"], "--count must be from 1 to 100000 (got 0)"),
    (["--count", "2", "--seed", "-1"], "--seed must be 0 or more (got -1)"),
])
def test_layouts_bad_options(tree: Tree, args: list[str], message: str) -> None:
    run = subprocess.run([sys.executable, "-m", "fuzzydsl.sim.layouts",
                          str(tree.root / "l.yaml"), *args], capture_output=True, text=True,
                         env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert run.returncode == 2
    assert run.stderr == f"python -m fuzzydsl.sim.layouts: error: {message}\n"
    assert not (tree.root / "l.yaml").exists()


def test_layouts_output_rules(tree: Tree, capsys: pytest.CaptureFixture[str]) -> None:
    from fuzzydsl.sim.layouts import main as layouts

    before = snapshot(tree.root)
    assert layouts([str(tree.root / "dir"), "--count", "1", "--seed", "1"]) == 2
    assert layouts([str(tree.root / "plain"), "--count", "1", "--seed", "1"]) == 2
    assert capsys.readouterr().err.splitlines() == [
        f"python -m fuzzydsl.sim.layouts: error: OUT '{tree.root / 'dir'}' is a folder, "
        "not a file",
        f"python -m fuzzydsl.sim.layouts: error: '{tree.root / 'plain'}' exists; pass --force "
        "to overwrite it"]
    assert snapshot(tree.root) == before
    assert layouts([str(tree.root / "plain"), "--count", "1", "--seed", "1", "--force"]) == 0
    assert (tree.root / "plain").read_text().startswith("# Generated by fuzzydsl.sim.layouts")


def test_two_outputs_on_one_file(tree: Tree, capsys: pytest.CaptureFixture[str]) -> None:
    out = tree.root / "r.json"
    _refused(tree, ["tune", str(tree.model), "--scenarios", str(tree.scenarios), "--report",
                    str(out), "--checkpoint", str(out)],
             f"--report '{out}' and --checkpoint '{out}' are the same file", capsys)


def test_a_pipe_is_not_written(tree: Tree, capsys: pytest.CaptureFixture[str]) -> None:
    """A device or pipe would be replaced by a regular file (or block): refused."""
    pipe = tree.root / "pipe.fll"
    os.mkfifo(pipe)
    _refused(tree, ["export", str(tree.model), "--controller", "target", "-o", str(pipe),
                    "--force"], f"-o '{pipe}' is not a regular file", capsys)
