"""What the robot perceives: the target in polar form (eqs. 2-4) and its proximity readings.

The simulator calls the split-up kernels: `field_arrays` and `sensor_arrays` once per run,
`geometry` and `bearings` once per step (the targets ride along with the obstacles), then
`readings`; `clearance` and `proximity_readings` chain them for one-off use. Every kernel
works obstacle-major, (N, B): with few obstacles per robot, reductions over a short trailing
axis cost more than the arithmetic, while over a leading axis they are elementwise minima.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from fuzzydsl.sim.kinematics import FloatArray, wrap_angle
from fuzzydsl.sim.robot import RobotSpec

BoolArray = NDArray[np.bool_]
TWO_PI = 2.0 * np.pi


@dataclass(frozen=True)
class ObstacleField:
    """Padded obstacles of a batch: discs (B, K, 3) as (cx, cy, r), walls (B, W, 4) as segments.

    Masks (B, K) and (B, W) mark the real entries; scenarios differ in obstacle count.
    """

    discs: FloatArray
    disc_mask: BoolArray
    walls: FloatArray
    wall_mask: BoolArray


@dataclass(frozen=True)
class FieldArrays:
    """An `ObstacleField` obstacle-major, and optionally the targets, for the per-step kernels.

    Points (P, B) are the targets (row 0, when given) then the disc centres (K rows); walls are
    (W, B); the obstacles are the K discs then the W walls, N = K + W rows.
    """

    px: FloatArray
    py: FloatArray
    first: int  # the row of the first disc in px, py: 1 with targets, else 0
    radius: FloatArray  # (K, B); padding holds 1 when `positive_radii`, so r / max(d, r) is defined
    positive_radii: bool  # every real disc has r > 0: the half-width needs no special cases
    wall_x0: FloatArray
    wall_y0: FloatArray
    wall_ex: FloatArray
    wall_ey: FloatArray
    wall_length_sq: FloatArray
    wall_zeros: FloatArray  # the half-width of every wall, (W, B)
    mask: BoolArray  # (N, B): real obstacles, not padding
    padded: bool  # some entry of `mask` is False

    @property
    def n_discs(self) -> int:
        """K, the number of disc rows (real or padding)."""
        return int(self.radius.shape[0])

    @property
    def n_walls(self) -> int:
        """W, the number of wall rows (real or padding)."""
        return int(self.wall_x0.shape[0])


@dataclass(frozen=True)
class SensorArrays:
    """A robot's sensor model as the per-step kernels use it."""

    axes: FloatArray  # (S,) sensor directions relative to the heading
    wrapped_axes: FloatArray  # (S,) the same in (-pi, pi]: what a sensor seeing nothing reports
    half_fov: float
    sensor_range: float
    no_detection_distance: float


class Geometry(NamedTuple):
    """The points and walls of a `FieldArrays` seen from a batch of robot centres.

    (vx, vy) and dist, (P + W, B), point from the robot centre to each target, disc centre
    and wall's nearest point; surface (N, B) is each obstacle's surface gap, gap (B,) their
    minimum, the robot's clearance (inf without obstacles).
    """

    vx: FloatArray
    vy: FloatArray
    dist: FloatArray
    surface: FloatArray
    gap: FloatArray


def field_arrays(field: ObstacleField, target: FloatArray | None = None) -> FieldArrays:
    """The field (and the (B, 2) targets) as contiguous obstacle-major arrays, computed once."""
    discs = np.moveaxis(field.discs, 1, 0)
    walls = np.moveaxis(field.walls, 1, 0)
    x0, y0 = walls[:, :, 0], walls[:, :, 1]
    ex, ey = walls[:, :, 2] - x0, walls[:, :, 3] - y0
    points = discs[:, :, :2] if target is None else np.concatenate([target[None], discs[:, :, :2]])
    disc_mask = field.disc_mask.T
    radius = discs[:, :, 2].copy()
    positive = bool((radius[disc_mask] > 0).all())
    if positive:
        radius[~disc_mask] = 1.0
    mask = np.concatenate([disc_mask, field.wall_mask.T], axis=0)
    return FieldArrays(
        px=np.ascontiguousarray(points[:, :, 0]),
        py=np.ascontiguousarray(points[:, :, 1]),
        first=0 if target is None else 1,
        radius=radius,
        positive_radii=positive,
        wall_x0=np.ascontiguousarray(x0),
        wall_y0=np.ascontiguousarray(y0),
        wall_ex=ex,
        wall_ey=ey,
        wall_length_sq=ex * ex + ey * ey,
        wall_zeros=np.zeros_like(ex),
        mask=np.ascontiguousarray(mask),
        padded=not bool(mask.all()),
    )


def sensor_arrays(robot: RobotSpec) -> SensorArrays:
    """The robot's sensor directions and limits, computed once per run."""
    axes = robot.sensor_angle_array()
    return SensorArrays(
        axes=axes,
        wrapped_axes=wrap_angle(axes),
        half_fov=robot.sensor_half_fov,
        sensor_range=robot.sensor_range,
        no_detection_distance=robot.no_detection_distance,
    )


