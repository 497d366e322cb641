"""Scenario files: YAML text -> validated `ScenarioSet`, with file/line/column on every error."""

from __future__ import annotations

import math
import re
import typing
from collections import Counter
from collections.abc import Sequence
from pathlib import Path
from typing import Annotated, Any, NoReturn

import yaml
from pydantic import (
    AllowInfNan,
    BaseModel,
    ConfigDict,
    Field,
    Strict,
    ValidationError,
    field_validator,
    model_validator,
)

from fuzzydsl.files import yaml_source
from fuzzydsl.lang.diagnostics import DiagnosticSink, FuzzyDslError, Span, did_you_mean
from fuzzydsl.lang.wording import plural

# The simulator's time step and horizon when neither an option nor the file gives them.
# dt = 0.005 s: halving it moves J by < 0.1 % on the paper scenarios (docs/simulation.md).
DEFAULT_DT = 0.005
DEFAULT_T_MAX = 60.0
# A declared bound on ceil(t_max / dt): the paper's runs take 12,000 steps; a million keeps
# `--dt 1e-12` from running for ever (docs/simulation.md). About 100 s of NumPy at 7 robots.
MAX_STEPS = 1_000_000

DEFAULT_OBSTACLE_RADIUS = 15.0

# A coordinate, radius or time: a finite int or float. Strict, so that YAML's `yes` (a
# boolean) or a quoted "3" is an error rather than 1.0 or 3.0; `.nan` and `.inf` are errors.
Number = Annotated[float, Strict(), AllowInfNan(False)]

# "pi", "-pi/4", "3*pi/4", "0.5*pi", "+2*pi/3" and plain numbers; nothing else is accepted.
_ANGLE_RE = re.compile(
    r"^\s*(?P<sign>[+-])?\s*(?:(?P<coef>\d+(?:\.\d*)?|\.\d+)\s*\*\s*)?pi"
    r"\s*(?:/\s*(?P<den>\d+(?:\.\d*)?|\.\d+))?\s*$"
)
_NUMBER_RE = re.compile(r"^\s*[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?\s*$")


def parse_angle(text: str) -> float:
    """The angle in radians written as a number or a multiple of pi ("pi/2", "-3*pi/4")."""
    if _NUMBER_RE.match(text):
        return float(text)
    match = _ANGLE_RE.match(text)
    if match is None:
        raise ValueError(
            f"cannot read angle {text!r}: write a number of radians or a form like "
            "'pi/2', '-pi/4', '3*pi/4'"
        )
    value = math.pi * float(match["coef"] or 1.0)
    if match["den"] is not None:
        den = float(match["den"])
        if den == 0:
            raise ValueError(f"cannot read angle {text!r}: division by zero")
        value /= den
    return -value if match["sign"] == "-" else value


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Obstacle(_Strict):
    """A disc obstacle: centre (x, y) in mm and radius r (None: the set's default)."""

    x: Number
    y: Number
    r: Number | None = Field(default=None, gt=0)

    @model_validator(mode="before")
    @classmethod
    def _from_list(cls, value: Any) -> Any:
        if isinstance(value, list | tuple):
            if len(value) not in (2, 3):
                raise ValueError(
                    "an obstacle written as a list must be [x, y] or [x, y, r], "
                    f"got {plural(len(value), 'item')}"
                )
            return dict(zip(("x", "y", "r"), value, strict=False))
        return value


class Wall(_Strict):
    """A wall: the line segment from `start` to `end` (mm), zero thickness."""

    start: tuple[Number, Number]
    end: tuple[Number, Number]


class PaperValues(_Strict):
    """Path lengths J (mm) the paper reports before and after its GA tuning."""

    J_before: Number
    J_after: Number


class Scenario(_Strict):
    """One start pose, one target and the obstacles around them."""

    name: str = Field(min_length=1)
    start: tuple[Number, Number] = (0.0, 0.0)
    heading: Number = 0.0
    target: tuple[Number, Number]
    obstacles: tuple[Obstacle, ...] = ()
    walls: tuple[Wall, ...] = ()
    paper: PaperValues | None = None
    tags: tuple[str, ...] = ()

    @field_validator("heading", mode="before")
    @classmethod
    def _heading(cls, value: Any) -> Any:
        return parse_angle(value) if isinstance(value, str) else value


