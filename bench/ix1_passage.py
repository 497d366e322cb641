"""IX-1's right-hand passage: the kinematic bound and a search that rewards passing right.

Evidence for docs/reproduction.md, section 7 (why tables bounded to [0, 120] mm/s stayed
above the paper's 374.65 mm on IX-1, and what `models/variants/best/` commands at its start).
Run by hand; writes nothing into models/:

    python bench/ix1_passage.py bound
    python bench/ix1_passage.py start MODEL.fz
    python bench/ix1_passage.py own-tables MODEL.fz FOLDER
    python bench/ix1_passage.py search MODEL.fz [--own-tables] [--all-seven] [--seed N]
        [--generations N] [--min-clearance MM] [--save OUT.fz]

`bound`: the shortest right-hand passage of IX-1 (start (0, 0) facing +y, obstacle (100, 100)
radius 15, target (300, 200)) for a robot whose centre turns on a circle of radius at least
r at the start (both wheels >= 0: r >= half the wheel base, 26.5 mm, a pivot on the right
wheel), then runs tangent to the disc of radius 35 + 15 + clearance round the obstacle,
round it and straight to the target, less the 15 mm reach tolerance.

`start`: the wheel speeds MODEL commands at IX-1's start, eqs. (18)-(19) term by term.

`own-tables`: MODEL with the sensor controllers reading their own copies of Tables I and II
(tables VR_o, VL_o, starting from the same values), written into FOLDER: not the paper's
controller, whose eqs. (16)-(19) share them.

`search`: CMA-ES (the `cma` package) over every tunable slot of MODEL on IX-1 alone, in two
phases: first the cost is where the robot is when its x passes 100 mm (low y: right of the
obstacle), then, among runs that pass right (y < 50 mm there) without collision and at least
--min-clearance from the obstacle, J (with --all-seven: the cost of
models/variants/best/settings.yaml on the seven scenarios). It prints the best, or that
no right-hand passage was found. This is not `fuzzydsl
tune`: the tune command has no term that says which side an obstacle is passed on.
`--own-tables` searches the `own-tables` variant.
"""

from __future__ import annotations

import argparse
import math
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

import fuzzydsl
from fuzzydsl.sim.runner import closed_loop_for
from fuzzydsl.sim.scenarios import load_scenarios

ROOT = Path(__file__).resolve().parents[1]
F64 = NDArray[np.float64]
START, OBSTACLE, TARGET = np.zeros(2), np.array([100.0, 100.0]), np.array([300.0, 200.0])
BODY, RADIUS, REACH, HALF_BASE = 35.0, 15.0, 15.0, 26.5


def right_passage(r: float, clearance: float) -> tuple[float, float]:
    """(J, the turn in degrees) of the shortest right-hand passage turning on radius r;
    (nan, nan) when the turn itself would come closer than `clearance` to the obstacle."""
    big = BODY + RADIUS + clearance
    centre = np.array([r, 0.0])  # turning right from heading +y about (r, 0)
    if float(np.linalg.norm(OBSTACLE - centre)) - r < big:
        return math.nan, math.nan
    for a in np.linspace(0.0, math.pi, 200001):
        p = centre + r * np.array([-math.cos(a), math.sin(a)])
        d = np.array([math.cos(math.pi / 2 - a), math.sin(math.pi / 2 - a)])
        v = OBSTACLE - p
        if d[0] * v[1] - d[1] * v[0] >= big and float(v @ d) > 0:
            break  # the heading line now touches the disc from the right
    run_in = float(v @ d)
    touch = p + run_in * d
    dist = float(np.linalg.norm(TARGET - OBSTACLE))
    leave = math.atan2(*(TARGET - OBSTACLE)[::-1]) - math.acos(big / dist)
    arrive = math.atan2(*(touch - OBSTACLE)[::-1])
    arc = (leave - arrive) % (2 * math.pi)
    length = r * a + run_in + big * arc + math.sqrt(dist**2 - big**2)
    return length - REACH, math.degrees(a)


def cmd_bound() -> None:
    print("radius (mm)  VR/VL  clearance (mm)  J (mm)  turn (deg)")
    for clearance in (0.0, 5.0):
        for r in (26.5, 40.0, 50.0, 52.0, 54.0, 56.0, 60.0):
            j, turn = right_passage(r, clearance)
            ratio = (r - HALF_BASE) / (r + HALF_BASE)
            print(f"{r:11.1f} {ratio:6.3f} {clearance:15.0f} {j:7.2f} {turn:11.1f}")


def _side(res: object, v: int) -> float:
    """The robot's y where its x first reaches 100 mm (clipped to [-50, 200])."""
    tr = res.trajectories  # type: ignore[attr-defined]
    x, y = tr.x[v, 0], tr.y[v, 0]
    i = np.nonzero(x >= 100.0)[0]
    return float(np.clip(y[i[0]] if len(i) else 200.0, -50.0, 200.0))


