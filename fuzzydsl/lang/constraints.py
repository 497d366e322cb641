"""Tuning constraints resolved to slots: which slots are tied, which are ordered.

`tie` and `monotone` statements (docs/language.md, "Tuning constraints") name tables and
slots; here they become plain relations between slot indices, checked against the model:
a tie joins cells of equal bounds and equal starting values, cell by cell between tables of
the same shape; a monotone table's starting values already satisfy it. The tune stage
(`fuzzydsl.tune.genome`) turns these relations into the genes the optimiser works in.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from itertools import pairwise, product
from math import inf, isfinite, log, sqrt

from . import ir
from .diagnostics import Diagnostic, DiagnosticSink, FuzzyDslError, Span, did_you_mean
from .slots import SlotTable, cell_slot_name, cell_value, table_owners
from .wording import plural

# How many offending cells a message lists before "and N more".
SHOWN = 3


@dataclass(frozen=True)
class Order:
    """`value[low] <= value[high]`, for slots; a fixed cell is a float instead."""

    low: int | float
    high: int | float
    span: Span | None  # the constraint that asks for it


@dataclass(frozen=True)
class SlotConstraints:
    """Every constraint of a model as relations between slot indices."""

    ties: tuple[tuple[int, ...], ...] = ()  # groups of slots that hold one value (each >= 2)
    order: tuple[Order, ...] = ()  # pairs of slots (or a slot and a fixed value) in order

    def __bool__(self) -> bool:
        return bool(self.ties or self.order)


def resolve_constraints(model: ir.Model, slots: SlotTable
                        ) -> tuple[SlotConstraints, list[Diagnostic]]:
    """The model's constraints as slot relations, and every problem found in them."""
    sink = DiagnosticSink()
    pairs: list[tuple[int, int]] = []
    order: list[Order] = []
    for constraint in model.constraints:
        if isinstance(constraint, ir.Tie):
            pairs += _tie(model, slots, constraint, sink)
        elif isinstance(constraint, ir.Monotone):
            order += _monotone(model, slots, constraint, sink)
        else:
            order += _ordered(model, slots, constraint, sink)
    groups = _groups(pairs)
    if not sink.errors:
        _check_acyclic(groups, order, slots, sink)
    return SlotConstraints(groups, tuple(order)), sink.items


def slot_constraints(model: ir.Model, slots: SlotTable) -> SlotConstraints:
    """`resolve_constraints` of a model that loaded (so without problems), else raises."""
    resolved, problems = resolve_constraints(model, slots)
    if problems:
        raise FuzzyDslError(problems)
    return resolved


def constraint_text(c: ir.Constraint) -> str:
    """A constraint as its statement reads in canonical .fz (as `fmt` prints it)."""
    if isinstance(c, ir.Tie):
        sides = [s.name if isinstance(s, ir.TieSlot) else _side_text(s) for s in c.sides]
        return "tie " + " = ".join(sides)
    if isinstance(c, ir.Monotone):
        return (f"monotone {c.table} along "
                + ", ".join(f"{a.axis} {a.direction}" for a in c.axes))
    return f"ordered {c.variable}"


def _side_text(side: ir.TieTable) -> str:
    axes = [("-" if r else "") + a for a, r in zip(side.axes, side.reversed, strict=True)]
    return f"{side.table}({', '.join(axes)})"


# ---- ties ----------------------------------------------------------------------------------


def _tie(model: ir.Model, slots: SlotTable, tie: ir.Tie, sink: DiagnosticSink
         ) -> list[tuple[int, int]]:
    if all(isinstance(s, ir.TieSlot) for s in tie.sides):
        return _tie_slots(slots, [s for s in tie.sides if isinstance(s, ir.TieSlot)], sink)
    sides = [s for s in tie.sides if isinstance(s, ir.TieTable)]
    tables = [_table(model, s.table, s.span, sink) for s in sides]
    if any(t is None for t in tables):
        return []
    first, first_table = sides[0], tables[0]
    assert first_table is not None
    pairs: list[tuple[int, int]] = []
    for side, table in zip(sides[1:], tables[1:], strict=True):
        assert table is not None
        if not (_arity_ok(first, first_table, sink) and _arity_ok(side, table, sink)
                and _shapes_match(first, first_table, side, table, sink)):
            continue
        pairs += _tie_tables(model, slots, first, first_table, side, table, sink)
    return pairs


