"""Desired positions for the shapes of Fig 9: circle, line, C-shape and triangle.

Each outline is a closed curve whose perimeter equals the loop's length along the
membrane (N × 18 cm), so the subunits can reach it without stretching the membrane.
Desired positions are equally spaced along the outline in counter-clockwise order, the
order the subunits have around the loop; the coordinator picks the cyclic rotation of
that assignment nearest to the robot's current pose once, when the shape is commanded.
"""

import math
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

ShapeName = Literal["circle", "line", "c", "triangle"]
SHAPE_NAMES: tuple[ShapeName, ...] = ("circle", "line", "c", "triangle")

LINE_ROW_SEPARATION_M = 0.18
"""Distance between the two back-to-back rows of the line shape: one subunit spacing,
which is how far apart the rows sit when each end of the flattened loop turns through
two hinges at their 90° limit (``bcsr.world.physics.layout.line_turning``)."""

C_SHAPE_OPENING_RAD = math.radians(180.0)
"""Angle of the C-shape's mouth. The loop folds in half: one half of the circle keeps
its curvature as the C's back and the other half folds against it (Fig 4b), so the C's
outer radius stays the circle's and the subunits only have to move along their
headings."""

C_SHAPE_BAND_WIDTH_M = LINE_ROW_SEPARATION_M
"""Distance between the C's inner and outer arcs: the flattened loop, as for the
line."""

_SAMPLES_PER_RAD = 200
_SAMPLES_PER_M = 2000
"""Density of the polylines outlines are drawn with before equal-spacing resampling."""


def _arc(
    center: tuple[float, float] | NDArray[np.float64],
    radius: float,
    start_rad: float,
    end_rad: float,
) -> NDArray[np.float64]:
    """Dense points of a circular arc from start to end angle (end excluded)."""
    count = max(8, int(_SAMPLES_PER_RAD * abs(end_rad - start_rad)))
    angles = np.linspace(start_rad, end_rad, count, endpoint=False)
    return np.asarray(center) + radius * np.stack([np.cos(angles), np.sin(angles)], 1)