class ScenarioDefaults(_Strict):
    """Values that apply to every scenario of a file unless it says otherwise."""

    obstacle_radius: Number = Field(default=DEFAULT_OBSTACLE_RADIUS, gt=0)
    dt: Number | None = Field(default=None, gt=0)
    t_max: Number | None = Field(default=None, gt=0)


class ScenarioSet(_Strict):
    """The scenarios of one file, with obstacle radii resolved from the defaults."""

    defaults: ScenarioDefaults = ScenarioDefaults()
    scenarios: tuple[Scenario, ...]

    @model_validator(mode="after")
    def _resolve(self) -> ScenarioSet:
        if not self.scenarios:
            raise ValueError("'scenarios' must list at least one scenario")
        # Counted once (linear): 3 x 10^4 scenarios used to take 37 s with list.count.
        duplicates = sorted(n for n, k in Counter(s.name for s in self.scenarios).items() if k > 1)
        if duplicates:
            raise ValueError(f"scenario names must be unique; repeated: {', '.join(duplicates)}")
        radius = self.defaults.obstacle_radius
        resolved = tuple(
            s.model_copy(
                update={
                    "obstacles": tuple(
                        o if o.r is not None else o.model_copy(update={"r": radius})
                        for o in s.obstacles
                    )
                }
            )
            for s in self.scenarios
        )
        object.__setattr__(self, "scenarios", resolved)
        return self

    def by_name(self, name: str) -> Scenario:
        """The scenario called `name` (KeyError if absent)."""
        for s in self.scenarios:
            if s.name == name:
                return s
        raise KeyError(name)

    def tagged(self, tag: str) -> tuple[Scenario, ...]:
        """The scenarios carrying `tag`, in file order."""
        return tuple(s for s in self.scenarios if tag in s.tags)


def _locate(root: yaml.Node, loc: Sequence[int | str], error_type: str) -> yaml.Node:
    """The deepest YAML node along a pydantic error path (the key itself for unknown keys)."""
    node = root
    for i, part in enumerate(loc):
        last = i == len(loc) - 1
        if isinstance(node, yaml.MappingNode) and isinstance(part, str):
            match = next((kv for kv in node.value if getattr(kv[0], "value", None) == part), None)
            if match is None:
                continue  # a missing key or a pydantic-internal step: stay on the parent
            node = match[0] if last and error_type == "extra_forbidden" else match[1]
        elif (
            isinstance(node, yaml.SequenceNode)
            and isinstance(part, int)
            and 0 <= part < len(node.value)
        ):
            node = node.value[part]
    return node


def _model_at(loc: Sequence[int | str]) -> type[BaseModel] | None:
    """The pydantic model a key path leads to (ScenarioSet at the root), for key suggestions."""
    model: type[BaseModel] = ScenarioSet
    for part in loc:
        if isinstance(part, int):
            continue
        field = model.model_fields.get(part)
        if field is None:
            return None
        inner = _model_in(field.annotation)
        if inner is None:
            return None
        model = inner
    return model


def _model_in(annotation: Any) -> type[BaseModel] | None:
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    for arg in typing.get_args(annotation):  # Optional[...], tuple[X, ...]
        found = _model_in(arg)
        if found is not None:
            return found
    return None


def _message(error: Any, node: yaml.Node) -> tuple[str, str | None]:
    """Our wording of one pydantic error, and a hint when there is one."""
    loc = ".".join(str(p) for p in error["loc"])
    text = str(error["msg"]).removeprefix("Value error, ")
    hint = None
    written = node.value if isinstance(node, yaml.ScalarNode) else None
    if error["type"] == "extra_forbidden":
        key = str(error["loc"][-1])
        text = f"unknown key '{key}'"
        model = _model_at(error["loc"][:-1])
        if model is not None:
            hint = did_you_mean(key, [k for k in model.model_fields if k != key])
    elif error["type"] == "missing":
        text = f"missing required key '{error['loc'][-1]}'"
    elif error["type"] == "float_type" and isinstance(error.get("input"), bool):
        text = f"expected a number, got the boolean '{written}'"
    elif error["type"] in ("float_type", "float_parsing"):
        shown = f"'{written}'" if written is not None else "a " + type(error.get("input")).__name__
        text = f"expected a number, got {shown}"
    elif error["type"] == "finite_number":
        text = f"expected a finite number, got '{written}'"
    return (f"{loc}: {text}" if loc else text), hint


