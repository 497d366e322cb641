"""The intermediate representation: validated pydantic models, one per language construct.

Every node keeps the span it came from. Spans (and the raw text of numbers) are left
out of `model_dump()` and so out of equality: two models are equal when they mean the
same, however they are laid out. That is what `fuzzydsl diff` and `fmt` rely on.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, SerializerFunctionWrapHandler, model_serializer

from .diagnostics import Span
from .expect_ir import Expectation
from .operators import MAMDANI_METHODS, SUGENO_METHODS


class Node(BaseModel):
    """Base of every IR node: frozen, spans excluded from dumps and equality."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    span: Span | None = Field(default=None, exclude=True, repr=False)

    def __eq__(self, other: object) -> bool:
        if type(self) is not type(other):
            return NotImplemented
        assert isinstance(other, Node)
        return self.model_dump() == other.model_dump()

    def __hash__(self) -> int:
        return hash(self.model_dump_json())

    def semantic(self) -> dict[str, Any]:
        """The node's meaning as plain data: spans and source formatting left out."""
        return self.model_dump()


class Bounds(Node):
    lo: float
    hi: float


class Num(Node):
    """A number written in the model; `tunable` makes it a GA slot."""

    value: float
    text: str = Field(default="", exclude=True, repr=False)
    tunable: Bounds | None = None


# ---- variables ------------------------------------------------------------------------

Unit = str | None
# Points of a Mamdani output's grid when the model gives no `resolution N`: fuzzylite's
# default for its integral defuzzifiers, and what its FIS and FCL importers use.
DEFAULT_RESOLUTION = 100


class Term(Node):
    name: str
    shape: str
    params: list[Num]
    # Terms laid by a partition shorthand share its span; kept for fmt and diff.
    partition: str | None = Field(default=None)


class Variable(Node):
    name: str
    role: Literal["input", "output"]
    lo: Num
    hi: Num
    unit: Unit = None
    terms: list[Term] = Field(default_factory=list)
    resolution: int | None = None
    # Terms declared but dropped by lowering for their (reported) errors: rules and
    # headers naming one are not reported again.
    broken_terms: frozenset[str] = Field(default_factory=frozenset, exclude=True, repr=False)

    def term_names(self) -> list[str]:
        return [t.name for t in self.terms]

    @property
    def grid_points(self) -> int:
        """Points of a Mamdani output's discretised universe: `resolution`, else the
        default (fuzzylite's, so exported models evaluate alike)."""
        return self.resolution if self.resolution is not None else DEFAULT_RESOLUTION


class Const(Node):
    name: str
    value: Num


class ConstSet(Node):
    name: str
    unit: Unit = None
    consts: list[Const]

    def get(self, name: str) -> Const | None:
        return next((c for c in self.consts if c.name == name), None)


# ---- rule tables ------------------------------------------------------------------------


class Cell(Node):
    """One grid cell: `key` holds a term label for each table axis, in signature order."""

    key: tuple[str, ...]
    label: str | None = None  # a constant (Sugeno) or an output term (Mamdani)
    value: Num | None = None  # a literal number
    tunable: bool = False  # marked with `~`, or the whole table is tunable

    @property
    def empty(self) -> bool:
        return self.label is None and self.value is None


class Table(Node):
    name: str
    axes: list[str]
    # How the grid is drawn: row axis, column axis, optional sub-column axis.
    layout: tuple[str, ...]
    labels: dict[str, list[str]]  # header labels per axis, in printed order
    # Where each header label is printed (same order as `labels`), for messages.
    label_spans: dict[str, list[Span]] = Field(default_factory=dict, exclude=True, repr=False)
    value_set: str | None = None
    bounds: Bounds | None = None
    all_tunable: bool = False
    cells: list[Cell]


# ---- rules and controllers --------------------------------------------------------------