def _tie_slots(slots: SlotTable, sides: list[ir.TieSlot], sink: DiagnosticSink
               ) -> list[tuple[int, int]]:
    found: list[tuple[int, ir.TieSlot]] = []
    for side in sides:
        i = slots.get(side.name)
        if i is None:
            sink.error("undefined", f"no tunable slot is named '{side.name}'", side.span,
                       did_you_mean(side.name, slots.names))
        else:
            found.append((i, side))
    if len(found) != len(sides):
        return []
    (a, _), rest = found[0], found[1:]
    pairs = []
    for b, side in rest:
        sa, sb = slots.slots[a], slots.slots[b]
        if (sa.lo, sa.hi) != (sb.lo, sb.hi):
            sink.error("tie", f"a tie across different bounds: '{sa.name}' is bounded "
                       f"[{sa.lo:g}, {sa.hi:g}], '{sb.name}' [{sb.lo:g}, {sb.hi:g}]",
                       side.span, "tied slots share one gene, so they need the same bounds")
        elif sa.value != sb.value:
            sink.error("tie", f"tied slots start apart: '{sa.name}' is {sa.value:g}, "
                       f"'{sb.name}' {sb.value:g}", side.span,
                       "give tied slots the same starting value")
        else:
            pairs.append((a, b))
    return pairs


def _table(model: ir.Model, name: str, span: Span | None, sink: DiagnosticSink
           ) -> ir.Table | None:
    table = model.tables.get(name)
    if table is None and name not in model.broken_tables:
        sink.error("undefined", f"undefined table '{name}'", span,
                   did_you_mean(name, model.tables))
    return table


def _arity_ok(side: ir.TieTable, table: ir.Table, sink: DiagnosticSink) -> bool:
    if len(side.axes) == len(table.axes):
        return True
    sink.error("tie", f"{side.table}(...) names {plural(len(side.axes), 'axis', 'axes')}; "
               f"table '{table.name}' has {len(table.axes)} ({', '.join(table.axes)})",
               side.span)
    return False


def _shapes_match(first: ir.TieTable, first_table: ir.Table, side: ir.TieTable,
                  table: ir.Table, sink: DiagnosticSink) -> bool:
    """Every axis of `side` has as many labels as the axis of `first` it is tied to."""
    size = {name: len(first_table.labels[axis])
            for name, axis in zip(first.axes, first_table.axes, strict=True)}
    for name, axis, where in zip(side.axes, table.axes, side.axis_spans, strict=True):
        n = len(table.labels[axis])
        if n != size[name]:
            other = first_table.axes[first.axes.index(name)]
            sink.error("tie", f"a tie between tables of different shapes: axis '{axis}' of "
                       f"'{table.name}' has {plural(n, 'label')}, axis '{other}' of "
                       f"'{first_table.name}' has {size[name]}", where,
                       "a tie maps cells one to one")
            return False
    return True


def _cells_by_position(table: ir.Table) -> dict[tuple[int, ...], ir.Cell]:
    """Each cell by the position of its labels along each axis, in signature order."""
    return {tuple(table.labels[a].index(k) for a, k in zip(table.axes, cell.key, strict=True)):
            cell for cell in table.cells}


def _image(first: ir.TieTable, side: ir.TieTable, sizes: list[int], at: tuple[int, ...]
           ) -> tuple[int, ...]:
    """Where the cell of `first` at position `at` lies in the table of `side`."""
    # A name's coordinate counts from the end of its axis where `first` reverses it.
    coord = {name: (sizes[k] - 1 - at[k]) if rev else at[k]
             for k, (name, rev) in enumerate(zip(first.axes, first.reversed, strict=True))}
    out = []
    for name, rev in zip(side.axes, side.reversed, strict=True):
        k = first.axes.index(name)
        out.append(sizes[k] - 1 - coord[name] if rev else coord[name])
    return tuple(out)


