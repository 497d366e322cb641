"""GA settings for `fuzzydsl tune`: a validated model, loaded from and saved to YAML."""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from fuzzydsl.files import yaml_source
from fuzzydsl.files.atomic import write_text_atomic
from fuzzydsl.lang.diagnostics import DiagnosticSink, FuzzyDslError, Span, did_you_mean
from fuzzydsl.tune.objectives import DEFAULT_OBJECTIVE, TERMS, Objective

MAX_POPULATION = 100_000


class GASettings(BaseModel):
    """Parameters of the real-coded GA; defaults follow the paper where it gives a value."""

    # strict: YAML `population: yes` or `seed: "3"` is a mistake, not something to coerce.
    # allow_inf_nan=False: `.inf` or `.nan` is a mistake too (crossover_alpha: .inf passes ge=0).
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True, allow_inf_nan=False)

    # Capped: the GA holds a population x slots array per generation, and 10^11 individuals
    # once ended in NumPy's MemoryError after the model and scenarios had loaded.
    population: int = Field(10, ge=2, le=MAX_POPULATION,
                            description="individuals per generation (paper: 10)")
    generations: int = Field(40, ge=0, description="generations bred after the initial one")
    seed: int = Field(0, ge=0, description="seed of the one random generator")
    crossover_rate: float = Field(0.9, ge=0.0, le=1.0, description="chance a pair is crossed")
    crossover_alpha: float = Field(0.5, ge=0.0, description="BLX-alpha: reach beyond parents")
    mutation_rate: float = Field(0.1, ge=0.0, le=1.0, description="chance per gene of mutation")
    mutation_scale: float = Field(
        0.1, gt=0.0, le=1.0, description="gaussian sigma as a fraction of each slot's range"
    )
    tournament_size: int = Field(2, ge=1, description="contestants per tournament")
    elite: int = Field(1, ge=0, description="best individuals copied unchanged")
    seed_with_current: bool = Field(
        True, description="put the model's current values into generation 0"
    )
    # Tuning on scenarios only; a checkpoint keeps it, so a resume cannot change the cost.
    objective: Objective = Field(
        DEFAULT_OBJECTIVE, description="the cost's weighted terms (default: J: 1, the paper's)"
    )

    # The closed loop's plant, MODULE.py:NAME inside the model's folder (docs/plants.md).
    # Excluded from dumps (checkpoints compare them) as the scenario file is: it says what
    # is tuned on, not how the search runs; `dump_settings` writes it when given.
    plant: str | None = Field(None, exclude=True, description="the plant to tune in closed "
                              "loop with, MODULE.py:NAME in the model's folder")

    @model_validator(mode="after")
    def _fits_population(self) -> GASettings:
        if self.tournament_size > self.population:
            raise ValueError(
                f"tournament_size ({self.tournament_size}) exceeds population ({self.population})"
            )
        if self.elite >= self.population:
            raise ValueError(
                f"elite ({self.elite}) must be smaller than population ({self.population})"
            )
        return self


def dump_settings(settings: GASettings) -> str:
    """The settings as YAML text, in field order, that `load_settings` reads back equal."""
    doc = settings.model_dump()
    if settings.plant is not None:
        doc["plant"] = settings.plant
    return yaml.safe_dump(doc, sort_keys=False)


def save_settings(path: str | os.PathLike[str], settings: GASettings) -> None:
    """Write the settings to `path` as YAML, atomically."""
    write_text_atomic(path, dump_settings(settings))


def load_settings(path: str | os.PathLike[str]) -> GASettings:
    """GA settings read from a YAML mapping; any problem is a FuzzyDslError with its position."""
    return parse_settings(yaml_source.read_text(path, "T104", "GA settings file"), str(path))


def parse_settings(text: str, file: str = "<settings>") -> GASettings:
    """GA settings from YAML text; `file` names the source in diagnostics."""
    sink = DiagnosticSink()
    data, root = yaml_source.parse(text, file, "T101")
    if data is None:
        return GASettings()
    if not isinstance(data, dict) or not isinstance(root, yaml.MappingNode):
        span = Span.from_marks(file, root.start_mark, root.end_mark) if root is not None else None
        sink.error("T102", "GA settings must be a mapping of names to values", span)
        raise FuzzyDslError(sink.sorted())
    # yaml.safe_load keeps the last of two equal keys silently; a user editing one would be lost.
    sink.extend(yaml_source.duplicate_errors(
        root, file, "T105",
        lambda path, key: f"GA setting '{'.'.join(map(str, (*path, key)))}' given twice"))
    try:
        settings = GASettings.model_validate(data)
    except ValidationError as exc:
        for err in exc.errors():
            _report_validation_error(err, root, file, sink)
        raise FuzzyDslError(sink.sorted()) from None
    sink.raise_if_errors()
    return settings


def _report_validation_error(
    err: Any, root: yaml.MappingNode, file: str, sink: DiagnosticSink
) -> None:
    loc: Sequence[str | int] = err.get("loc", ())
    name = ".".join(str(p) for p in loc)
    if err.get("type") == "extra_forbidden":
        key = _find_key_node(root, loc)
        hint = (did_you_mean(str(loc[-1]), [k for k in _fields_at(loc[:-1])
                                            if k != str(loc[-1])]) if loc else None)
        span = Span.from_marks(file, key.start_mark, key.end_mark) if key is not None else None
        what = (f"unknown objective term '{loc[-1]}' (terms: {', '.join(TERMS)}, failures)"
                if tuple(loc[:-1]) == ("objective",) else f"unknown GA setting '{name}'")
        sink.error("T103", what, span, hint)
        return
    node = _find_value_node(root, loc) if loc else root
    message = str(err.get("msg", "invalid value"))
    # Model-level checks (mode="after") have an empty loc and a "Value error, ..." prefix.
    message = message.removeprefix("Value error, ")
    where = f"GA setting '{name}': " if name else "GA settings: "
    span = Span.from_marks(file, node.start_mark, node.end_mark) if node is not None else None
    sink.error("T103", where + message, span)


def _fields_at(loc: Sequence[str | int]) -> list[str]:
    """The setting names the model has at `loc` (nested mappings such as `objective`)."""
    model: Any = GASettings
    for part in loc:
        field = getattr(model, "model_fields", {}).get(str(part))
        if field is None:
            return []
        args = [a for a in (*getattr(field.annotation, "__args__", ()), field.annotation)
                if isinstance(a, type) and issubclass(a, BaseModel)]
        if not args:
            return []
        model = args[0]
    return list(model.model_fields)


def _find_key_node(root: yaml.Node, loc: Sequence[str | int]) -> yaml.Node | None:
    parent = _find_value_node(root, loc[:-1]) if len(loc) > 1 else root
    if not isinstance(parent, yaml.MappingNode) or not loc:
        return None
    for key, _ in parent.value:
        if isinstance(key, yaml.ScalarNode) and key.value == str(loc[-1]):
            return key
    return None


def _find_value_node(root: yaml.Node, loc: Sequence[str | int]) -> yaml.Node | None:
    node: yaml.Node | None = root
    for part in loc:
        if isinstance(node, yaml.MappingNode):
            node = next(
                (
                    v
                    for k, v in node.value
                    if isinstance(k, yaml.ScalarNode) and k.value == str(part)
                ),
                None,
            )
        elif isinstance(node, yaml.SequenceNode) and isinstance(part, int):
            node = node.value[part] if 0 <= part < len(node.value) else None
        else:
            return None
    return node
