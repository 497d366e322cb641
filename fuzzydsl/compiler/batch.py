"""Checks on the named input arrays a controller or system is called with."""

from __future__ import annotations

from collections.abc import Collection, Sequence


def check_input_names(names: Sequence[str], given: Collection[str], what: str) -> None:
    """Nothing, or a ValueError naming the inputs of `what` that are missing or unknown."""
    missing = [n for n in names if n not in given]
    extra = [n for n in given if n not in names]
    if missing or extra:
        raise ValueError(f"{what} takes inputs {', '.join(names)}"
                         + (f"; missing {', '.join(missing)}" if missing else "")
                         + (f"; unknown {', '.join(extra)}" if extra else ""))
