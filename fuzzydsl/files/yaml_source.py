"""YAML input files (scenarios, GA settings): read, parse once, and report in our own words.

Every problem becomes a FuzzyDslError positioned at file:line:col: bytes that are not UTF-8,
characters YAML forbids, syntax errors, nesting deeper than MAX_DEPTH (PyYAML would recurse
until Python's stack runs out) and keys given twice in one mapping (PyYAML keeps the last
silently, so an edit to the first would be lost). PyYAML's own texts, such as "position 22 of
<unicode string>", never reach the user.
"""

from __future__ import annotations

import os
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

import yaml

from fuzzydsl.lang.diagnostics import Diagnostic, DiagnosticSink, FuzzyDslError, Severity, Span
from fuzzydsl.lang.loader import Unreadable, read_source, why_unreadable

# Scenario and settings files nest five levels at most; 64 leaves room and stays far below
# the recursion limit of PyYAML's composer and constructor.
MAX_DEPTH = 64

# Aliases share nodes: `&a [x, x, ...]` nested ten deep expands to 10^10 values for pydantic
# to validate (a "billion laughs"). Files whose expanded tree exceeds this are refused.
MAX_EXPANDED_NODES = 1_000_000

KeyPath = tuple[str | int, ...]


class _TooDeep(Exception):
    def __init__(self, mark: yaml.Mark) -> None:
        super().__init__("too deep")
        self.mark = mark


class _BoundedLoader(yaml.SafeLoader):
    """SafeLoader that refuses nesting deeper than MAX_DEPTH instead of overflowing the stack."""

    def __init__(self, stream: str) -> None:
        super().__init__(stream)
        self._depth = 0

    def compose_node(self, parent: yaml.Node | None, index: Any) -> yaml.Node | None:
        self._depth += 1
        try:
            if self._depth > MAX_DEPTH:
                raise _TooDeep(self.peek_event().start_mark)
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1


# YAML 1.1 reads `1e-3` (no dot) as a string; in a file of numbers it means 0.001.
_EXPONENT = re.compile(r"^[-+]?[0-9][0-9_]*[eE][-+]?[0-9]+$")
_BoundedLoader.add_implicit_resolver("tag:yaml.org,2002:float", _EXPONENT, list("-+0123456789"))

_CLoader: Any = None
if getattr(yaml, "CSafeLoader", None) is not None:  # libyaml: ~6x faster on big files

    class _FastLoader(yaml.CSafeLoader):
        pass

    _FastLoader.add_implicit_resolver("tag:yaml.org,2002:float", _EXPONENT,
                                      list("-+0123456789"))
    _CLoader = _FastLoader


def _check_expansion(root: yaml.Node, file: str, code: str) -> None:
    """Refuse documents whose aliases expand past MAX_EXPANDED_NODES or refer to themselves."""
    sizes: dict[int, int] = {}
    open_nodes: set[int] = set()

    def size(node: yaml.Node) -> int:  # recursion is bounded by MAX_DEPTH
        key = id(node)
        if key in sizes:
            return sizes[key]
        if key in open_nodes:
            raise _fail(code, "a YAML alias refers to a collection that contains it",
                        Span.from_marks(file, node.start_mark, node.end_mark))
        open_nodes.add(key)
        total = 1
        if isinstance(node, yaml.MappingNode):
            total += sum(size(k) + size(v) for k, v in node.value)
        elif isinstance(node, yaml.SequenceNode):
            total += sum(size(item) for item in node.value)
        open_nodes.discard(key)
        sizes[key] = min(total, MAX_EXPANDED_NODES + 1)
        return sizes[key]

    if size(root) > MAX_EXPANDED_NODES:
        raise _fail(code, f"YAML aliases expand to more than {MAX_EXPANDED_NODES:,} values",
                    Span.from_marks(file, root.start_mark, root.end_mark))


def _fail(code: str, message: str, span: Span | None) -> FuzzyDslError:
    sink = DiagnosticSink()
    sink.error(code, message, span)
    return FuzzyDslError(sink.sorted())


def _point(file: str, text: str, index: int) -> Span:
    """The span of character `index` of `text`."""
    index = max(0, min(index, len(text)))
    line = text.count("\n", 0, index) + 1
    column = index - (text.rfind("\n", 0, index) + 1) + 1
    return Span.point(file, line, column, index)


