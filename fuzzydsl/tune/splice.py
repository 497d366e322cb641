"""Write tuned values back into the model's own text: every other byte stays as it was.

Each tunable slot remembers the span of its number (or of the table cell label it
replaces). Splicing rewrites exactly those spans. Where the new text is longer than the
old, spaces that follow it absorb the growth, so later grid columns keep their alignment
when there is room.

`-o OUT.fz` writes the whole model beside OUT: the root file as OUT, every imported file
at the same path relative to OUT as it had relative to the root, so imports resolve
unchanged. Files without a tuned slot are copied byte for byte; a copy that would land on
its own original is skipped when the file has no slot being tuned and refused otherwise
(use --in-place). `fuzzydsl.files.outputs` checks every target before the GA starts, and
`write_tuned` writes them all or none.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

from ..files.atomic import real_target, write_files_atomic
from ..files.outputs import shown_path
from ..lang.slots import SlotTable

RESOLUTION = 1e-4  # a written value resolves its slot's range to one part in 10 000


def decimals_for(lo: float, hi: float) -> int:
    """Decimals that resolve [lo, hi] to RESOLUTION of its width (2 for a 0-120 range)."""
    width = hi - lo
    if not math.isfinite(width) or width <= 0:
        return 6
    return max(0, min(12, math.ceil(-math.log10(width * RESOLUTION))))


def format_value(value: float, decimals: int = 6) -> str:
    """A tuned number as written: fixed decimals, trailing zeros dropped, no exponent."""
    if not math.isfinite(value):
        raise ValueError(f"cannot write a non-finite value {value!r}")
    text = f"{value:.{decimals}f}"
    if "." in text:
        text = text.rstrip("0").rstrip(".")
    return "0" if text in ("-0", "") else text


def written_value(value: float, lo: float, hi: float) -> float:
    """The value a slot reads back after `tuned_texts` writes it."""
    return float(format_value(value, decimals_for(lo, hi)))


def splice_text(text: str, edits: list[tuple[int, int, str]]) -> str:
    """Apply (start, end, replacement) edits; growth eats following spaces, keeping one."""
    out: list[str] = []
    pos = 0
    for start, end, new in sorted(edits):
        if start < pos:
            raise ValueError("overlapping edits")
        out.append(text[pos:start])
        old = text[start:end]
        if old.endswith("~") and not new.endswith("~"):
            new += "~"  # a cell's own tunable marker stays
        out.append(new)
        pos = end
        grow = len(new) - len(old)
        if grow > 0:
            spaces = 0
            while pos + spaces < len(text) and text[pos + spaces] == " ":
                spaces += 1
            # Keep one space as a separator, unless the line ends there.
            at_end = pos + spaces >= len(text) or text[pos + spaces] in "\r\n#"
            take = min(grow, spaces if at_end else max(0, spaces - 1))
            pos += take
    out.append(text[pos:])
    return "".join(out)


@dataclass(frozen=True)
class TunedFiles:
    """New texts by original file path (display form, as in spans)."""

    texts: dict[str, str]
    changed: set[str]


def tuned_texts(slots: SlotTable, values: list[float] | tuple[float, ...],
                indices: list[int], sources: dict[str, str]) -> TunedFiles:
    """Splice `values` (for slots `indices`) into the sources they came from."""
    edits: dict[str, list[tuple[int, int, str]]] = {}
    for i, v in zip(indices, values, strict=True):
        slot = slots.slots[i]
        if slot.span is None:
            continue
        text = format_value(float(v), decimals_for(slot.lo, slot.hi))
        if float(text) == slot.value:
            continue  # unchanged: keep the cell's label (or the number as it was written)
        edits.setdefault(slot.span.file, []).append((slot.span.start, slot.span.end, text))
    texts = {}
    for file, text in sources.items():
        texts[file] = splice_text(text, edits[file]) if file in edits else text
    return TunedFiles(texts, {f for f in edits if texts[f] != sources[f]})


def output_paths(root: str, files: list[str], out: str) -> dict[str, Path]:
    """Where `-o OUT` puts each model file (see the module docstring).

    The imports go beside OUT's real location (symlinks followed), where loading OUT will
    look for them.
    """
    root_real = real_target(root)
    out_real = real_target(out)
    targets: dict[str, Path] = {}
    for f in files:
        p = real_target(f)
        if p == root_real:
            targets[f] = Path(out)
        else:
            targets[f] = Path(shown_path(out_real.parent / p.relative_to(root_real.parent)))
    return targets


def same_file(a: str | Path, b: str | Path) -> bool:
    """Whether two paths name one file (after symlinks, or as hard links)."""
    if real_target(a) == real_target(b):
        return True
    try:
        return os.path.samefile(a, b)
    except OSError:
        return False


def write_tuned(tuned: TunedFiles, targets: dict[str, Path], only_changed: bool = False
                ) -> list[Path]:
    """Write the targets (already checked by `plan_outputs`) at once: all or nothing.

    `only_changed` (--in-place) leaves a file whose tuned values did not move untouched.
    """
    chosen = {f: t for f, t in targets.items() if not only_changed or f in tuned.changed}
    write_files_atomic([(t, tuned.texts[f].encode("utf-8")) for f, t in chosen.items()])
    return list(chosen.values())
