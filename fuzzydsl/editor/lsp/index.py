"""What the name under the cursor is: a variable, a term, a constant, a table cell...

Found from the file's own parse tree (the grammar rule a token sits in says what it names)
and, for table grids, from the lowered table (its header and cell spans).
"""

from __future__ import annotations

from dataclasses import dataclass

from lark import Token, Tree

from ...lang.ir import Cell, Controller, Table
from ...lang.lower import FileDecls

Extents = dict[tuple[str, str], tuple[int, int]]


@dataclass(frozen=True)
class Target:
    """A name at a place: `kind` says what it names, `scope` whose it is (a term's
    variable, a constant's set, a port's controller)."""

    kind: str  # variable term const const_set table controller system port file cell
    name: str
    start: int
    end: int
    scope: str | None = None
    table: Table | None = None
    cell: Cell | None = None


def _token_path(tree: Tree[Token], offset: int) -> tuple[Token, list[Tree[Token]]] | None:
    """The token at `offset` (touching it counts) and the rules around it, outermost first."""
    path: list[Tree[Token]] = []
    node: Tree[Token] = tree
    while True:
        path.append(node)
        found: Tree[Token] | Token | None = None
        for child in node.children:
            if isinstance(child, Token):
                if child.start_pos is not None and child.end_pos is not None \
                        and child.start_pos <= offset <= child.end_pos:
                    return child, path
            elif isinstance(child, Tree) and not child.meta.empty \
                    and child.meta.start_pos <= offset <= child.meta.end_pos:
                found = child
                break
        if not isinstance(found, Tree):
            return None
        node = found


def _names(node: Tree[Token]) -> list[Token]:
    return [c for c in node.children if isinstance(c, Token) and c.type == "NAME"]


def _controller_ports(decls: FileDecls, name: str) -> Controller | None:
    return next((c for c in decls.controllers if c.name == name), None)


def _grid_target(decls: FileDecls, extents: Extents, offset: int) -> Target | None:
    for table in decls.tables:
        where = extents.get(("table_decl", table.name))
        if where is None or not where[0] <= offset <= where[1]:
            continue
        for axis, spans in table.label_spans.items():
            for label, span in zip(table.labels.get(axis, []), spans, strict=False):
                if span.start <= offset <= span.end:
                    return Target("term", label, span.start, span.end, axis, table)
        for cell in table.cells:
            if cell.span is not None and cell.span.start <= offset <= cell.span.end:
                return Target("cell", cell.label or "", cell.span.start, cell.span.end,
                              table.value_set, table, cell)
    return None


def _repeated_sub_label(decls: FileDecls, tok: Token) -> Target | None:
    """A sub-column label of a 3-input grid's second or later group: the table keeps the
    spans of the first group only, and the others repeat it on the same line."""
    for table in decls.tables:
        if len(table.layout) != 3:
            continue
        axis = table.layout[2]
        first = table.label_spans.get(axis, [])
        if first and first[0].line == tok.line and (tok.start_pos or 0) > first[-1].end \
                and str(tok) in table.labels.get(axis, []):
            return Target("term", str(tok), tok.start_pos or 0, tok.end_pos or 0, axis, table)
    return None


def _instance_controller(decls: FileDecls, system: str, attr: Tree[Token]) -> str | None:
    """The controller of the instance an `attr` node reads (`sensor[i].I0`: sensor's)."""
    base: Tree[Token] | Token = attr.children[0]
    while isinstance(base, Tree) and base.children:
        base = base.children[0]
    sysm = next((s for s in decls.systems if s.name == system), None)
    inst = next((i for i in sysm.instances if i.name == str(base)), None) if sysm else None
    return inst.controller if inst is not None else None


def target_at(tree: Tree[Token] | None, decls: FileDecls, offset: int,
              extents: Extents | None = None) -> Target | None:
    """What the token at `offset` names, or None (a keyword, a number, nothing)."""
    grid = _grid_target(decls, extents or {}, offset)
    if grid is not None:
        return grid
    if tree is None:
        return None
    found = _token_path(tree, offset)
    if found is None:
        return None
    tok, path = found
    if tok.type == "NAME" and path[-1].data == "cell":
        return _repeated_sub_label(decls, tok)
    parent = path[-1]
    item = path[1] if len(path) > 1 else parent
    start, end = tok.start_pos or 0, tok.end_pos or 0

    def t(kind: str, scope: str | None = None, name: str | None = None) -> Target:
        return Target(kind, str(tok) if name is None else name, start, end, scope)

    if tok.type == "STRING" and parent.data == "import_stmt":
        return t("file", name=str(tok)[1:-1])
    if tok.type != "NAME":
        return None
    names = _names(parent)
    first = names[0] if names else None
    top = _names(item)[0] if _names(item) else None
    ctrl = _controller_ports(decls, str(top)) if item.data == "controller_decl" else None

    def port(name: str) -> Target:
        return t("port", str(top), name)

    kind = parent.data
    if kind == "var_decl":
        return t("variable")
    if kind == "term_decl":
        var = str(_names(item)[0]) if item.data == "var_decl" else None
        if tok is names[-1]:
            return t("shape")
        return t("term", var)
    if kind == "consts_decl":
        return t("const_set")
    if kind == "const_item":
        return t("const", str(top))
    if kind == "table_decl":
        return t("table") if tok is first else t("variable")
    if kind == "grid_head":  # `d \ phi`: the axes, as in the table's signature
        return t("variable")
    if kind == "value_type":
        return t("const_set")
    if kind in ("controller_decl", "system_decl") and tok is first:
        return t("controller" if kind == "controller_decl" else "system")
    if kind == "port":
        return port(str(tok)) if tok is first else t("variable")
    if kind == "sys_port":
        return t("sys_port", str(top)) if tok is first else t("variable")
    if kind == "table_use":
        rest = names[1:]
        if tok is first:
            return port(str(tok))
        if rest and tok is rest[0]:
            return t("table")
        return port(str(tok))
    if kind in ("cond_is", "conseq_term"):
        if tok is first:
            return port(str(tok))
        var = None
        if ctrl is not None and first is not None:
            p = ctrl.input_port(str(first)) or ctrl.output_port(str(first))
            var = p.var if p else None
        return t("term", var or str(first))
    if kind == "conseq_value" and tok is first:
        return port(str(tok))
    if kind == "call" and tok is first:
        return t("controller")
    if kind in ("sys_assign", "sys_instances") and tok is first:
        return t("instance", str(top))
    if kind == "sys_const" and tok is first:
        return t("sys_const", str(top))
    if kind == "attr" and item.data == "system_decl":  # sensor[i].I0: an instance's port
        ctrl_name = _instance_controller(decls, str(top), parent)
        return port(str(tok)) if ctrl_name is None else t("port", ctrl_name)
    if kind == "ref":
        if item.data == "system_decl":
            return t("instance", str(top))
        return t("const")
    return None
