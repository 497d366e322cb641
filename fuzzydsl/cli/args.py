"""Option value types for argparse: each checks its value at parse time and says what it expects.

argparse turns an `ArgumentTypeError` into `fuzzydsl CMD: error: argument --X: MESSAGE` and
exit status 2, so a bad value never reaches the simulator or the GA.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable


def _number(text: str) -> float | None:
    try:
        return float(text)
    except ValueError:
        return None


def seconds(text: str) -> float:
    """A duration: a finite number of seconds greater than 0 (`--dt`, `--t-max`)."""
    value = _number(text)
    if value is None or not math.isfinite(value) or value <= 0:
        raise argparse.ArgumentTypeError(
            f"expected a finite number of seconds greater than 0, got '{text}'")
    return value


def count(minimum: int, maximum: int | None = None) -> Callable[[str], int]:
    """A whole number of at least `minimum` (`--population`, `--generations`, ...), and at
    most `maximum` where a larger one would only exhaust memory."""

    def parse(text: str) -> int:
        try:
            value = int(text, 10)
        except ValueError:
            value = None
        if maximum is not None and (value is None or not minimum <= value <= maximum):
            raise argparse.ArgumentTypeError(
                f"expected a whole number from {minimum} to {maximum:,}, got '{text}'")
        if value is None or value < minimum:
            raise argparse.ArgumentTypeError(
                f"expected a whole number of at least {minimum}, got '{text}'")
        return value

    parse.__name__ = f"count>={minimum}"  # argparse names the type in some messages
    return parse


def fraction(*, zero: bool = True) -> Callable[[str], float]:
    """A number in [0, 1], or (0, 1] when `zero` is false (rates and scales of the GA)."""
    interval = "[0, 1]" if zero else "(0, 1]"

    def parse(text: str) -> float:
        value = _number(text)
        if value is None or not (0.0 <= value <= 1.0) or (value == 0.0 and not zero):
            raise argparse.ArgumentTypeError(
                f"expected a number in {interval}, got '{text}'")
        return value

    parse.__name__ = f"fraction{interval}"
    return parse
