"""The whole closed loop in one compiled kernel: sensing, the model, integration, stop rules.

`run_scenarios_numba` is `fuzzydsl.sim.runner.run_scenarios` with the simulation in numba:
each robot runs from start to stop inside one kernel call (robots spread over threads) and
never returns to Python.
The kernel follows `fuzzydsl.sim` operation by operation (the same formulas, the same order,
`np.mod`'s and `np.sinc`'s exact definitions), so flags and J agree with the NumPy simulator.

Differences, by design: `progress` is called once, at the end; a non-finite wheel speed is
reported (ValueError) for a robot that is still moving (NumPy also checks stopped robots).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from ..backends.numba.cache import load_source
from ..backends.numba.codegen import HEADER, controller_function, func_name, graph_body, helpers
from ..backends.numba.kernels import graph_slot_row, own_slot_row, run_parallel, slot_rows
from ..backends.systems import GraphPlan
from ..compiler.plan import ControllerPlan
from .closed_loop import (
    SimResult,
    Trajectories,
    mean_change,
    record_stride,
    step_and_horizon,
)
from .kinematics import wrap_angle
from .model_policy import RobotInterface, interface_of, robot_for
from .robot import KHEPERA_II, RobotSpec
from .scenario_arrays import scenario_arrays
from .scenarios import ScenarioSet

if TYPE_CHECKING:  # for annotations only
    from ..compiled import CompiledModel

F64 = NDArray[np.float64]

SIM_HELPERS = '''
@njit(cache=True, error_model="numpy")
def _np_mod(a, b):
    """np.mod on floats (npy_divmod): the sign of the divisor."""
    mod = np.fmod(a, b)  # exact in any correct implementation
    if mod != 0.0:
        if (b < 0.0) != (mod < 0.0):
            mod += b
    else:
        mod = math.copysign(0.0, b)
    return mod


@njit(cache=True, error_model="numpy")
def _wrap(a):
    """kinematics.wrap_angle: into (-pi, pi]."""
    u = np.pi - a
    # fmod(u, 2 pi) is u itself for |u| < 2 pi, so np.mod is u, or u + 2 pi where u < 0:
    # the same operations npy_divmod performs, without the libm call.
    if 0.0 <= u < 2.0 * np.pi:
        return np.pi - u
    if -2.0 * np.pi < u < 0.0:
        return np.pi - (u + 2.0 * np.pi)
    if 2.0 * np.pi <= u < 4.0 * np.pi:  # fmod is u - 2 pi, exact by Sterbenz's lemma
        return np.pi - (u - 2.0 * np.pi)
    return np.pi - _np_mod(u, 2.0 * np.pi)


@njit(cache=True, error_model="numpy")
def _sinc(u):
    """np.sinc: sin(pi u) / (pi u), with pi u == 0 replaced by eps."""
    y = np.pi * u
    if y == 0.0:
        y = 2.220446049250313e-16
    return math.sin(y) / y


@njit(cache=True, error_model="numpy", inline="always")
def _geometry(x, y, discs, dmask, walls, wmask, body_r, srange, geo):
    """Per obstacle (discs, then walls) into geo: surface distance, direction (atan2, not
    yet relative to the heading), angular half-width, mask. Depends on the position only,
    so the pass after a move serves both the stop rules and the next step's sensing.
    Direction and half-width only matter to a sensor in range: elsewhere they stay NaN."""
    k = 0
    for i in range(discs.shape[0]):
        dx = discs[i, 0] - x
        dy = discs[i, 1] - y
        radius = discs[i, 2]
        cd = math.hypot(dx, dy)
        surface = cd - body_r - radius
        geo[k, 0] = surface
        geo[k, 3] = 1.0 if dmask[i] else 0.0
        geo[k, 1] = math.nan
        geo[k, 2] = math.nan
        if dmask[i] and surface <= srange:
            geo[k, 1] = math.atan2(dy, dx)
            ratio = radius / cd if cd > radius else 1.0
            geo[k, 2] = math.asin(_clamp(ratio, 0.0, 1.0))
        k += 1
    for i in range(walls.shape[0]):
        x0 = walls[i, 0]
        y0 = walls[i, 1]
        ex = walls[i, 2] - x0
        ey = walls[i, 3] - y0
        px = x - x0
        py = y - y0
        length_sq = ex * ex + ey * ey
        t = (px * ex + py * ey) / length_sq if length_sq > 0.0 else 0.0
        t = _clamp(t, 0.0, 1.0)
        qx = x0 + t * ex - x
        qy = y0 + t * ey - y
        surface = math.hypot(qx, qy) - body_r
        geo[k, 0] = surface
        geo[k, 1] = math.atan2(qy, qx) if wmask[i] and surface <= srange else math.nan
        geo[k, 2] = 0.0
        geo[k, 3] = 1.0 if wmask[i] else 0.0
        k += 1


@njit(cache=True, error_model="numpy", inline="always")
def _clearance(geo):
    """sensing.clearance from the obstacle geometry: inf without obstacles."""
    best = math.inf
    for k in range(geo.shape[0]):
        if geo[k, 3] != 0.0 and geo[k, 0] < best:
            best = geo[k, 0]
    return best


@njit(cache=True, error_model="numpy", inline="always")
def _readings(geo, alpha, axes, wrapped_axes, half_fov, srange, no_det, d_o, phi_o):
    """sensing.proximity_readings for one robot: the nearest visible obstacle per sensor."""
    for k in range(geo.shape[0]):
        if geo[k, 3] != 0.0 and geo[k, 0] <= srange:
            geo[k, 4] = _wrap(geo[k, 1] - alpha)  # sensing.bearings
    for s in range(axes.shape[0]):
        best = math.inf
        bphi = 0.0
        for k in range(geo.shape[0]):
            surface = geo[k, 0]
            if geo[k, 3] == 0.0 or not surface <= srange:
                continue
            off = abs(_wrap(geo[k, 4] - axes[s]))
            if off <= half_fov + geo[k, 2]:
                seen = _fmax(surface, 0.0)
                if seen < best:
                    best = seen
                    bphi = geo[k, 4]
        if best < math.inf:
            d_o[s] = best
            phi_o[s] = bphi
        else:
            d_o[s] = no_det
            phi_o[s] = wrapped_axes[s]
'''

KERNEL = '''
@njit(cache=True, nogil=True, error_model="numpy")
def simulate(lo, hi, start, heading, target, discs, dmask, walls, wmask, member, sl,
             axes, wrapped_axes, body_r, wheel_base, vmax, half_fov, srange, no_det, tol, dt,
             n_steps, record, stride, poses, reached, collided, timed_out, path_out, steps_out,
             gap_out, change_out, bad):
    """Robots lo..hi-1, each from its start until it reaches, collides, times out."""
    n_sens = axes.shape[0]
    # Scratch of one robot, private to this call: robots of one batch run on several
    # threads, and per-step writes to neighbouring elements would bounce cache lines.
    g = np.empty((discs.shape[1] + walls.shape[1], 5))
    mo = np.empty(MEMO_WIDTH)
    obs_d_t = np.empty(1)
    obs_phi_t = np.empty(1)
    obs_d_o = np.empty((1, n_sens))
    obs_phi_o = np.empty((1, n_sens))
    d_o = obs_d_o[0]
    phi_o = obs_phi_o[0]
    near_d_o = np.empty(1)
    near_phi_o = np.empty(1)
    for b in range(lo, hi):
        r = member[b]
        x = start[b, 0]
        y = start[b, 1]
        alpha = heading[b]
        tx = target[b, 0]
        ty = target[b, 1]
        mo[:] = math.nan  # nothing remembered: the first step calls every controller
        # Views taken once per robot: each view costs an atomic reference count.
        disc_b = discs[b]
        dmask_b = dmask[b]
        wall_b = walls[b]
        wmask_b = wmask[b]
        _geometry(x, y, disc_b, dmask_b, wall_b, wmask_b, body_r, srange, g)
        min_gap = _clearance(g)
        col = min_gap < 0.0
        d_t = math.hypot(tx - x, ty - y)  # carried to the next step: one hypot per step
        rea = (not col) and d_t <= tol
        active = not (col or rea)
        path = 0.0
        change = 0.0
        last_vr = 0.0
        last_vl = 0.0
        step = 0
        stop = 0
        if record:
            poses[b, 0, 0] = x
            poses[b, 0, 1] = y
            poses[b, 0, 2] = alpha
        while active and step < n_steps:
            obs_d_t[0] = d_t
            obs_phi_t[0] = _wrap(math.atan2(ty - y, tx - x) - alpha)
            _readings(g, alpha, axes, wrapped_axes, half_fov, srange, no_det, d_o, phi_o)
            k_near = 0
            for s in range(1, n_sens):
                if d_o[s] < d_o[k_near]:
                    k_near = s
            near_d_o[0] = d_o[k_near]
            near_phi_o[0] = phi_o[k_near]
            vr, vl = policy({policy_args}, 0, sl, r, mo)
            if not (math.isfinite(vr) and math.isfinite(vl)):
                bad[b] = True
                break
            vr = _clamp(vr, -vmax, vmax)
            vl = _clamp(vl, -vmax, vmax)
            if step:  # as the NumPy loop: from the second command on
                d_r = vr - last_vr
                d_l = vl - last_vl
                change += d_r * d_r + d_l * d_l
            last_vr = vr
            last_vl = vl
            v = 0.5 * (vr + vl)
            omega = (vr - vl) / wheel_base
            half_turn = 0.5 * omega * dt
            chord = v * dt * _sinc(half_turn / np.pi)
            mid = alpha + half_turn
            x = x + chord * math.cos(mid)
            y = y + chord * math.sin(mid)
            alpha = _wrap(alpha + 2.0 * half_turn)
            path += abs(0.5 * (vr + vl)) * dt
            step += 1
            _geometry(x, y, disc_b, dmask_b, wall_b, wmask_b, body_r, srange, g)
            gap = _clearance(g)
            min_gap = _fmin(min_gap, gap)
            hit = gap < 0.0
            d_t = math.hypot(tx - x, ty - y)
            arrived = (not hit) and d_t <= tol
            if hit or arrived:
                col = col or hit
                rea = rea or arrived
                stop = step
                active = False
            if record and step % stride == 0:
                poses[b, step // stride, 0] = x
                poses[b, step // stride, 1] = y
                poses[b, step // stride, 2] = alpha
        if record:  # the last column: the pose the robot stopped at
            poses[b, -1, 0] = x
            poses[b, -1, 1] = y
            poses[b, -1, 2] = alpha
        timed_out[b] = active
        reached[b] = rea
        collided[b] = col
        path_out[b] = path
        steps_out[b] = step if active else stop
        gap_out[b] = min_gap
        change_out[b] = change

'''


def _policy_source(main: ControllerPlan | GraphPlan,
                   iface: RobotInterface) -> tuple[str, str, int]:
    """The scalar policy function (VR, VL), the kernel arguments that feed its inputs and
    the width of its memo row."""
    feeds = {iface.d_t: "obs_d_t", iface.phi_t: "obs_phi_t"}
    if iface.d_o is not None and iface.phi_o is not None:
        feeds[iface.d_o] = "obs_d_o" if iface.per_sensor else "near_d_o"
        feeds[iface.phi_o] = "obs_phi_o" if iface.per_sensor else "near_phi_o"
    if isinstance(main, GraphPlan):
        names = [i.name for i in main.inputs]
        gb = graph_body(main, ("VR", "VL"), memo=True)
        body, outs, width = gb.lines, gb.outputs, gb.memo_width
        ret = f"({outs['VR']}, {outs['VL']})"
    else:
        names = list(main.inputs)
        o = ", ".join(f"y_{k}" for k in range(len(main.outputs)))
        args = ", ".join(f"in_{nm}[n]" for nm in names)
        body = [f"{o}, = {func_name(main)}({args}, sl, r)"]
        width = 0
        ret = f"(y_{main.outputs.index('VR')}, y_{main.outputs.index('VL')})"
    params = ", ".join([*(f"in_{nm}" for nm in names), "n", "sl", "r", "mo"])
    lines = "\n".join(f"    {ln}" for ln in body)
    src = (f'@njit(cache=True, error_model="numpy", inline="always")\ndef policy({params}):\n'
           f'    """The model\'s wheel speeds (VR, VL) for robot n with slot row sl[r]."""\n'
           f"{lines}\n    return {ret}\n")
    return src, ", ".join(feeds[nm] for nm in names), width


