"""An interchange `Engine` printed as a readable .fz model (what `fuzzydsl import` writes).

Mamdani rules become one rule block; Takagi-Sugeno rules one block per output, with the
output's Constant terms as a named constant set (`consts OUT_values`) and Linear terms
written inline (`then y = 2*a - b + 1`). Names that are .fz keywords get a trailing `_`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import partial

from ..ir import Condition
from .engine import Engine, FormatError, Rule, Term, Variable, fz_name, leaves, number


def _params(term: Term) -> str:
    return ", ".join(_signed(v) for v in term.params)


def _signed(v: float) -> str:
    if not math.isfinite(v):
        raise FormatError(f"fuzzydsl needs finite numbers, got {v}")
    return number(v)


def _variable(role: str, var: Variable) -> list[str]:
    head = f"{role} {fz_name(var.name)} [{_signed(var.lo)}, {_signed(var.hi)}]"
    if var.resolution is not None:
        head += f" resolution {var.resolution}"
    if not var.terms:
        return [head]
    width = max(len(fz_name(t.name)) for t in var.terms)
    body = [f"  {fz_name(t.name):<{width}} = {t.shape}({_params(t)})" for t in var.terms]
    return [head + " {", *body, "}"]


def _linear(term: Term, inputs: tuple[Variable, ...]) -> str:
    """c_1 a + ... + c_0 as a .fz expression."""
    parts: list[str] = []
    for c, var in zip(term.params, inputs, strict=False):
        if c == 0.0:
            continue
        name = fz_name(var.name)
        mag = abs(c)
        piece = name if mag == 1.0 else f"{number(mag)}*{name}"
        parts.append(("- " if c < 0 else "+ ") + piece)
    const = term.params[len(inputs)] if len(term.params) > len(inputs) else 0.0
    if const != 0.0 or not parts:
        parts.append(("- " if const < 0 else "+ ") + number(abs(const)))
    text = " ".join(parts)
    return text[2:] if text.startswith("+ ") else "-" + text[2:]


def _weight(rule: Rule) -> str:
    return "" if rule.weight == 1.0 else f" weight {number(rule.weight)}"


def _check_and_over_or(engine: Engine) -> None:
    """Our compiler expands `and` over `or` exactly only with `or max` (compiler._dnf)."""
    if engine.or_op == "max":
        return
    for rule in engine.rules:
        if _and_over_or(rule.condition):
            raise FormatError(f"an 'and' over an 'or' with disjunction {engine.or_op} cannot "
                              "be expanded exactly by fuzzydsl", rule.span,
                              "split the rule, or use Maximum as the disjunction")


def _and_over_or(cond: Condition) -> bool:
    if cond.op == "and" and any(a.op == "or" or _and_over_or(a) for a in cond.args):
        return True
    return any(_and_over_or(a) for a in cond.args)


def check_references(engine: Engine) -> None:
    """Every rule names real variables and terms (with the rule's position)."""
    for rule in engine.rules:
        for leaf in leaves(rule.condition):
            var = engine.input(leaf.port or "")
            if var is None:
                hint = ("rules may not read output variables in fuzzydsl"
                        if engine.output(leaf.port or "") else None)
                raise FormatError(f"'{leaf.port}' is not an input variable", leaf.span, hint)
            if var.term(leaf.term or "") is None:
                raise FormatError(f"'{leaf.term}' is not a term of '{var.name}'", leaf.span,
                                  f"terms: {' '.join(t.name for t in var.terms)}")
        for c in rule.conclusions:
            out = engine.output(c.output)
            if out is None:
                raise FormatError(f"'{c.output}' is not an output variable", c.span)
            if out.term(c.term) is None:
                raise FormatError(f"'{c.term}' is not a term of '{out.name}'", c.span,
                                  f"terms: {' '.join(t.name for t in out.terms)}")


def _grid_pair(rule: Rule, engine: Engine) -> tuple[tuple[str, str], tuple[str, str]] | None:
    """((input, input), (term, term)) of `a is X and b is Y` with weight 1, inputs in order."""
    cond = rule.condition
    if rule.weight != 1.0 or cond.op != "and" or len(cond.args) != 2:
        return None
    if any(a.op != "is" for a in cond.args):
        return None
    order = [v.name for v in engine.inputs]
    first, second = sorted(cond.args, key=lambda a: order.index(a.port or ""))
    if first.port == second.port:
        return None
    return (first.port or "", second.port or ""), (first.term or "", second.term or "")


def grid_tables(engine: Engine) -> dict[str, tuple[tuple[str, str], dict[tuple[str, str], str],
                                                    set[int]]]:
    """Per output, a full 2-input grid of its rules: (axes, cell terms, rules it takes)."""
    if engine.kind == "mamdani" and engine.aggregation != "max":
        return {}  # sum/probor fold in rule order; a table would reorder the rules
    found = {}
    for var in engine.outputs:
        if any(t.shape == "linear" for t in var.terms):
            continue
        groups: dict[tuple[str, str], dict[tuple[str, str], tuple[int, str]]] = {}
        duplicated: set[tuple[str, str]] = set()
        for r, rule in enumerate(engine.rules):
            pair = _grid_pair(rule, engine)
            for c in rule.conclusions:
                if c.output != var.name or pair is None:
                    continue
                cells = groups.setdefault(pair[0], {})
                if pair[1] in cells:
                    duplicated.add(pair[0])
                cells[pair[1]] = (r, c.term)
        for axes, cells in groups.items():
            a, b = (engine.input(x) for x in axes)
            assert a is not None and b is not None
            if axes not in duplicated and len(cells) == len(a.terms) * len(b.terms):
                found[var.name] = (axes, {k: t for k, (_, t) in cells.items()},
                                   {r for r, _ in cells.values()})
                break
    return found


def _table_text(name: str, engine: Engine, axes: tuple[str, str],
                cells: dict[tuple[str, str], str], value_set: str | None,
                label: Callable[[str], str]) -> list[str]:
    a, b = (engine.input(x) for x in axes)
    assert a is not None and b is not None
    rows = [[f"{fz_name(a.name)} \\ {fz_name(b.name)}", *(fz_name(t.name) for t in b.terms)]]
    rows += [[fz_name(ta.name), *(label(cells[(ta.name, tb.name)]) for tb in b.terms)]
             for ta in a.terms]
    widths = [max(len(row[k]) for row in rows) for k in range(len(rows[0]))]
    head = f"table {name}({fz_name(a.name)}, {fz_name(b.name)})"
    head += f" : {value_set} {{" if value_set else " {"
    body = [f"  {row[0]:<{widths[0]}} | " + "  ".join(
        f"{cell:<{w}}" for cell, w in zip(row[1:], widths[1:], strict=True)).rstrip()
        for row in rows]
    return [head, *body, "}", ""]


def _sugeno_label(term: str, var: Variable, set_name: str | None, clash: set[str]) -> str:
    """A Sugeno cell: the constant's name where the set holds it, else its number."""
    if set_name is not None and fz_name(term) not in clash:
        return fz_name(term)
    found = var.term(term)
    assert found is not None
    return _signed(found.params[0])


def nan_policy(engine: Engine) -> str:
    """What fuzzylite does with a NaN input, as our policy (docs/formats.md, 6.2).

    fuzzylite drops a rule whose condition reads a NaN (its degree is NaN, then 0): ignore.
    But its Linear term multiplies every input (0 * NaN is NaN), so an output concluded by
    a linear term in any rule is NaN, then its default: when every output is, default.
    """
    linear = set()
    for rule in engine.rules:
        for c in rule.conclusions:
            var = engine.output(c.output)
            term = var.term(c.term) if var is not None else None
            if term is not None and term.shape == "linear":
                linear.add(c.output)
    return "default" if linear and linear == {v.name for v in engine.outputs} else "ignore"


def write_fz(engine: Engine, source: str, controller: str) -> str:
    """The .fz text of an imported engine; `source` names the file it came from."""
    check_references(engine)
    _check_and_over_or(engine)
    lines = [f"# Imported from {source} by `fuzzydsl import`."]
    if engine.description:
        lines.append(f"# {engine.description}")
    lines += [f"# {note}" for note in engine.notes]
    lines.append("")
    for var in engine.inputs:
        lines += [*_variable("input", var), ""]
    sugeno = engine.kind == "sugeno"
    for out_var in engine.outputs:
        shown = Variable(out_var.name, out_var.lo, out_var.hi,
                         () if sugeno else out_var.terms, resolution=out_var.resolution)
        lines += [*_variable("output", shown), ""]
    const_sets: dict[str, str] = {}
    clash = {fz_name(v.name) for v in engine.inputs}  # a const named as an input reads as it
    if sugeno:
        for var in engine.outputs:
            consts = [t for t in var.terms if t.shape == "constant"
                      and fz_name(t.name) not in clash]
            if consts:
                const_sets[var.name] = f"{fz_name(var.name)}_values"
                lines.append(f"consts {const_sets[var.name]} {{")
                width = max(len(fz_name(t.name)) for t in consts)
                lines += [f"  {fz_name(t.name):<{width}} = {_signed(t.params[0])}"
                          for t in consts]
                lines += ["}", ""]
    tables = grid_tables(engine)
    taken = {(r, out) for out, (_, _, rules) in tables.items() for r in rules}
    uses = []
    for out, (axes, cells, _) in tables.items():
        table_out = engine.output(out)
        assert table_out is not None
        label: Callable[[str], str] = fz_name
        value_set: str | None = fz_name(out)
        if sugeno:
            value_set = const_sets.get(out)
            label = partial(_sugeno_label, var=table_out, set_name=value_set, clash=clash)
        name = f"{fz_name(out)}_table"
        lines += _table_text(name, engine, axes, cells, value_set, label)
        uses.append(f"  {fz_name(out)} = table {name}")
    ins = ", ".join(fz_name(v.name) for v in engine.inputs)
    outs = ", ".join(fz_name(v.name) for v in engine.outputs)
    lines.append(f"controller {fz_name(controller)}({ins}) -> ({outs}) {{")
    lines.append(f"  kind {engine.kind}")
    settings = {"and_op": ("and", engine.and_op), "or_op": ("or", engine.or_op)}
    if not sugeno:
        settings["implication"] = ("implication", engine.implication)
        settings["aggregation"] = ("aggregation", engine.aggregation)
    for word, setting in settings.values():
        lines.append(f"  {word} {setting}")
    default_kind = "weighted_average" if sugeno else "centroid"
    if engine.defuzzifier != default_kind:
        lines.append(f"  defuzzify {engine.defuzzifier}")
    defaults = ", ".join(f"{fz_name(v.name)} = {_signed(v.default)}" for v in engine.outputs)
    lines.append(f"  default {defaults}")
    lines.append(f"  nan {nan_policy(engine)}")
    lines += uses
    if sugeno:
        for var in engine.outputs:
            set_name = const_sets.get(var.name)
            body = []
            for r, rule in enumerate(engine.rules):
                for c in rule.conclusions:
                    if c.output != var.name or (r, c.output) in taken:
                        continue
                    term = var.term(c.term)
                    assert term is not None
                    value: str
                    if term.shape == "linear":
                        value = _linear(term, engine.inputs)
                    elif set_name is not None and fz_name(term.name) not in clash:
                        value = fz_name(term.name)
                    else:
                        value = _signed(term.params[0])
                    body.append(f"    if {rule.condition.text(fz_name)} then "
                                f"{fz_name(var.name)} = {value}{_weight(rule)}")
            if body:
                head = f"  rules : {set_name} {{" if set_name else "  rules {"
                lines += [head, *body, "  }"]
    else:
        body = []
        for r, rule in enumerate(engine.rules):
            then = ", ".join(f"{fz_name(c.output)} is {fz_name(c.term)}"
                             for c in rule.conclusions if (r, c.output) not in taken)
            if then:
                body.append(f"    if {rule.condition.text(fz_name)} then {then}{_weight(rule)}")
        if body:
            lines += ["  rules {", *body, "  }"]
    lines.append("}")
    return "\n".join(lines) + "\n"