def _tie_tables(model: ir.Model, slots: SlotTable, first: ir.TieTable, first_table: ir.Table,
                side: ir.TieTable, table: ir.Table, sink: DiagnosticSink
                ) -> list[tuple[int, int]]:
    b1, b2 = first_table.bounds, table.bounds
    if b1 is not None and b2 is not None and (b1.lo, b1.hi) != (b2.lo, b2.hi):
        sink.error("tie", f"a tie across different bounds: '{first_table.name}' is bounded "
                   f"[{b1.lo:g}, {b1.hi:g}], '{table.name}' [{b2.lo:g}, {b2.hi:g}]",
                   side.span, "tied cells share one gene, so they need the same bounds")
        return []
    sizes = [len(first_table.labels[a]) for a in first_table.axes]
    theirs = _cells_by_position(table)
    pairs: list[tuple[int, int]] = []
    kinds: list[str] = []
    apart: list[str] = []
    for at, cell in sorted(_cells_by_position(first_table).items()):
        other = theirs.get(_image(first, side, sizes, at))
        if other is None:
            continue  # a shape problem, reported by the table's own checks
        a, b = slots.of(cell), slots.of(other)
        names = (cell_slot_name(first_table, cell), cell_slot_name(table, other))
        va, vb = cell_value(model, first_table, cell), cell_value(model, table, other)
        if cell.empty != other.empty or (a is None) != (b is None):
            what = {True: "empty", False: "a tunable slot"}
            ka = what[True] if cell.empty else what[False] if a is not None else "fixed"
            kb = what[True] if other.empty else what[False] if b is not None else "fixed"
            kinds.append(f"{names[0]} is {ka} but {names[1]} {kb}")
        elif not cell.empty and va != vb:
            apart.append(f"{names[0]} = {_shown(va)} but {names[1]} = {_shown(vb)}")
        elif a is not None and b is not None:
            pairs.append((a, b))
    if kinds:
        sink.error("tie", f"tied cells differ in kind: {_listed(kinds)}", side.span,
                   "a tie joins tunable cells with tunable cells, empty with empty, "
                   "fixed with equal fixed")
    if apart:
        sink.error("tie", f"tied cells start apart: {_listed(apart)}", side.span,
                   f"write '{table.name}' as the tie says, or tie other tables")
    return [] if kinds or apart else pairs


def _groups(pairs: list[tuple[int, int]]) -> tuple[tuple[int, ...], ...]:
    """The classes of slots joined by the pairs (union-find), each sorted, by first slot."""
    parent: dict[int, int] = {}

    def root(i: int) -> int:
        while parent.setdefault(i, i) != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for a, b in pairs:
        ra, rb = root(a), root(b)
        if ra != rb:
            parent[max(ra, rb)] = min(ra, rb)
    classes: dict[int, list[int]] = {}
    for i in parent:
        classes.setdefault(root(i), []).append(i)
    return tuple(sorted(tuple(sorted(c)) for c in classes.values() if len(c) > 1))


# ---- monotone tables ------------------------------------------------------------------------


