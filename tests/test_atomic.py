"""Atomic writes keep the target's permissions and never leave a partial file."""

from __future__ import annotations

import os
import stat
from pathlib import Path

from fuzzydsl.files.atomic import write_text_atomic


def test_keeps_mode_of_existing_file(tmp_path: Path) -> None:
    f = tmp_path / "m.fz"
    f.write_text("old")
    os.chmod(f, 0o644)
    write_text_atomic(f, "new")
    assert f.read_text() == "new"
    assert stat.S_IMODE(f.stat().st_mode) == 0o644


def test_new_file_follows_umask(tmp_path: Path) -> None:
    old = os.umask(0o022)
    try:
        write_text_atomic(tmp_path / "n.fz", "x")
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "n.fz").stat().st_mode) == 0o644
    assert [p.name for p in tmp_path.iterdir()] == ["n.fz"]  # no temporary left behind


def test_symlink_written_through_keeping_link_and_mode(tmp_path: Path) -> None:
    (tmp_path / "real").mkdir()
    target = tmp_path / "real" / "m.fz"
    target.write_text("old")
    os.chmod(target, 0o640)
    link = tmp_path / "link.fz"
    link.symlink_to(Path("real") / "m.fz")  # relative, as users make them
    write_text_atomic(link, "new")
    assert link.is_symlink() and os.readlink(link) == str(Path("real") / "m.fz")
    assert target.read_text() == "new"
    assert stat.S_IMODE(target.stat().st_mode) == 0o640
    assert sorted(p.name for p in (tmp_path / "real").iterdir()) == ["m.fz"]


def test_a_text_stream_lands_whole_or_not_at_all(tmp_path: Path) -> None:
    from fuzzydsl.files.atomic import open_text_atomic

    target = tmp_path / "deep" / "out.csv"
    with open_text_atomic(target) as fh:
        fh.write("a,b\n")
        assert not target.exists()  # nothing is visible before the block ends
        fh.write("1,2\n")
    assert target.read_text() == "a,b\n1,2\n"
    try:
        with open_text_atomic(target) as fh:
            fh.write("partial")
            raise KeyboardInterrupt
    except KeyboardInterrupt:
        pass
    assert target.read_text() == "a,b\n1,2\n"  # the old file stays, no temporary is left
    assert sorted(p.name for p in target.parent.iterdir()) == ["out.csv"]