def _segment(
    start: NDArray[np.float64], end: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Dense points of a straight segment (end excluded)."""
    count = max(8, int(_SAMPLES_PER_M * float(np.linalg.norm(end - start))))
    s = np.linspace(0.0, 1.0, count, endpoint=False)[:, None]
    return start + s * (end - start)


def outline(name: ShapeName, perimeter_m: float) -> NDArray[np.float64]:
    """A dense closed counter-clockwise polyline of the shape, centred on the origin.

    Its perimeter is ``perimeter_m``. The band shapes (line, C) keep their band width in
    metres and take up the rest of the perimeter in length.
    """
    if perimeter_m <= 0:
        raise ValueError(f"perimeter must be positive, got {perimeter_m}")
    if name == "circle":
        points = _arc((0.0, 0.0), perimeter_m / (2.0 * math.pi), 0.0, 2.0 * math.pi)
    elif name == "triangle":
        side = perimeter_m / 3.0
        circumradius = side / math.sqrt(3.0)
        corners = [
            circumradius * np.array([math.cos(a), math.sin(a)])
            for a in (math.pi / 2.0 + k * 2.0 * math.pi / 3.0 for k in range(3))
        ]
        points = np.concatenate(
            [_segment(corners[k], corners[(k + 1) % 3]) for k in range(3)]
        )
    elif name == "line":
        # A stadium: two straight rows joined by half circles of the row separation.
        half_width = LINE_ROW_SEPARATION_M / 2.0
        straight = (perimeter_m - math.pi * LINE_ROW_SEPARATION_M) / 2.0
        if straight <= 0:
            raise ValueError(f"a loop of {perimeter_m} m is too short for a line shape")
        x = straight / 2.0
        points = np.concatenate(
            [
                _segment(np.array([-x, -half_width]), np.array([x, -half_width])),
                _arc((x, 0.0), half_width, -math.pi / 2.0, math.pi / 2.0),
                _segment(np.array([x, half_width]), np.array([-x, half_width])),
                _arc((-x, 0.0), half_width, math.pi / 2.0, 3.0 * math.pi / 2.0),
            ]
        )
    elif name == "c":
        # A band bent into an arc with its mouth toward +x, with round ends:
        # perimeter = outer arc + inner arc + two half circles = 2·R·sweep + π·band.
        half_width = C_SHAPE_BAND_WIDTH_M / 2.0
        sweep = 2.0 * math.pi - C_SHAPE_OPENING_RAD
        mid_radius = (perimeter_m - math.pi * C_SHAPE_BAND_WIDTH_M) / (2.0 * sweep)
        if mid_radius <= half_width:
            raise ValueError(f"a loop of {perimeter_m} m is too short for a C shape")
        start = C_SHAPE_OPENING_RAD / 2.0
        end = start + sweep
        end_center = mid_radius * np.array([math.cos(end), math.sin(end)])
        start_center = mid_radius * np.array([math.cos(start), math.sin(start)])
        points = np.concatenate(
            [
                _arc((0.0, 0.0), mid_radius + half_width, start, end),
                _arc(end_center, half_width, end, end + math.pi),
                _arc((0.0, 0.0), mid_radius - half_width, end, start),
                _arc(start_center, half_width, start + math.pi, start + 2.0 * math.pi),
            ]
        )
    else:
        raise ValueError(f"unknown shape {name!r}; expected one of {SHAPE_NAMES}")
    return points - _polygon_centroid(points)


def _perimeter(points: NDArray[np.float64]) -> float:
    return float(np.sum(np.linalg.norm(np.roll(points, -1, axis=0) - points, axis=1)))


def _polygon_centroid(points: NDArray[np.float64]) -> NDArray[np.float64]:
    """Area centroid of a closed polygon: the shape's centre, not its vertices' mean."""
    x, y = points[:, 0], points[:, 1]
    x_next, y_next = np.roll(x, -1), np.roll(y, -1)
    cross = x * y_next - x_next * y
    area = cross.sum() / 2.0
    return np.array(
        [
            ((x + x_next) * cross).sum() / (6.0 * area),
            ((y + y_next) * cross).sum() / (6.0 * area),
        ]
    )


def equally_spaced(points: NDArray[np.float64], count: int) -> NDArray[np.float64]:
    """``count`` points equally spaced by arc length along a closed polyline."""
    closed = np.concatenate([points, points[:1]])
    segment = np.linalg.norm(np.diff(closed, axis=0), axis=1)
    arc_length = np.concatenate([[0.0], np.cumsum(segment)])
    wanted = np.arange(count) * (arc_length[-1] / count)
    return np.stack(
        [
            np.interp(wanted, arc_length, closed[:, 0]),
            np.interp(wanted, arc_length, closed[:, 1]),
        ],
        axis=1,
    )


def shape_positions(
    name: ShapeName,
    count: int,
    spacing_m: float,
    center_m: ArrayLike = (0.0, 0.0),
    orientation_rad: float = 0.0,
) -> NDArray[np.float64]:
    """``count`` desired positions, equally spaced along the outline, CCW, shape (N, 2).

    The outline's perimeter is ``count × spacing_m``: the loop's own length.
    """
    if count < 3:
        raise ValueError(f"a shape needs at least 3 subunits, got {count}")
    base = equally_spaced(outline(name, count * spacing_m), count)
    c, s = math.cos(orientation_rad), math.sin(orientation_rad)
    rotation = np.array([[c, -s], [s, c]])
    return base @ rotation.T + np.asarray(center_m, dtype=float)


def nearest_rotation(positions_m: ArrayLike, desired_positions_m: ArrayLike) -> int:
    """The cyclic shift k minimising Σ_i ||X_i − D_(i+k) mod N||², keeping the order.

    Subunit i is then assigned ``desired[(i + k) % N]``.
    """
    positions = np.asarray(positions_m, dtype=float)
    desired = np.asarray(desired_positions_m, dtype=float)
    if positions.shape != desired.shape:
        raise ValueError(
            f"{positions.shape[0]} subunits but {desired.shape[0]} desired positions"
        )
    costs = [
        float(np.sum((positions - np.roll(desired, -k, axis=0)) ** 2))
        for k in range(len(desired))
    ]
    return int(np.argmin(costs))


def assign(desired_positions_m: ArrayLike, rotation: int) -> NDArray[np.float64]:
    """Desired positions reordered so that row i is subunit i's: D_(i+k) mod N."""
    return np.roll(np.asarray(desired_positions_m, dtype=float), -rotation, axis=0)


def shape_rms_error_m(positions_m: ArrayLike, assigned_positions_m: ArrayLike) -> float:
    """Root-mean-square distance between subunits and their assigned positions."""
    difference = np.asarray(positions_m, float) - np.asarray(
        assigned_positions_m, float
    )
    return float(np.sqrt(np.mean(np.sum(difference**2, axis=1))))


def fit_shape(
    positions_m: ArrayLike,
    name: ShapeName,
    spacing_m: float,
    center_m: ArrayLike | None = None,
) -> NDArray[np.float64]:
    """Each subunit's desired position for ``name``, fitted to the current pose.

    The outline is centred on ``center_m`` (default: the subunits' centroid). Among all
    cyclic rotations of the assignment, and all turns of the outline about its centre,
    this takes the one nearest the current positions (least squares; for a given
    rotation the best turn has a closed form, as in the Kabsch method). Subunits can
    only move along their headings, so a shape placed without this fit would leave them
    errors they cannot remove.

    Returns an (N, 2) array whose row i is subunit i's desired position.
    """
    positions = np.asarray(positions_m, dtype=float)
    count = len(positions)
    center = positions.mean(axis=0) if center_m is None else np.asarray(center_m, float)
    base = shape_positions(name, count, spacing_m)  # centred on the origin
    relative = positions - center
    best_cost, best = math.inf, base
    for shift in range(count):
        desired = np.roll(base, -shift, axis=0)
        dot = float(np.sum(desired * relative))
        cross = float(
            np.sum(desired[:, 0] * relative[:, 1] - desired[:, 1] * relative[:, 0])
        )
        turn = math.atan2(cross, dot)
        c, s = math.cos(turn), math.sin(turn)
        turned = desired @ np.array([[c, s], [-s, c]])
        cost = float(np.sum((turned - relative) ** 2))
        if cost < best_cost:
            best_cost, best = cost, turned
    return best + center
