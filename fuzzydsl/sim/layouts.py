"""Seeded random scenario layouts of 1-3 disc obstacles, each with a guaranteed free path.

Regenerate the committed files with:
    python -m fuzzydsl.sim.layouts models/scenarios/random_train.yaml --count 10 --seed 101 --force
    python -m fuzzydsl.sim.layouts models/scenarios/random_test.yaml --count 30 --seed 202 --force

`--hard` draws the hard cases (HARD_RULES): obstacles clustered on the straight line, gaps
between them that may be closed, headings up to 135 degrees off the target's bearing, each
layout kept only if the shortest path with a clearance margin exists.
"""

from __future__ import annotations

import argparse
import math
import shlex
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fuzzydsl.files.atomic import write_text_atomic
from fuzzydsl.files.outputs import Wanted, plan_outputs
from fuzzydsl.lang.diagnostics import Diagnostic, FuzzyDslError, Severity
from fuzzydsl.sim.robot import KHEPERA_II
from fuzzydsl.sim.scenarios import Obstacle, Scenario, load_scenarios, parse_scenarios
from fuzzydsl.sim.shortest_path import scenario_shortest_path

HEADINGS = ("0", "pi/4", "pi/2", "3*pi/4", "pi", "-3*pi/4", "-pi/2", "-pi/4")


@dataclass(frozen=True)
class LayoutRules:
    """Bounds for random layouts (mm); the defaults keep a path open for a Khepera II."""

    min_obstacles: int = 1
    max_obstacles: int = 3
    target_distance: tuple[float, float] = (300.0, 450.0)
    obstacle_radius: float = 15.0
    body_radius: float = KHEPERA_II.body_radius
    # Robot surface to obstacle surface at start and target poses: the tightest in Tables IX-X
    # is 91 mm (centres 141 mm apart); closer, a reactive controller may orbit the obstacle.
    end_clearance: float = 90.0
    # Free width between two obstacle surfaces beyond the robot's diameter.
    gap_margin: float = 20.0
    # Obstacles are dropped near the start-target segment, where they are in the way.
    along: tuple[float, float] = (0.2, 0.8)
    lateral: float = 70.0
    max_attempts: int = 200
    # Hard layouts (HARD_RULES). heading_off: the heading is the target's bearing plus a
    # uniform offset within +-heading_off (rad) instead of a multiple of pi/4.
    heading_off: float | None = None
    # Least distance between two obstacle centres; None: the robot fits between them
    # (2 r + 2 body + gap_margin), which is what makes the default layouts passable.
    pair_distance: float | None = None
    # When set, a layout is kept only if the robot's shortest path keeping this many mm
    # more than its body from every obstacle exists (sim/shortest_path.py).
    feasible_margin: float | None = None


HARD_RULES = LayoutRules(
    # Spread across the line by at most two and a half body radii: obstacles in the way.
    lateral=2.5 * KHEPERA_II.body_radius,
    along=(0.25, 0.75),
    # Closer than the paper's tightest case, but clear of the body by more than the margin.
    end_clearance=40.0,
    # Obstacles may touch-close the gap between them (not overlap each other).
    pair_distance=2 * 15.0 + 5.0,
    heading_off=math.radians(135.0),
    feasible_margin=10.0,
)
"""The hard cases of issue 15: passable with a 10 mm margin, but rarely straight."""


def _clear_of(centre: np.ndarray, points: Sequence[np.ndarray], distance: float) -> bool:
    return all(float(np.hypot(*(centre - p))) >= distance for p in points)