def _monotone(model: ir.Model, slots: SlotTable, mono: ir.Monotone, sink: DiagnosticSink
              ) -> list[Order]:
    table = _table(model, mono.table, mono.span, sink)
    if table is None:
        return []
    if table.value_set is not None and table.value_set not in model.const_sets:
        sink.error("monotone", f"table '{table.name}' holds terms of '{table.value_set}', "
                   "not numbers: only a numeric table can be monotone", mono.span)
        return []
    out: list[Order] = []
    for axis in mono.axes:
        if axis.axis not in table.axes:
            sink.error("undefined", f"table '{table.name}' has no axis '{axis.axis}' "
                       f"(its axes: {', '.join(table.axes)})", axis.span,
                       did_you_mean(axis.axis, table.axes))
            continue
        broken: list[str] = []
        owners = table_owners(model, table)
        for owner in owners:
            for a, b in _neighbours(table, axis.axis):
                low, high = (a, b) if axis.direction == "nondecreasing" else (b, a)
                vl, vh = cell_value(model, table, low), cell_value(model, table, high)
                if vl is None or vh is None:
                    continue
                if vl > vh and owner == owners[0]:  # copies start alike: say it once
                    broken.append(f"{cell_slot_name(table, low)} = {_shown(vl)} > "
                                  f"{cell_slot_name(table, high)} = {_shown(vh)}")
                sl, sh = slots.of(low, owner), slots.of(high, owner)
                if sl is not None or sh is not None:
                    out.append(Order(vl if sl is None else sl, vh if sh is None else sh,
                                     axis.span))
        if broken:
            sink.error("monotone", f"table '{table.name}' is not {axis.direction} along "
                       f"'{axis.axis}' as written: {_listed(broken)}", axis.span,
                       "correct the cells, or drop the constraint")
    return out


def _neighbours(table: ir.Table, axis: str) -> Iterator[tuple[ir.Cell, ir.Cell]]:
    """Consecutive non-empty cells along `axis` (empty cells are stepped over)."""
    k = table.axes.index(axis)
    cells = _cells_by_position(table)
    others = [range(len(table.labels[a])) for a in table.axes if a != axis]
    for rest in product(*others):
        line = []
        for i in range(len(table.labels[axis])):
            at = (*rest[:k], i, *rest[k:])
            cell = cells.get(at)
            if cell is not None and not cell.empty:
                line.append(cell)
        yield from pairwise(line)


# ---- ordered partitions --------------------------------------------------------------------

# The coverage check's level (checks/coverage.THRESHOLD, equal by a test; not imported, as
# the checks import this module).
THRESHOLD = 1e-3
# How far from its centre, in widths, a term's membership stays at or above the coverage
# check's level: exp(-(x/sigma)^2) >= T and exp(-x^2 / (2 sd^2)) >= T.
GAUSSIAN_REACH = {"gauss": sqrt(-log(THRESHOLD)), "gauss_sd": sqrt(-2.0 * log(THRESHOLD))}
# A bell 1 / (1 + |x/a|^(2b)) and a sigmoid 1 / (1 + exp(-a x)) stay at or above the level
# within a * ODDS^(1/(2b)) of their centre, and from ln(ODDS) / a on its rising side.
ODDS = 1.0 / THRESHOLD - 1.0

# Partitions ordered by their centres, each term's reach checked against its bounds: which
# parameter is the centre of each shape.
CENTRED = {"gauss": 0, "gauss_sd": 0, "bell": 2, "sigmoid": 1}
# Partitions ordered by construction, point by point: each shape's left foot, left shoulder,
# right shoulder and right foot (membership 0, 1, 1, 0) as parameter positions; None where
# the shape has none (it stays at 1 to the end of the universe).
FEET: dict[str, tuple[int | None, int | None, int | None, int | None]] = {
    "tri": (0, 1, 1, 2), "trap": (0, 1, 2, 3), "zshape": (None, None, 0, 1),
    "sshape": (0, 1, None, None)}