def target_polar(
    x: FloatArray, y: FloatArray, alpha: FloatArray, tx: FloatArray, ty: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Distance d (eq. 2) and bearing phi = theta_T - alpha (eqs. 3-4) wrapped into (-pi, pi]."""
    dx, dy = tx - x, ty - y
    return np.hypot(dx, dy), bearings(dx, dy, alpha)


def bearings(vx: FloatArray, vy: FloatArray, alpha: FloatArray) -> FloatArray:
    """The direction of each vector (vx, vy) relative to the heading, in (-pi, pi]."""
    # atan2, not the arctan of eq. (4): the target may lie behind the robot.
    return wrap_angle(np.arctan2(vy, vx) - alpha)


def _wall_vectors(
    x: FloatArray, y: FloatArray, arrays: FieldArrays
) -> tuple[FloatArray, FloatArray]:
    """From each robot centre to each wall's nearest point, (W, B)."""
    ex, ey, length_sq = arrays.wall_ex, arrays.wall_ey, arrays.wall_length_sq
    px, py = x - arrays.wall_x0, y - arrays.wall_y0
    t = np.divide(px * ex + py * ey, length_sq, out=np.zeros_like(ex), where=length_sq > 0)
    t = np.clip(t, 0.0, 1.0)
    return arrays.wall_x0 + t * ex - x, arrays.wall_y0 + t * ey - y


def geometry(x: FloatArray, y: FloatArray, arrays: FieldArrays, body_radius: float) -> Geometry:
    """Vectors and distances to the targets and obstacles, surface gaps and clearance."""
    vx, vy = arrays.px - x, arrays.py - y
    if arrays.n_walls:
        wx, wy = _wall_vectors(x, y, arrays)
        vx, vy = np.concatenate([vx, wx]), np.concatenate([vy, wy])
    dist = np.hypot(vx, vy)
    surface = dist[arrays.first :] - body_radius
    # Walls have no radius: their surface is the nearest point's distance less the body's.
    surface[: arrays.n_discs] -= arrays.radius
    mask = arrays.mask if arrays.padded else True
    gap = np.minimum.reduce(surface, axis=0, where=mask, initial=np.inf)
    return Geometry(vx, vy, dist, surface, gap)


def _half_widths(geo: Geometry, arrays: FieldArrays) -> FloatArray:
    """The angular half-width of each obstacle seen from the robot centre, (N, B); 0 for walls."""
    radius = arrays.radius
    dist = geo.dist[arrays.first : arrays.first + arrays.n_discs]
    if arrays.positive_radii:
        # r / max(d, r) is r / d where d > r and exactly 1 elsewhere, inside [0, 1] already.
        half_width = np.arcsin(radius / np.maximum(dist, radius))
    else:
        ratio = np.divide(radius, dist, out=np.ones_like(radius), where=dist > radius)
        half_width = np.arcsin(np.clip(ratio, 0.0, 1.0, out=ratio), out=ratio)
    if arrays.n_walls:
        return np.concatenate([half_width, arrays.wall_zeros])
    return half_width


def _wrap_large(angle: FloatArray) -> FloatArray:
    """`wrap_angle`, bit for bit, and faster on large arrays (np.mod is the slow part).

    np.mod(a, b) for b > 0 is fmod(a, b), plus b where that is negative, with a zero
    remainder made +0 (numpy's npy_divmod); adding +0.0 is exact and turns -0 into +0.
    """
    rem = np.fmod(np.pi - angle, TWO_PI)
    rem += np.where(rem < 0.0, TWO_PI, 0.0)
    return np.subtract(np.pi, rem, out=rem)


def readings(
    geo: Geometry, bearing: FloatArray, arrays: FieldArrays, sensors: SensorArrays
) -> tuple[FloatArray, FloatArray]:
    """`proximity_readings` from the geometry and its `bearings`, each (B, n_sensors)."""
    surface = geo.surface
    batch, n_sensors = geo.gap.shape[0], sensors.axes.shape[0]
    if surface.shape[0] == 0:
        return (
            np.full((batch, n_sensors), sensors.no_detection_distance),
            np.broadcast_to(sensors.wrapped_axes, (batch, n_sensors)).copy(),
        )
    bearing = bearing[arrays.first :]
    in_range = surface <= sensors.sensor_range
    if arrays.padded:
        in_range &= arrays.mask
    # Contact reads as 0: a proximity sensor cannot report a negative gap.
    candidate = np.where(in_range, np.maximum(surface, 0.0), np.inf)
    limit = sensors.half_fov + _half_widths(geo, arrays)
    off_axis = np.abs(_wrap_large(bearing[:, :, None] - sensors.axes))
    seen = np.where(off_axis <= limit[:, :, None], candidate[:, :, None], np.inf)
    # The nearest visible obstacle per sensor, the first one on ties (np.argmin's choice);
    # seen holds no -0 or nan, so np.minimum picks the same bits as indexing at argmin.
    d, phi = seen[0], bearing[0][:, None]
    for k in range(1, seen.shape[0]):
        phi = np.where(seen[k] < d, bearing[k][:, None], phi)
        d = np.minimum(d, seen[k])
    any_seen = d < np.inf
    return (
        np.where(any_seen, d, sensors.no_detection_distance),
        np.where(any_seen, phi, sensors.wrapped_axes),
    )


def clearance(x: FloatArray, y: FloatArray, field: ObstacleField, body_radius: float) -> FloatArray:
    """Robot surface to nearest obstacle surface, (B,); inf where a robot has no obstacles."""
    return geometry(x, y, field_arrays(field), body_radius).gap


def proximity_readings(
    x: FloatArray, y: FloatArray, alpha: FloatArray, field: ObstacleField, robot: RobotSpec
) -> tuple[FloatArray, FloatArray]:
    """Per sensor the nearest visible obstacle's surface distance and bearing, each (B, n_sensors).

    A disc is visible to a sensor when its surface is within range and any part of it lies in the
    sensor's cone (seen from the robot centre); the bearing reported is that of the disc centre.
    A sensor that sees nothing reports (no_detection_distance, its own direction).
    """
    arrays = field_arrays(field)
    geo = geometry(x, y, arrays, robot.body_radius)
    return readings(geo, bearings(geo.vx, geo.vy, alpha), arrays, sensor_arrays(robot))