def _place_obstacles(
    rng: np.random.Generator, start: np.ndarray, target: np.ndarray, count: int, rules: LayoutRules
) -> list[np.ndarray]:
    """Up to `count` obstacle centres obeying the clearance and gap rules (rejection sampling)."""
    r, body = rules.obstacle_radius, rules.body_radius
    axis = target - start
    normal = np.array([-axis[1], axis[0]]) / float(np.hypot(*axis))
    centres: list[np.ndarray] = []
    for _ in range(rules.max_attempts):
        if len(centres) == count:
            break
        u = rng.uniform(*rules.along)
        c = start + u * axis + rng.uniform(-rules.lateral, rules.lateral) * normal
        # Configuration-space discs (radius r + body) stay disjoint and off start and target.
        if not _clear_of(c, [start, target], body + r + rules.end_clearance):
            continue
        pair = (2 * r + 2 * body + rules.gap_margin if rules.pair_distance is None
                else rules.pair_distance)
        if not _clear_of(c, centres, pair):
            continue
        centres.append(c)
    return centres


def generate_layouts(
    count: int, seed: int, *, rules: LayoutRules = LayoutRules(), prefix: str = "random"
) -> list[Scenario]:
    """`count` reproducible layouts: start (0, 0), a heading, a target and 1-3 obstacles."""
    rng = np.random.default_rng(seed)
    layouts: list[Scenario] = []
    while len(layouts) < count:
        heading_text = HEADINGS[int(rng.integers(len(HEADINGS)))]
        bearing = rng.uniform(-math.pi, math.pi)
        if rules.heading_off is not None:
            # Off the bearing by up to heading_off, rounded so the file reads back equal.
            off = rng.uniform(-rules.heading_off, rules.heading_off)
            heading_text = repr(round(math.remainder(bearing + off, 2 * math.pi), 4))
        dist = rng.uniform(*rules.target_distance)
        start = np.zeros(2)
        target = np.round(start + dist * np.array([math.cos(bearing), math.sin(bearing)]), 1)
        wanted = int(rng.integers(rules.min_obstacles, rules.max_obstacles + 1))
        centres = _place_obstacles(rng, start, target, wanted, rules)
        if len(centres) < wanted:
            continue  # this draw left no room; draw a fresh layout instead
        obstacles = tuple(
            Obstacle(
                x=float(np.round(c[0], 1)), y=float(np.round(c[1], 1)), r=rules.obstacle_radius
            )
            for c in centres
        )
        layout = Scenario(
            name=f"{prefix}-{len(layouts) + 1:02d}",
            start=(0.0, 0.0),
            heading=_heading_value(heading_text),
            target=(float(target[0]), float(target[1])),
            obstacles=obstacles,
            tags=("random", f"obstacles-{len(obstacles)}", f"heading={heading_text}")
            + (("hard",) if rules.heading_off is not None else ()),
        )
        if rules.feasible_margin is not None and not scenario_shortest_path(
                layout, margin=rules.feasible_margin).feasible:
            continue  # closed in: draw a fresh layout
        layouts.append(layout)
    return layouts


def _heading_value(text: str) -> float:
    return Scenario.model_validate({"name": "h", "target": (0, 0), "heading": text}).heading


def _heading_text(value: float) -> str:
    for text in HEADINGS:
        if math.isclose(_heading_value(text), value, abs_tol=1e-12):
            return text
    return repr(value)


def _num(value: float) -> str:
    return f"{value:g}"


def layouts_yaml(layouts: Sequence[Scenario], command: str, rules: LayoutRules) -> str:
    """The YAML text of a scenario file holding `layouts`, with the regenerating command."""
    why = (["# Obstacles keep a robot-sized gap between them and stay clear of start and target,",
            "# so a collision-free path always exists (docs/simulation.md, 'Random layouts')."]
           if rules.feasible_margin is None else
           ["# Hard layouts: gaps between obstacles may be closed; each layout has a shortest",
            f"# path keeping {_num(rules.feasible_margin)} mm more than the body from every "
            "obstacle (docs/simulation.md)."])
    lines = [
        "# Generated by fuzzydsl.sim.layouts; do not edit by hand. Regenerate with:",
        f"#   {command}",
        *why,
        "defaults:",
        f"  obstacle_radius: {_num(rules.obstacle_radius)}",
        "scenarios:",
    ]
    for s in layouts:
        obstacles = ", ".join(f"[{_num(o.x)}, {_num(o.y)}]" for o in s.obstacles)
        lines += [
            f"  - name: {s.name}",
            f"    start: [{_num(s.start[0])}, {_num(s.start[1])}]",
            f"    heading: {_heading_text(s.heading)}",
            f"    target: [{_num(s.target[0])}, {_num(s.target[1])}]",
            f"    obstacles: [{obstacles}]",
            f"    tags: [{', '.join(s.tags)}]",
        ]
    return "\n".join(lines) + "\n"