def own_tables(model: str, folder: Path) -> str:
    """A copy of MODEL (in `folder`, beside copies of its imports) whose `sensor`
    controller reads tables VR_o and VL_o, copies of VR and VL."""
    text = Path(model).read_text()
    start, end = text.index("table VR(d, phi)"), text.index("controller target(")
    copies = (text[start:end].replace("table VR(d, phi)", "table VR_o(d, phi)")
              .replace("table VL(d, phi)", "table VL_o(d, phi)"))
    text = text[:end] + copies + text[end:]
    sensor = text.index("controller sensor(")
    close = text.index("}", sensor)
    body = (text[sensor:close].replace("VR = table VR", "VR = table VR_o")
            .replace("VL = table VL", "VL = table VL_o"))
    text = text[:sensor] + body + text[close:]
    shutil.copytree(Path(model).parent / "rules", folder / "rules")
    out = folder / Path(model).name
    out.write_text(text)
    return str(out)


def cmd_start(model: str) -> None:
    from fuzzydsl.sim.robot import KHEPERA_II
    from fuzzydsl.sim.sensing import ObstacleField, proximity_readings, target_polar

    loaded = fuzzydsl.load(model)
    parts = fuzzydsl.compile(loaded).controllers
    slots = loaded.slots.values
    x, y, alpha = np.zeros(1), np.zeros(1), np.array([math.pi / 2])
    field = ObstacleField(np.array([[[*OBSTACLE, RADIUS]]]), np.ones((1, 1), bool),
                          np.zeros((1, 0, 4)), np.zeros((1, 0), bool))
    d_o, phi_o = proximity_readings(x, y, alpha, field, KHEPERA_II)
    d_t, phi_t = target_polar(x, y, alpha, TARGET[:1], TARGET[1:])
    target = parts["target"].evaluate(slots, d=d_t, phi=phi_t)
    sensor = parts["sensor"].evaluate(slots, d=d_o[0], phi=phi_o[0])
    i0 = sensor["I0"]
    left = parts["flc_left"].evaluate(slots, I1=i0[0:1], I2=i0[1:2], I3=i0[2:3])["I"]
    right = parts["flc_right"].evaluate(slots, I4=i0[3:4], I5=i0[4:5], I6=i0[5:6])["I"]
    back = parts["flc_back"].evaluate(slots, I7=i0[6:7], I8=i0[7:8])["I"]
    free = parts["flc_free"].evaluate(slots, I_left=left, I_right=right, I_back=back)
    k = float(slots[loaded.slots.index("khepera.k_rep")])
    rep_r, rep_l = k * float(i0 @ sensor["VL"]), k * float(i0 @ sensor["VR"])
    seen = int(np.argmin(d_o[0]))
    print(f"sensor C{seen + 1} sees the obstacle {d_o[0, seen]:.1f} mm away at "
          f"{math.degrees(phi_o[0, seen]):.1f} deg: I0 {i0[seen]:.2f}, V_R{seen + 1} "
          f"{sensor['VR'][seen]:.1f}, V_L{seen + 1} {sensor['VL'][seen]:.1f} mm/s")
    vr = float(free["ItR"][0] * target["VR"][0]) + rep_r
    vl = float(free["ItL"][0] * target["VL"][0]) + rep_l
    print(f"VR = I_tR {free['ItR'][0]:.2f} x V_tR {target['VR'][0]:.1f} + repulsion "
          f"{rep_r:.1f} = {vr:.1f} mm/s")
    print(f"VL = I_tL {free['ItL'][0]:.2f} x V_tL {target['VL'][0]:.1f} + repulsion "
          f"{rep_l:.1f} = {vl:.1f} mm/s")
    radius = HALF_BASE * (vl + vr) / (vl - vr) if vl > vr else math.inf
    print(f"VR/VL {vr / vl:.3f}: the centre turns right on a radius of {radius:.0f} mm")


def save(loaded: fuzzydsl.LoadedModel, values: F64, out: str) -> None:
    """`values` spliced into the model's files, written beside `out` as `tune -o` does."""
    from fuzzydsl.tune.splice import output_paths, tuned_texts, write_tuned

    indices = list(range(len(values)))
    texts = tuned_texts(loaded.slots, [float(v) for v in values], indices,
                        {f: loaded.sources.text(f) or "" for f in loaded.ir.files})
    targets = output_paths(loaded.path, loaded.ir.files, out)
    for target in targets.values():
        Path(target).parent.mkdir(parents=True, exist_ok=True)
    write_tuned(texts, targets)