def read_text(path: str | os.PathLike[str], code: str, what: str) -> str:
    """The UTF-8 text of the `what` file at `path`; one positioned error when unreadable."""
    file = str(path)
    try:
        # Never Path.read_bytes: a named pipe with no writer would block it for ever.
        data = read_source(Path(path))
    except (Unreadable, OSError) as exc:
        raise _fail(code, f"cannot read {what}: {why_unreadable(exc)}",
                    Span.point(file)) from None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        prefix = data[: exc.start].decode("utf-8", errors="replace")
        raise _fail(code, f"{what} is not valid UTF-8: byte 0x{data[exc.start]:02x} cannot "
                    "be read as text", _point(file, prefix, len(prefix))) from None


def parse(text: str, file: str, code: str) -> tuple[Any, yaml.Node | None]:
    """The plain data and the node tree (for positions) of YAML `text`, from one parse.

    libyaml parses when it is installed; a file it refuses is parsed again by PyYAML's own
    parser, whose messages and positions are the ones reported (and tested).
    """
    if _CLoader is not None:
        try:
            return _parse_fast(text, file, code)
        except yaml.YAMLError:
            pass
    return _parse_checked(text, file, code)


def _parse_fast(text: str, file: str, code: str) -> tuple[Any, yaml.Node | None]:
    # libyaml's composer recurses in C: measure the depth from the event stream first.
    depth = 0
    for event in yaml.parse(text, Loader=_CLoader):
        if isinstance(event, yaml.CollectionStartEvent):
            depth += 1
            if depth > MAX_DEPTH:
                mark = event.start_mark
                span = (Span.point(file, mark.line + 1, mark.column + 1, mark.index)
                        if mark is not None else Span.point(file))
                raise _fail(code, f"YAML nested more than {MAX_DEPTH} levels deep", span)
        elif isinstance(event, yaml.CollectionEndEvent):
            depth -= 1
    loader = _CLoader(text)
    try:
        root = loader.get_single_node()
        if root is None:
            return None, None
        _check_expansion(root, file, code)
        return loader.construct_document(root), root
    finally:
        loader.dispose()


def _parse_checked(text: str, file: str, code: str) -> tuple[Any, yaml.Node | None]:
    loader: _BoundedLoader | None = None
    try:
        loader = _BoundedLoader(text)  # the reader checks every character here
        root = loader.get_single_node()
        if root is not None:
            _check_expansion(root, file, code)
        data = loader.construct_document(root) if root is not None else None
    except _TooDeep as exc:
        raise _fail(code, f"YAML nested more than {MAX_DEPTH} levels deep",
                    Span.point(file, exc.mark.line + 1, exc.mark.column + 1,
                               exc.mark.index)) from None
    except yaml.reader.ReaderError as exc:
        char = exc.character if isinstance(exc.character, str) else chr(exc.character)
        raise _fail(code, f"character U+{ord(char):04X} is not allowed in YAML",
                    _point(file, text, exc.position)) from None
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        span = (Span.point(file, mark.line + 1, mark.column + 1, min(mark.index, len(text)))
                if mark is not None else Span.point(file))
        problem = exc.problem or exc.context or "malformed YAML"
        raise _fail(code, f"YAML syntax error: {problem}", span) from None
    except yaml.YAMLError:
        raise _fail(code, "malformed YAML", Span.point(file)) from None
    finally:
        if loader is not None:
            loader.dispose()
    return data, root


def duplicate_keys(root: yaml.Node | None) -> list[tuple[KeyPath, yaml.ScalarNode]]:
    """Every key given a second time in the same mapping, with the path of its mapping."""
    found: list[tuple[KeyPath, yaml.ScalarNode]] = []
    stack: list[tuple[KeyPath, yaml.Node]] = [((), root)] if root is not None else []
    visited: set[int] = set()  # an alias makes the tree a graph, possibly a cyclic one
    while stack:  # iterative: a deep document must not cost stack frames here either
        path, node = stack.pop()
        if id(node) in visited:
            continue
        visited.add(id(node))
        if isinstance(node, yaml.MappingNode):
            seen: set[str] = set()
            for key, value in node.value:
                if isinstance(key, yaml.ScalarNode):
                    if key.value in seen:
                        found.append((path, key))
                    seen.add(key.value)
                    stack.append(((*path, key.value), value))
        elif isinstance(node, yaml.SequenceNode):
            stack.extend(((*path, i), item) for i, item in enumerate(node.value))
    found.sort(key=lambda item: item[1].start_mark.index)
    return found


def duplicate_errors(root: yaml.Node | None, file: str, code: str,
                     message: Callable[[KeyPath, str], str]) -> list[Diagnostic]:
    """One error per repeated key (all of them), worded by `message(path, key)`."""
    return [Diagnostic(Severity.ERROR, code, message(path, key.value),
                       Span.from_marks(file, key.start_mark, key.end_mark))
            for path, key in duplicate_keys(root)]