def _ordered(model: ir.Model, slots: SlotTable, c: ir.Ordered, sink: DiagnosticSink
             ) -> list[Order]:
    var = model.variables.get(c.variable)
    if var is None:
        sink.error("undefined", f"undefined variable '{c.variable}'", c.span,
                   did_you_mean(c.variable, model.variables))
        return []
    if not var.terms:
        sink.error("ordered", f"'ordered {var.name}' has nothing to order: it has no terms",
                   c.span)
        return []
    other = next((t for t in var.terms if t.shape not in CENTRED and t.shape not in FEET),
                 None)
    if other is not None:
        sink.error("ordered", f"'ordered' has no meaning for term '{other.name}' "
                   f"({other.shape}): it orders partitions of {_and(CENTRED)} terms, or of "
                   f"{_and(FEET)} terms", c.span)
        return []
    mixed = next((t for t in var.terms if (t.shape in FEET) != (var.terms[0].shape in FEET)),
                 None)
    if mixed is not None:
        first = var.terms[0]
        sink.error("ordered", f"'ordered {var.name}' orders one family of shapes: term "
                   f"'{first.name}' is {first.shape} but term '{mixed.name}' {mixed.shape}",
                   c.span, f"order {_and(CENTRED)} terms together, or {_and(FEET)} terms "
                   "together")
        return []
    if var.terms[0].shape in FEET:
        return _ordered_feet(var, slots, c.span, sink)
    return _ordered_centres(var, slots, c.span, sink)


def _and(names: Iterable[str]) -> str:
    *rest, last = names
    return f"{', '.join(rest)} and {last}"


def _end(slots: SlotTable, num: ir.Num) -> int | float:
    """A relation's end for a number: its slot, or its value when it is fixed."""
    i = slots.of(num)
    return num.value if i is None else i


def _range(slots: SlotTable, num: ir.Num) -> tuple[float, float]:
    """The values a number can take: its slot's bounds, or its fixed value."""
    i = slots.of(num)
    return (num.value, num.value) if i is None else (slots.slots[i].lo, slots.slots[i].hi)


def _ordered_centres(var: ir.Variable, slots: SlotTable, span: Span | None,
                     sink: DiagnosticSink) -> list[Order]:
    """Gaussian, bell and sigmoid terms: centres in order, widths positive, slopes keeping
    their sign, and bounds that leave no gap in the universe (`_check_cover`)."""
    reaches: list[tuple[float, float]] = []
    for t in var.terms:
        reach = _reach(t, slots, var.name, span, sink)
        if reach is None:
            return []
        reaches.append(reach)
    centres = [t.params[CENTRED[t.shape]] for t in var.terms]
    out: list[Order] = []
    broken = []
    for (ta, a), (tb, b) in pairwise(zip(var.terms, centres, strict=True)):
        if a.value > b.value:
            broken.append(f"{ta.name} at {a.value:g} > {tb.name} at {b.value:g}")
        if slots.of(a) is not None or slots.of(b) is not None:
            out.append(Order(_end(slots, a), _end(slots, b), span))
    if broken:
        sink.error("ordered", f"the terms of '{var.name}' are out of order as written: "
                   f"{_listed(broken)}", span, "declare the terms left to right")
        return []
    _check_cover(var, [_range(slots, a) for a in centres], reaches, span, sink)
    return out


def _reach(t: ir.Term, slots: SlotTable, variable: str, span: Span | None,
           sink: DiagnosticSink) -> tuple[float, float] | None:
    """How far left and right of its centre term `t` stays at or above the level, for every
    value its bounds allow (None, with the error in `sink`, when a width may reach 0 or a
    slope change sign)."""
    def positive(k: int, what: str) -> float | None:
        lo, _ = _range(slots, t.params[k])
        if lo <= 0:
            sink.error("ordered", f"the {what} of term '{t.name}' may reach {lo:g}: "
                       f"'ordered {variable}' keeps {what}s positive", span,
                       f"give the {what} bounds above 0")
            return None
        return lo

    if t.shape in GAUSSIAN_REACH:
        width = positive(1, "width")
        return None if width is None else (GAUSSIAN_REACH[t.shape] * width,) * 2
    if t.shape == "bell":
        width, slope = positive(0, "width"), positive(1, "slope")
        if width is None or slope is None:
            return None
        steepest = _range(slots, t.params[1])[1]
        return (width * ODDS ** (1.0 / (2.0 * steepest)),) * 2
    lo, hi = _range(slots, t.params[0])  # a sigmoid's slope: its sign is its side
    if lo <= 0 <= hi:
        sink.error("ordered", f"the slope of term '{t.name}' may reach 0 ({lo:g} to {hi:g}): "
                   f"'ordered {variable}' keeps each sigmoid rising or falling", span,
                   "give the slope bounds of one sign")
        return None
    rising = lo > 0
    side = log(ODDS) / (hi if rising else -lo)
    return (side, inf) if rising else (inf, side)


