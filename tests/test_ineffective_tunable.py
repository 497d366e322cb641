"""A tunable constant that only tunable cells name cannot matter: warned at its `tunable`."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np

import fuzzydsl

# Z is named by cells of the tunable table only; S also by a fixed cell (`bounds` table,
# no `~`); F by a rule; M by a `~` cell only.
MODEL = """\
consts speed {
  Z = 0 tunable [0, 10]
  S = 20 tunable [0, 50]
  F = 60 tunable [40, 90]
  M = 40 tunable [20, 60]
}
input a [0, 1] {
  N = gauss(0, 0.3)
  P = gauss(1, 0.3)
}
output y [0, 100]
table every(a) : speed tunable [0, 120] {
  a \\ y | N  P
  y     | Z  S
}
table some(a) : speed bounds [0, 120] {
  a \\ y | N   P
  y     | M~  S
}
controller k(a) -> (y) {
  default 0
  y = table every
}
controller j(a) -> (y) {
  default 0
  y = table some
}
controller r(a) -> (y) {
  default 0
  rules : speed {
    if a is N then y = F
  }
}
"""


def _warned(path: Path) -> dict[str, tuple[int, int]]:
    """Constant name -> (line, column) of each ineffective-tunable warning."""
    out = {}
    for w in fuzzydsl.load(path).warnings:
        if w.code == "ineffective-tunable":
            assert w.span is not None
            name = w.message.split("'")[1]
            out[name] = (w.span.line, w.span.column)
    return out


def test_only_constants_no_rule_or_fixed_cell_reads_are_warned(tmp_path: Path) -> None:
    path = tmp_path / "m.fz"
    path.write_text(MODEL)
    lines = MODEL.splitlines()

    def at_bounds(const: str) -> tuple[int, int]:
        # The `[lo, hi]` written after the constant's `tunable`, found in the text.
        row = next(i for i, line in enumerate(lines) if line.lstrip().startswith(f"{const} ="))
        return row + 1, lines[row].index("tunable [") + len("tunable ") + 1

    assert _warned(path) == {"Z": at_bounds("Z"), "M": at_bounds("M")}


def test_the_warned_constants_indeed_change_nothing(tmp_path: Path) -> None:
    path = tmp_path / "m.fz"
    path.write_text(MODEL)
    compiled = fuzzydsl.compile(fuzzydsl.load(path))
    slots = compiled.slots
    a = np.linspace(0, 1, 11)
    base = {c: compiled.controller(c).evaluate(slots.values, a=a)["y"] for c in "kjr"}
    for name, matters in (("speed.Z", False), ("speed.M", False), ("speed.S", True),
                          ("speed.F", True)):
        moved = slots.values.copy()
        i = slots.index(name)
        moved[i] = slots.slots[i].lo + 0.5 * (slots.slots[i].hi - slots.slots[i].lo) + 1
        changed = any(not np.allclose(compiled.controller(c).evaluate(moved, a=a)["y"],
                                      base[c]) for c in "kjr")
        assert changed == matters, name


def test_compile_prints_the_warning_and_succeeds(tmp_path: Path) -> None:
    path = tmp_path / "m.fz"
    path.write_text(MODEL)
    done = subprocess.run([sys.executable, "-m", "fuzzydsl", "compile", str(path)],
                          capture_output=True, text=True, check=False)
    assert done.returncode == 0
    assert "m.fz:2:17: warning: tuning constant 'Z' of 'speed' cannot change" in done.stderr
    assert "(1 cell of table 'every')" in done.stderr