def _plans(main: ControllerPlan | GraphPlan) -> list[ControllerPlan]:
    return list(main.controllers.values()) if isinstance(main, GraphPlan) else [main]


def simulation_source(main: ControllerPlan | GraphPlan, iface: RobotInterface) -> str:
    """The generated module of a model's closed loop (entry point: `simulate`)."""
    policy, feeds, width = _policy_source(main, iface)
    funcs = [controller_function(p) for p in _plans(main)]
    kernel = KERNEL.format(policy_args=feeds)
    return "\n".join([HEADER.format(what=": closed loop"), f"MEMO_WIDTH = {width}\n", helpers(),
                      SIM_HELPERS, *funcs, policy, kernel])


def _main_plan(compiled: CompiledModel) -> ControllerPlan | GraphPlan:
    main = compiled.main_evaluator()
    return main if isinstance(main, GraphPlan) else main.plan


def run_scenarios_numba(compiled: CompiledModel, scenarios: ScenarioSet, *,
                        slots: F64 | None = None, dt: float | None = None,
                        t_max: float | None = None, record: bool = True,
                        robot: RobotSpec = KHEPERA_II,
                        progress: Callable[[int, int], None] | None = None) -> SimResult:
    """`sim.runner.run_scenarios` with the whole loop compiled."""
    iface = interface_of(compiled)
    robot = robot_for(iface, robot)
    main = _main_plan(compiled)
    module = load_source(simulation_source(main, iface))
    items = scenarios.scenarios
    dt, t_max, n_steps = step_and_horizon(scenarios, dt, t_max)
    n_variants = 1
    if slots is not None and np.asarray(slots).ndim == 2:
        n_variants = int(np.asarray(slots).shape[0])
    n_scen = len(items)
    batch = n_variants * n_scen
    lay = scenario_arrays(items, n_variants)

    own = graph_slot_row(main) if isinstance(main, GraphPlan) else own_slot_row(main)
    rows, _ = slot_rows(slots, n_variants, own)
    # Robot b = v * n_scen + s runs variant v, as sim.model_policy repeats the slot rows.
    member = (np.arange(batch, dtype=np.int64) // n_scen if rows.shape[0] > 1
              else np.zeros(batch, dtype=np.int64))
    axes = robot.sensor_angle_array()
    stride = record_stride(n_steps)
    poses = np.zeros((batch, n_steps // stride + 2 if record else 1, 3))
    reached = np.zeros(batch, dtype=np.bool_)
    collided = np.zeros(batch, dtype=np.bool_)
    timed_out = np.zeros(batch, dtype=np.bool_)
    bad = np.zeros(batch, dtype=np.bool_)
    path = np.zeros(batch)
    steps = np.zeros(batch, dtype=np.int64)
    gap = np.zeros(batch)
    change = np.zeros(batch)
    run_parallel(module.simulate, batch, (
        np.ascontiguousarray(lay.start), np.ascontiguousarray(lay.heading),
        np.ascontiguousarray(lay.target), np.ascontiguousarray(lay.field.discs),
        np.ascontiguousarray(lay.field.disc_mask), np.ascontiguousarray(lay.field.walls),
        np.ascontiguousarray(lay.field.wall_mask), member, rows,
        axes, wrap_angle(axes), robot.body_radius, robot.wheel_base,
        robot.max_wheel_speed, robot.sensor_half_fov, robot.sensor_range,
        robot.no_detection_distance, robot.reach_tolerance, float(dt), n_steps, record,
        stride, poses, reached, collided, timed_out, path, steps, gap, change, bad), grain=1)
    if bad.any():
        raise ValueError("policy returned a non-finite wheel speed")
    # The NumPy loop runs until the last robot stops; so many steps are recorded for all.
    last = int(steps.max(initial=0))
    if progress is not None:
        progress(last, n_steps)
    shape = (n_variants, n_scen)
    trajectories = None
    if record:
        # The steps the NumPy loop records: every stride-th, and the last one.
        posed = np.arange(0, last + 1, stride)
        if posed[-1] != last:
            posed = np.append(posed, last)
        # Frozen after the stop: a step past a robot's stop reads its last column.
        idx = np.where(posed[None, :] <= steps[:, None], posed[None, :] // stride,
                       poses.shape[1] - 1)
        idx = np.where(posed[None, :] % stride == 0, idx, poses.shape[1] - 1)
        frozen = np.take_along_axis(poses, idx[:, :, None], axis=1)
        count = posed.size
        trajectories = Trajectories(
            t=posed.astype(np.float64) * float(dt),
            x=frozen[:, :, 0].reshape(*shape, count),
            y=frozen[:, :, 1].reshape(*shape, count),
            alpha=frozen[:, :, 2].reshape(*shape, count),
        )
    return SimResult(
        names=tuple(s.name for s in items),
        reached=reached.reshape(shape), collided=collided.reshape(shape),
        timed_out=timed_out.reshape(shape), J=path.reshape(shape),
        time=(steps.astype(np.float64) * float(dt)).reshape(shape),
        min_clearance=gap.reshape(shape), trajectories=trajectories, dt=dt, t_max=t_max,
        wheel_change=mean_change(change, steps).reshape(shape))