def _check_cover(var: ir.Variable, centres: list[tuple[float, float]],
                 reaches: list[tuple[float, float]], span: Span | None,
                 sink: DiagnosticSink) -> None:
    """Refuse bounds that let a tuned partition leave part of the universe uncovered.

    In order, centre i can rise no higher than any centre after it, nor fall below any
    before it; the terms cover the universe for every such placement when each end and each
    gap between neighbours is within the reach (left, right) of their narrowest widths.
    """
    n = len(centres)
    high = [min(h for _, h in centres[i:]) for i in range(n)]
    low = [max(lo for lo, _ in centres[: i + 1]) for i in range(n)]
    lo, hi = var.lo.value, var.hi.value
    names = var.term_names()
    problems = []
    if high[0] - lo > reaches[0][0]:
        problems.append(f"below term '{names[0]}' (its centre may reach {high[0]:g})")
    for i in range(n - 1):
        if high[i + 1] - low[i] > reaches[i][1] + reaches[i + 1][0]:
            problems.append(f"between '{names[i]}' and '{names[i + 1]}' (centres up to "
                            f"{high[i + 1] - low[i]:g} apart)")
    if hi - low[-1] > reaches[-1][1]:
        problems.append(f"above term '{names[-1]}' (its centre may fall to {low[-1]:g})")
    if problems:
        sink.error("ordered", f"the bounds of '{var.name}' let a gap open that no term covers "
                   f"at membership {THRESHOLD:g}: {_listed(problems)}", span,
                   "narrow the centres' bounds or raise the widths' lower bounds")


# The points of FEET, as messages name them.
ROLE_NAMES = ("left foot", "left shoulder", "right shoulder", "right foot")


def _ordered_feet(var: ir.Variable, slots: SlotTable, span: Span | None,
                  sink: DiagnosticSink) -> list[Order]:
    """Triangles, trapezoids and z/s-shapes, kept a partition by relations alone.

    Each term keeps its own points in order (foot <= shoulder <= shoulder <= foot); each
    point stays at or right of the same point of the term before; the next term starts
    (left foot) by the time this one ends its top (right shoulder) and reaches its top (left
    shoulder) by the time this one ends (right foot): then between their tops the two
    memberships sum to 1 or more, so one is at least 0.5. The first term's top reaches the
    universe's low end, the last one's its high end. Every relation holds for the values as
    written, or the model is refused, naming the term. A foot or shoulder a shape lacks lies
    beyond the universe (-inf or inf) and asks for nothing. Each term's width (foot to
    foot) stays above 0 by its bounds, which the relations (<=) alone would not keep.
    """
    lo, hi = var.lo.value, var.hi.value
    for t in var.terms:
        left, right = FEET[t.shape][0], FEET[t.shape][3]
        if left is not None and right is not None:
            reach, fall = _range(slots, t.params[left])[1], _range(slots, t.params[right])[0]
            if reach >= fall:
                sink.error("ordered", f"the width of term '{t.name}' may reach 0: its left "
                           f"foot may rise to {reach:g} and its right foot fall to {fall:g}",
                           span, "give the feet bounds that do not overlap")
                return []

    def point(t: ir.Term, role: int) -> ir.Num | float:
        k = FEET[t.shape][role]
        return (-inf if role < 2 else inf) if k is None else t.params[k]

    wanted: list[tuple[ir.Num | float, ir.Num | float, str]] = []
    for t in var.terms:
        for r in range(3):
            wanted.append((point(t, r), point(t, r + 1),
                           f"term '{t.name}': its {ROLE_NAMES[r]} > its {ROLE_NAMES[r + 1]}"))
    for ta, tb in pairwise(var.terms):
        for r in range(4):
            wanted.append((point(ta, r), point(tb, r), f"the {ROLE_NAMES[r]} of '{ta.name}' > "
                           f"that of '{tb.name}'"))
        wanted.append((point(tb, 0), point(ta, 2), f"'{tb.name}' starts (left foot) after "
                       f"'{ta.name}' leaves 1 (right shoulder)"))
        wanted.append((point(tb, 1), point(ta, 3), f"'{tb.name}' reaches 1 (left shoulder) "
                       f"after '{ta.name}' ends (right foot)"))
    first, last = var.terms[0], var.terms[-1]
    wanted.append((point(first, 1), lo, f"the first term '{first.name}' reaches 1 (left "
                   f"shoulder) above the universe's low end {lo:g}"))
    wanted.append((hi, point(last, 2), f"the last term '{last.name}' leaves 1 (right "
                   f"shoulder) below the universe's high end {hi:g}"))
    out: list[Order] = []
    broken = []
    for low, high, why in wanted:
        vl = low if isinstance(low, float) else low.value
        vh = high if isinstance(high, float) else high.value
        if vl > vh:
            broken.append(f"{why} ({vl:g} > {vh:g})")
            continue
        ends = [e if isinstance(e, float) else _end(slots, e) for e in (low, high)]
        if low is not high and any(isinstance(e, int) for e in ends) and all(
                isinstance(e, int) or isfinite(e) for e in ends):
            out.append(Order(ends[0], ends[1], span))
    if broken:
        sink.error("ordered", f"the terms of '{var.name}' are not an ordered partition as "
                   f"written: {_listed(broken)}", span,
                   "declare the terms left to right, neighbours overlapping")
        return []
    return out