class Condition(Node):
    """An antecedent tree: `is` leaves joined by and/or/not."""

    op: Literal["is", "and", "or", "not"]
    port: str | None = None
    term: str | None = None
    args: list[Condition] = Field(default_factory=list)

    def text(self, name: Callable[[str], str] = str, within: int = 0) -> str:
        """The condition as .fz source, each port and term name written by `name`.

        Parentheses only where needed (or < and < not): `within` is the precedence of
        the operator around this one. Nested and-in-and or or-in-or are written flat,
        which is how lowering reads them back.
        """
        if self.op == "is":
            return f"{name(self.port or '')} is {name(self.term or '')}"
        if self.op == "not":
            inner = self.args[0]
            if inner.op == "is":
                return f"{name(inner.port or '')} is not {name(inner.term or '')}"
            return f"not ({inner.text(name)})"
        prec = 1 if self.op == "or" else 2
        text = f" {self.op} ".join(a.text(name, prec) for a in self.args)
        return f"({text})" if prec < within else text


class Consequent(Node):
    output: str
    term: str | None = None  # Mamdani: output term
    label: str | None = None  # Sugeno: a constant's name
    value: Num | None = None  # Sugeno: a number
    # First-order Sugeno: coefficient per input port, and `value` holds the constant term.
    linear: dict[str, Num] | None = None


class Rule(Node):
    condition: Condition
    consequents: list[Consequent]
    weight: Num | None = None


class RuleBlock(Node):
    value_set: str | None = None
    rules: list[Rule]


class TableUse(Node):
    output: str
    table: str
    bindings: list[str]  # controller input ports bound to the table's axes, in order
    copy_: bool = Field(default=False, alias="copy")

    model_config = ConfigDict(frozen=True, extra="forbid", populate_by_name=True)


class Port(Node):
    name: str
    var: str


# What a controller does with a NaN input (docs/language.md, "NaN inputs").
NAN_POLICIES = ("error", "default", "ignore")

SUGENO_DEFUZZIFIERS = tuple(d.spelling for d in SUGENO_METHODS)
MAMDANI_DEFUZZIFIERS = tuple(d.spelling for d in MAMDANI_METHODS)


class Controller(Node):
    name: str
    inputs: list[Port]
    outputs: list[Port]
    kind: Literal["sugeno", "mamdani"] = "sugeno"
    and_op: str = "product"
    or_op: str = "max"
    implication: str = "min"
    aggregation: str = "max"
    # None: the kind's usual method (weighted_average for Sugeno, centroid for Mamdani).
    defuzzify: str | None = None
    defaults: dict[str, Num] = Field(default_factory=dict)
    tables: list[TableUse] = Field(default_factory=list)
    rule_blocks: list[RuleBlock] = Field(default_factory=list)
    # None: `error`, the default; left out of dumps then, so they read as before the clause.
    nan_policy: Literal["default", "ignore"] | None = None

    @model_serializer(mode="wrap")
    def _dump(self, handler: SerializerFunctionWrapHandler) -> dict[str, Any]:
        data: dict[str, Any] = handler(self)
        if self.nan_policy is None:
            data.pop("nan_policy", None)
        return data

    @property
    def nan(self) -> str:
        """The declared NaN policy: error, default or ignore."""
        return self.nan_policy or "error"

    @property
    def defuzzifier(self) -> str:
        if self.defuzzify is not None:
            return self.defuzzify
        return "centroid" if self.kind == "mamdani" else "weighted_average"

    def input_port(self, name: str) -> Port | None:
        return next((p for p in self.inputs if p.name == name), None)

    def output_port(self, name: str) -> Port | None:
        return next((p for p in self.outputs if p.name == name), None)


# ---- controller graphs ------------------------------------------------------------------


class Expr(Node):
    """An arithmetic expression of a system (parsed by us; evaluated by compiled NumPy)."""

    op: Literal["num", "ref", "attr", "index", "call", "sum", "neg", "+", "-", "*", "/", "^"]
    num: Num | None = None
    name: str | None = None  # ref: a signal; attr: the output; call: the function; sum: var
    args: list[Expr] = Field(default_factory=list)
    lo: int | None = None  # sum over var in lo..hi
    hi: int | None = None