def cmd_search(model: str, seed: int, generations: int, out: str | None = None,
               all_seven: bool = False, min_clearance: float = 5.0) -> None:
    import cma

    loaded = fuzzydsl.load(model)
    compiled = fuzzydsl.compile(loaded)
    paper = load_scenarios(ROOT / "models" / "scenarios" / "paper.yaml")
    scenarios = paper if all_seven else paper.model_copy(
        update={"scenarios": paper.scenarios[:1]})
    # The cost of models/variants/best/settings.yaml: squared excess over the shortest path
    # (the values `fuzzydsl run` prints), 0.01 per mm within 8 mm; a failure costs 10.
    shortest = np.array([363.49, 436.10, 327.74, 437.63, 433.31, 398.45, 437.63])
    run = closed_loop_for("numba")
    lo, hi = loaded.slots.lower, loaded.slots.upper
    span = np.where(hi > lo, hi - lo, 1.0)
    started = time.process_time()
    best_j, evaluations = math.inf, 0
    best_values: F64 | None = None
    z = np.clip((loaded.slots.values - lo) / span, 0.0, 1.0)
    for phase in ("side", "J"):
        es = cma.CMAEvolutionStrategy(list(z), 0.3 if phase == "side" else 0.1,
                                      {"bounds": [0, 1], "popsize": 16, "seed": seed,
                                       "verbose": -9})
        best_cost = math.inf
        for _ in range(generations):
            zs = np.array(es.ask())
            res = run(compiled, scenarios, slots=lo + zs * span, record=True)
            evaluations += len(zs)
            costs = []
            for v in range(len(zs)):
                ok = bool(res.reached[v, 0] and not res.collided[v, 0])
                side = _side(res, v)
                j = float(res.J[v, 0])
                right = ok and side < 50.0 and res.min_clearance[v, 0] >= min_clearance
                score = j
                if all_seven:
                    good = res.reached[v] & ~res.collided[v]
                    excess = (res.J[v] - shortest) / shortest
                    near = np.maximum(0.0, 8.0 - res.min_clearance[v])
                    score = float(np.where(good, excess**2 + 0.01 * near, 10.0).sum())
                if right and score < best_j:  # a right-hand passage of either phase
                    best_j, best_values = score, lo + zs[v] * span
                if phase == "side":
                    cost = side + 20.0 * float(res.collided[v, 0]) + 0.05 * min(j, 2000.0)
                    cost += 0.0 if res.reached[v, 0] else 300.0
                else:
                    cost = score if right else 2000.0 + 10.0 * side
                costs.append(cost)
            es.tell(list(zs), costs)
            i = int(np.argmin(costs))
            if costs[i] < best_cost:
                best_cost, z = costs[i], zs[i]
    what = "cost (the seven)" if all_seven else "J"
    found = f"{what} {best_j:.4g}" if best_j < math.inf else "none found"
    print(f"{model}: {evaluations} runs, the best right-hand passage of IX-1 (at least "
          f"{min_clearance:g} mm clear): {found}, {time.process_time() - started:.0f} s of CPU "
          "time")
    if out is not None and best_values is not None:
        save(loaded, best_values, out)
        print(f"wrote {out}")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    sub.add_parser("bound")
    sub.add_parser("start").add_argument("model")
    o = sub.add_parser("own-tables")
    o.add_argument("model")
    o.add_argument("folder")
    s = sub.add_parser("search")
    s.add_argument("model")
    s.add_argument("--seed", type=int, default=1)
    s.add_argument("--generations", type=int, default=80)
    s.add_argument("--own-tables", action="store_true")
    s.add_argument("--min-clearance", type=float, default=5.0, metavar="MM",
                   help="a right-hand passage must keep this clear of the obstacle (default 5)")
    s.add_argument("--all-seven", action="store_true", help="phase 2 on the seven paper "
                   "scenarios, with the cost of models/variants/best/settings.yaml")
    s.add_argument("--save", metavar="OUT.fz", help="write the shortest right-hand passage's "
                   "model here (with its imports beside it)")
    args = p.parse_args()
    if args.cmd == "bound":
        cmd_bound()
    elif args.cmd == "start":
        cmd_start(args.model)
    elif args.cmd == "own-tables":
        Path(args.folder).mkdir(parents=True, exist_ok=True)
        print(f"wrote {own_tables(args.model, Path(args.folder))}")
    elif args.own_tables:
        with tempfile.TemporaryDirectory() as tmp:
            cmd_search(own_tables(args.model, Path(tmp)), args.seed, args.generations,
                       args.save, args.all_seven, args.min_clearance)
    else:
        cmd_search(args.model, args.seed, args.generations, args.save, args.all_seven,
                   args.min_clearance)


if __name__ == "__main__":
    main()