def _check_acyclic(groups: tuple[tuple[int, ...], ...], order: list[Order], slots: SlotTable,
                   sink: DiagnosticSink) -> None:
    """Refuse order relations that go round (a <= b <= a between slots of distinct groups):
    they force the slots equal, which a tie says plainly."""
    rep = {i: g[0] for g in groups for i in g}
    succ: dict[int, set[int]] = {}
    spans: dict[tuple[int, int], Span | None] = {}
    for o in order:
        if isinstance(o.low, int) and isinstance(o.high, int):
            a, b = rep.get(o.low, o.low), rep.get(o.high, o.high)
            if a != b:
                succ.setdefault(a, set()).add(b)
                spans.setdefault((a, b), o.span)
    cycle = find_cycle(succ)
    if cycle:
        a, b = cycle[0], cycle[1]
        names = " <= ".join(slots.slots[i].name for i in (*cycle, cycle[0]))
        sink.error("monotone", f"the constraints go round: {names}, which forces these "
                   "cells to be equal", spans.get((a, b)), "tie them instead")


def find_cycle(succ: dict[int, set[int]]) -> list[int]:
    """One cycle of the directed graph (its nodes in order), or [] when it has none."""
    state: dict[int, int] = {}  # 1: on the current path, 2: done
    for start in sorted(succ):
        if state.get(start):
            continue
        path: list[int] = []
        stack: list[tuple[int, Iterator[int]]] = [(start, iter(sorted(succ.get(start, ()))))]
        state[start] = 1
        path.append(start)
        while stack:
            node, it = stack[-1]
            nxt = next(it, None)
            if nxt is None:
                state[node] = 2
                stack.pop()
                path.pop()
            elif state.get(nxt) == 1:
                return path[path.index(nxt):]
            elif not state.get(nxt):
                state[nxt] = 1
                path.append(nxt)
                stack.append((nxt, iter(sorted(succ.get(nxt, ())))))
    return []


def _shown(value: float | None) -> str:
    return "?" if value is None else f"{value:g}"


def _listed(items: list[str]) -> str:
    shown = "; ".join(items[:SHOWN])
    return shown + (f" (and {len(items) - SHOWN} more)" if len(items) > SHOWN else "")
