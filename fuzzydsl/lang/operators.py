"""Operator codes: the t-norms, s-norms, implications, aggregations and defuzzifiers.

Each family is one `IntEnum`; a member's value is the code a `ControllerPlan` stores and its
lower-case name is the `.fz` spelling. Every stage (lowering, checks, compiler, backends,
exporters) takes codes and names from here, so no table of numbers is kept in step by hand.
The forms of each operator live beside the code that evaluates it, keyed by these members.
"""

from __future__ import annotations

from enum import IntEnum
from typing import Self


class _Spelled(IntEnum):
    """An operator code whose `.fz` spelling is its lower-case name."""

    @property
    def spelling(self) -> str:
        return self.name.lower()

    @classmethod
    def parse(cls, spelling: str) -> Self:
        """The member spelled `spelling` in `.fz` text (KeyError when none is)."""
        return cls[spelling.upper()]

    @classmethod
    def spellings(cls) -> tuple[str, ...]:
        """Every member's spelling, in code order."""
        return tuple(m.spelling for m in cls)


# The t-norms and s-norms after the first few are fuzzylite's (its norm.py), spelled as
# fuzzylite names them; `sum` is bounded as `or` and unbounded as `aggregation` (as before).


class TNorm(_Spelled):
    """`and`: how a clause's literals combine."""

    PRODUCT = 0
    MIN = 1
    BOUNDED_DIFFERENCE = 2
    DRASTIC_PRODUCT = 3
    EINSTEIN_PRODUCT = 4
    HAMACHER_PRODUCT = 5
    NILPOTENT_MINIMUM = 6


class SNorm(_Spelled):
    """`or`: how a rule's clauses combine."""

    MAX = 0
    PROBOR = 1
    SUM = 2  # bounded: min(1, a + b)
    DRASTIC_SUM = 3
    EINSTEIN_SUM = 4
    HAMACHER_SUM = 5
    NILPOTENT_MAXIMUM = 6
    NORMALIZED_SUM = 7
    UNBOUNDED_SUM = 8


class Implication(_Spelled):
    """Mamdani: how a rule's degree shapes its output term (a t-norm)."""

    MIN = 0
    PRODUCT = 1
    BOUNDED_DIFFERENCE = 2
    DRASTIC_PRODUCT = 3
    EINSTEIN_PRODUCT = 4
    HAMACHER_PRODUCT = 5
    NILPOTENT_MINIMUM = 6


class Aggregation(_Spelled):
    """Mamdani: how the activated sets of one output combine (an s-norm)."""

    MAX = 0
    SUM = 1  # unbounded: a + b
    PROBOR = 2
    BOUNDED_SUM = 3
    DRASTIC_SUM = 4
    EINSTEIN_SUM = 5
    HAMACHER_SUM = 6
    NILPOTENT_MAXIMUM = 7
    NORMALIZED_SUM = 8


class Defuzzifier(_Spelled):
    """How an output's value is read: Sugeno sums, or Mamdani integral defuzzifiers."""

    WEIGHTED_AVERAGE = 0
    WEIGHTED_SUM = 1
    CENTROID = 2
    BISECTOR = 3
    MOM = 4
    SOM = 5
    LOM = 6


SUGENO_METHODS = (Defuzzifier.WEIGHTED_AVERAGE, Defuzzifier.WEIGHTED_SUM)
MAMDANI_METHODS = (Defuzzifier.CENTROID, Defuzzifier.BISECTOR, Defuzzifier.MOM,
                   Defuzzifier.SOM, Defuzzifier.LOM)