def _fail(code: str, message: str, span: Span | None) -> NoReturn:
    sink = DiagnosticSink()
    sink.error(code, message, span)
    raise FuzzyDslError(sink.sorted())


def _node_at(root: yaml.Node, loc: Sequence[int | str]) -> yaml.Node:
    return _locate(root, loc, "")


def _geometry_errors(sset: ScenarioSet, root: yaml.Node, file: str, sink: DiagnosticSink) -> None:
    """A start or target inside an obstacle: the robot collides at once or never arrives."""
    for k, sc in enumerate(sset.scenarios):
        for end, point in (("start", sc.start), ("target", sc.target)):
            for j, o in enumerate(sc.obstacles):
                r = o.r if o.r is not None else DEFAULT_OBSTACLE_RADIUS
                if math.hypot(point[0] - o.x, point[1] - o.y) < r:
                    node = _node_at(root, ("scenarios", k, end))
                    if node is _node_at(root, ("scenarios", k)):  # the default start
                        node = _node_at(root, ("scenarios", k, "obstacles", j))
                    sink.error("scenario-geometry",
                               f"scenarios.{k}: the {end} ({point[0]:g}, {point[1]:g}) lies "
                               f"inside obstacle {j} (centre ({o.x:g}, {o.y:g}), radius {r:g})",
                               Span.from_marks(file, node.start_mark, node.end_mark))
                    break


def _step_errors(sset: ScenarioSet, root: yaml.Node, file: str, sink: DiagnosticSink) -> None:
    """The file's own dt and t_max must fit the simulator's step limit."""
    d = sset.defaults
    if d.dt is None and d.t_max is None:
        return
    dt, t_max = d.dt or DEFAULT_DT, d.t_max or DEFAULT_T_MAX
    if t_max / dt > MAX_STEPS:
        node = _node_at(root, ("defaults", "dt" if d.dt is not None else "t_max"))
        sink.error("scenario-schema",
                   f"defaults: t_max {t_max:g} s at dt {dt:g} s needs {t_max / dt:.3g} steps; "
                   f"the limit is {MAX_STEPS:,} steps (t_max / dt)",
                   Span.from_marks(file, node.start_mark, node.end_mark))


def parse_scenarios(text: str, file: str = "<string>") -> ScenarioSet:
    """The validated scenario set in YAML `text`; FuzzyDslError with positions when malformed."""
    data, root = yaml_source.parse(text, file, "scenario-yaml")
    if not isinstance(data, dict) or root is None:
        _fail(
            "scenario-schema",
            "a scenario file must be a mapping with a 'scenarios' list (and optional 'defaults')",
            Span.from_marks(file, root.start_mark, root.end_mark)
            if root is not None else Span.point(file),
        )
    sink = DiagnosticSink()
    # Reported with the schema errors: every problem of the file in one pass.
    sink.extend(yaml_source.duplicate_errors(
        root, file, "scenario-yaml",
        lambda path, key: f"{'.'.join(map(str, (*path, key)))}: key '{key}' given twice"))
    try:
        sset = ScenarioSet.model_validate(data)
    except ValidationError as exc:
        for error in exc.errors():
            node = _locate(root, error["loc"], error["type"])
            span = Span.from_marks(file, node.start_mark, node.end_mark)
            message, hint = _message(error, node)
            sink.error("scenario-schema", message, span, hint)
        raise FuzzyDslError(sink.sorted()) from None
    sink.raise_if_errors()  # duplicate keys in an otherwise valid file
    _geometry_errors(sset, root, file, sink)
    _step_errors(sset, root, file, sink)
    sink.raise_if_errors()
    return sset


def load_scenarios(path: str | Path) -> ScenarioSet:
    """The validated scenario set in the YAML file at `path`."""
    return parse_scenarios(yaml_source.read_text(path, "scenario-io", "scenario file"), str(path))
