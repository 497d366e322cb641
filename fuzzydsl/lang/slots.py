"""Tunable slots: every number the DSL marks `tunable`, with a stable name and its span.

Names (used by `tune --slots PATTERN` and in reports):
- constant:            `<set>.<const>`                 e.g. `speed.S`
- membership param:    `<var>.<term>.<param>`          e.g. `phi.NL.sigma`
- table cell:          `<table>[<label>,...]`          e.g. `VR[VS,NL]` (axes in signature order)
- cell of a copy:      `<controller>.<table>[...]`     a copied table has its own slots
- rule consequent:     `<controller>.rule<k>.<output>` k counts the controller's rules from 1
- rule weight:         `<controller>.rule<k>.weight`
- default value:       `<controller>.default.<output>`
- system constant:     `<system>.<const>`
"""

from __future__ import annotations

import fnmatch
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from .diagnostics import Span
from .ir import Cell, Model, Num, Table, ValueConsequent
from .membership import SHAPES


@dataclass(frozen=True)
class TunableSlot:
    """One GA-tunable number of the model."""

    name: str
    kind: str
    value: float
    lo: float
    hi: float
    span: Span | None
    # True when splicing replaces a label (a cell `S`) with a number.
    replaces_label: bool = False


# Which IR node a slot is: (owner, id(node)). The owner is the controller of a copied
# table's cell (the same cell node is a slot per copy), else None.
SlotKey = tuple[str | None, int]


@dataclass(frozen=True)
class SlotTable:
    """All slots of a model, in a fixed order; by name with `index`, by IR node with `of`.

    Names are for people (patterns, reports); the compilers find a number's slot by its node
    (`of`), resolved once here, so no stage rebuilds a name to find a slot.
    """

    slots: tuple[TunableSlot, ...]
    # The IR node of each slot (a `Num`, or a table `Cell`) with its owner, in slot order.
    nodes: tuple[tuple[str | None, object], ...] = field(default=(), compare=False,
                                                         repr=False)
    _by_node: dict[SlotKey, int] = field(init=False, compare=False, repr=False)

    def __post_init__(self) -> None:
        # The nodes are held by `nodes`, so their ids stay valid as long as the table does.
        object.__setattr__(self, "_by_node", {(owner, id(node)): i for i, (owner, node)
                                              in enumerate(self.nodes)})

    def of(self, node: object, owner: str | None = None) -> int | None:
        """The slot index of an IR number or cell (None when it is no slot)."""
        return self._by_node.get((owner, id(node)))

    @property
    def names(self) -> list[str]:
        return [s.name for s in self.slots]

    def index(self, name: str) -> int:
        for i, s in enumerate(self.slots):
            if s.name == name:
                return i
        raise KeyError(name)

    def get(self, name: str) -> int | None:
        try:
            return self.index(name)
        except KeyError:
            return None

    @property
    def values(self) -> NDArray[np.float64]:
        return np.array([s.value for s in self.slots], dtype=np.float64)

    @property
    def lower(self) -> NDArray[np.float64]:
        return np.array([s.lo for s in self.slots], dtype=np.float64)

    @property
    def upper(self) -> NDArray[np.float64]:
        return np.array([s.hi for s in self.slots], dtype=np.float64)

    def select(self, patterns: list[str] | None) -> list[int]:
        """Indices of the slots whose names match any glob pattern (all when None).

        Only `*` and `?` are wildcards: brackets are literal, so `VR[VS,*]` selects the
        cells of row VS and `VR[VS,NL]` names one cell (fnmatch would read a class).
        """
        if not patterns:
            return list(range(len(self.slots)))
        literal = [p.replace("[", "[[]") for p in patterns]
        return [i for i, s in enumerate(self.slots)
                if any(fnmatch.fnmatchcase(s.name, p) for p in literal)]

    def __len__(self) -> int:
        return len(self.slots)


def cell_slot_name(table: Table, cell: Cell, owner: str | None = None) -> str:
    """The slot name of a table cell; `owner` is the controller of a copied table."""
    base = f"{table.name}[{','.join(cell.key)}]"
    return f"{owner}.{base}" if owner else base


def cell_value(model: Model, table: Table, cell: Cell) -> float | None:
    """The number a Sugeno cell stands for (a literal, or its constant's value)."""
    if cell.value is not None:
        return cell.value.value
    if cell.label is not None and table.value_set in model.const_sets:
        const = model.const_sets[table.value_set].get(cell.label)
        return const.value.value if const else None
    return None


def _num_slot(name: str, kind: str, num: Num) -> TunableSlot | None:
    if num.tunable is None:
        return None
    return TunableSlot(name, kind, num.value, num.tunable.lo, num.tunable.hi, num.span)


def table_owners(model: Model, table: Table) -> list[str | None]:
    """Who owns a set of slots of `table`: None for the shared set, a controller per copy."""
    owners: list[str | None] = []
    shared = False
    for ctrl in model.controllers.values():
        for use in ctrl.tables:
            if use.table != table.name:
                continue
            if use.copy_:
                if ctrl.name not in owners:
                    owners.append(ctrl.name)
            else:
                shared = True
    if shared or not owners:
        owners.insert(0, None)
    return owners


def collect_slots(model: Model) -> SlotTable:
    """Every tunable slot of the model, in declaration order."""
    out: list[TunableSlot] = []
    nodes: list[tuple[str | None, object]] = []

    def add(name: str, kind: str, num: Num) -> None:
        slot = _num_slot(name, kind, num)
        if slot is not None:
            out.append(slot)
            nodes.append((None, num))

    for cs in model.const_sets.values():
        for c in cs.consts:
            add(f"{cs.name}.{c.name}", "constant", c.value)
    for var in model.variables.values():
        for term in var.terms:
            names = (SHAPES[term.shape].param_names(len(term.params))
                     if term.shape in SHAPES else ())
            for pname, p in zip(names, term.params, strict=False):
                add(f"{var.name}.{term.name}.{pname}", "membership", p)
    for table in model.tables.values():
        if table.bounds is None:
            continue
        for owner in table_owners(model, table):
            for cell in table.cells:
                if cell.empty or not (cell.tunable or table.all_tunable):
                    continue
                value = cell_value(model, table, cell)
                if value is None:
                    continue
                out.append(TunableSlot(
                    cell_slot_name(table, cell, owner), "cell", value, table.bounds.lo,
                    table.bounds.hi, cell.span, replaces_label=cell.value is None))
                nodes.append((owner, cell))
    for ctrl in model.controllers.values():
        k = 0
        for block in ctrl.rule_blocks:
            for rule in block.rules:
                k += 1
                for cons in rule.consequents:
                    if isinstance(cons, ValueConsequent):
                        add(f"{ctrl.name}.rule{k}.{cons.output}", "consequent", cons.value)
                if rule.weight is not None:
                    add(f"{ctrl.name}.rule{k}.weight", "weight", rule.weight)
        # `default 5 tunable [0, 10]` is one number for every output: one slot, named after
        # the first output, that every output reads (docs/language.md, Tunable numbers).
        seen: set[int] = set()
        for out_name, num in ctrl.defaults.items():
            if id(num) in seen:
                continue
            seen.add(id(num))
            add(f"{ctrl.name}.default.{out_name}", "default", num)
    for system in model.systems.values():
        for sc in system.consts:
            add(f"{system.name}.{sc.name}", "system-constant", sc.value)
    return SlotTable(tuple(out), tuple(nodes))