class SysPort(Node):
    name: str
    var: str
    count: tuple[int, int] | None = None  # d_o[1..8]: indices 1..8


class Instance(Node):
    """`name = template(args)`, or `name[i] = template(args with i) for i in lo..hi`."""

    name: str
    controller: str
    args: list[Expr]
    index_var: str | None = None
    lo: int | None = None
    hi: int | None = None


class SysConst(Node):
    name: str
    value: Num


class Assign(Node):
    name: str
    expr: Expr


class System(Node):
    name: str
    inputs: list[SysPort]
    outputs: list[SysPort]
    instances: list[Instance] = Field(default_factory=list)
    consts: list[SysConst] = Field(default_factory=list)
    assigns: list[Assign] = Field(default_factory=list)


# ---- tuning constraints (docs/language.md, "Tuning constraints") --------------------------


class TieTable(Node):
    """One side of a cell-by-cell tie: a table with a name for each axis, in signature order.

    Sides are matched by these names; an axis in `reversed` is read back to front (the
    paper's VL(d, phi) = VR(d, -phi)). `axis_spans` point at each name, for messages.
    """

    table: str
    axes: list[str]
    reversed: list[bool]
    axis_spans: list[Span] = Field(default_factory=list, exclude=True, repr=False)


class TieSlot(Node):
    """One side of a tie of single slots, by slot name (`speed.S`, `VR[VS,NL]`)."""

    name: str


class Tie(Node):
    """`tie A = B = ...`: every side holds the same values; one gene drives them all."""

    kind: Literal["tie"] = "tie"
    sides: list[TieTable | TieSlot]


MONOTONE_DIRECTIONS = ("nondecreasing", "nonincreasing")


class MonotoneAxis(Node):
    axis: str
    direction: Literal["nondecreasing", "nonincreasing"]


class Monotone(Node):
    """`monotone T along AXIS DIRECTION, ...`: every line of cells along each axis is
    monotone (equal neighbours allowed)."""

    kind: Literal["monotone"] = "monotone"
    table: str
    axes: list[MonotoneAxis]


class Ordered(Node):
    """`ordered VAR`: the variable's Gaussian terms keep their declared order, positive
    widths, and a cover of the universe (no point where every membership falls below the
    coverage check's level)."""

    kind: Literal["ordered"] = "ordered"
    variable: str


Constraint = Tie | Monotone | Ordered


# ---- the whole model ---------------------------------------------------------------------


class Model(Node):
    """Everything a root file and its imports declare."""

    root: str = Field(exclude=True)
    files: list[str] = Field(default_factory=list, exclude=True)
    variables: dict[str, Variable] = Field(default_factory=dict)
    const_sets: dict[str, ConstSet] = Field(default_factory=dict)
    tables: dict[str, Table] = Field(default_factory=dict)
    controllers: dict[str, Controller] = Field(default_factory=dict)
    systems: dict[str, System] = Field(default_factory=dict)
    # Which declaration is the model's main one (the last system, else the last controller).
    main: str | None = None
    # Tables declared but dropped by lowering for their (reported) errors: a use of one
    # is not reported again as an undefined table.
    broken_tables: frozenset[str] = Field(default_factory=frozenset, exclude=True, repr=False)
    # What the model says it does (`expect`, every file's): checked by `fuzzydsl test`, and
    # no part of its meaning (left out of dumps, equality and diff).
    expectations: list[Expectation] = Field(default_factory=list, exclude=True, repr=False)
    # Tuning constraints, in file order; left out of dumps when there are none, so models
    # without them dump as before the statements existed.
    constraints: list[Constraint] = Field(default_factory=list)

    @model_serializer(mode="wrap")
    def _dump(self, handler: SerializerFunctionWrapHandler) -> dict[str, Any]:
        data: dict[str, Any] = handler(self)
        if not self.constraints:
            data.pop("constraints", None)
        return data