def fixed_scenarios(path: str | Path, rules: LayoutRules) -> list[Scenario]:
    """The scenarios of another file, to put before generated layouts: without walls, with
    obstacles of the rules' radius, their paper values dropped (a layout file has none)."""
    loaded = load_scenarios(path)
    bad = [s.name for s in loaded.scenarios
           if s.walls or any(o.r not in (None, rules.obstacle_radius) for o in s.obstacles)]
    if bad or loaded.defaults.obstacle_radius != rules.obstacle_radius:
        raise FuzzyDslError([Diagnostic(
            Severity.ERROR, "layouts", f"--prepend {path}: only disc obstacles of radius "
            f"{_num(rules.obstacle_radius)} mm can join generated layouts"
            + (f" ({', '.join(bad)})" if bad else ""), None)])
    return [s.model_copy(update={"paper": None}) for s in loaded.scenarios]


def write_layouts(
    path: str | Path, count: int, seed: int, *, rules: LayoutRules = LayoutRules(),
    prepend: str | Path | None = None,
) -> list[Scenario]:
    """Generate layouts, write them atomically to `path` and check the file reads back equal;
    the scenarios of `prepend` come first."""
    first = fixed_scenarios(prepend, rules) if prepend is not None else []
    layouts = first + generate_layouts(count, seed, rules=rules)
    command = shlex.join(
        [
            "python",
            "-m",
            "fuzzydsl.sim.layouts",
            str(path),
            "--count",
            str(count),
            "--seed",
            str(seed),
            *(["--hard"] if rules == HARD_RULES else []),
            *(["--prepend", str(prepend)] if prepend is not None else []),
        ]
    )
    text = layouts_yaml(layouts, command, rules)
    if parse_scenarios(text, str(path)).scenarios != tuple(layouts):
        raise AssertionError("generated layouts do not read back unchanged")
    write_text_atomic(path, text)
    return layouts


MAX_COUNT = 100_000  # a scenario file far beyond any tuning run's needs


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: write COUNT layouts drawn with SEED to OUT; 2 on bad options or OUT."""
    parser = argparse.ArgumentParser(prog="python -m fuzzydsl.sim.layouts", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("out", type=Path)
    parser.add_argument("--count", type=int, required=True, help=f"1 to {MAX_COUNT} layouts")
    parser.add_argument("--seed", type=int, required=True, help="a whole number, 0 or more")
    parser.add_argument("--force", action="store_true", help="overwrite an existing OUT")
    parser.add_argument("--hard", action="store_true", help="the hard cases: obstacles on "
                        "the line, headings up to 135 degrees off the target, passable with "
                        "a 10 mm margin")
    parser.add_argument("--prepend", type=Path, metavar="FILE", help="a scenario file whose "
                        "scenarios come first (e.g. the paper's: a training set of both)")
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse exits 2 on bad options, 0 on --help
        return int(exc.code or 0)
    problems = []
    if not 1 <= args.count <= MAX_COUNT:
        problems.append(f"--count must be from 1 to {MAX_COUNT} (got {args.count})")
    if args.seed < 0:
        problems.append(f"--seed must be 0 or more (got {args.seed})")
    try:
        plan_outputs([Wanted("OUT", args.out)], {}, args.force)
    except FuzzyDslError as exc:
        problems += [d.message for d in exc.diagnostics]
    if not problems:
        try:
            write_layouts(args.out, args.count, args.seed,
                          rules=HARD_RULES if args.hard else LayoutRules(),
                          prepend=args.prepend)
            return 0
        except FuzzyDslError as exc:
            problems += [d.message for d in exc.diagnostics]
    for p in problems:
        print(f"{parser.prog}: error: {p}", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main())
