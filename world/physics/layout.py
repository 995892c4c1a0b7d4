"""Poses of the loop's subunits for a given bending of its hinges.

Seen from above, the membrane between two subunits is two rigid links joined by a
joint (§IV, Fig 5): each link is fixed to its subunit (a subunit's heading is fixed with
respect to the membrane) and the two meet at a hinge midway between the subunits. So
the loop is a closed polygon: subunit i is the side from hinge i to hinge i + 1, of
length 18 cm, with its centre at the side's middle. Hinge h turns the path by
``turning_rad[h]`` (positive: left). A counter-clockwise loop turns by 2π in all, and a
subunit's heading is its outward normal, the side's direction rotated by −90°.
"""

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from bcsr.world.physics.parameters import RobotParameters


@dataclass(frozen=True)
class LoopLayout:
    """World poses of every subunit and hinge, in metres and radians."""

    subunit_positions_m: NDArray[np.float64]  # (N, 2)
    subunit_headings_rad: NDArray[np.float64]  # (N,)
    hinge_positions_m: NDArray[np.float64]  # (N, 2); hinge i is before subunit i
    turning_rad: NDArray[np.float64]  # (N,), the bending each hinge was built with


def circle_turning(parameters: RobotParameters) -> NDArray[np.float64]:
    """Every hinge bent equally: the loop's natural, circular shape."""
    n = parameters.subunit_count
    return np.full(n, 2.0 * math.pi / n)


def line_turning(parameters: RobotParameters) -> NDArray[np.float64]:
    """The loop flattened into two straight back-to-back rows (Fig 9b, Fig 12a).

    Each end turns the path by π over the fewest hinges the bending limit allows,
    centred on one subunit (or hinge), the line's tip. The pattern repeats after half
    the loop, which closes the polygon for any even N.
    """
    n = parameters.subunit_count
    if n % 2:
        raise ValueError(f"a line start needs an even number of subunits, got {n}")
    hinges_per_end = math.ceil(math.pi / parameters.hinge_bend_limit_rad - 1e-9)
    half = np.zeros(n // 2)
    first = n // 4 - (hinges_per_end - 1) // 2
    half[first : first + hinges_per_end] = math.pi / hinges_per_end
    return np.concatenate([half, half])


def build_layout(
    parameters: RobotParameters,
    turning_rad: NDArray[np.float64],
    center_m: tuple[float, float] = (0.0, 0.0),
    rotation_rad: float = 0.0,
) -> LoopLayout:
    """March along the polygon, then place its subunits' centroid at ``center_m``.

    Subunit 0 heads along ``rotation_rad``; the others follow counter-clockwise.
    """
    turning = np.asarray(turning_rad, dtype=float)
    n = parameters.subunit_count
    if turning.shape != (n,):
        raise ValueError(f"need {n} hinge angles, got shape {turning.shape}")
    limit = parameters.hinge_bend_limit_rad
    if np.any(np.abs(turning) > limit + 1e-9):
        raise ValueError("a hinge is bent beyond the bending limit")
    side = parameters.subunit_spacing_m
    # Subunit i's side runs along directions[i]; subunit 0's heading is rotation_rad.
    directions = rotation_rad + math.pi / 2.0 - turning[0] + np.cumsum(turning)
    steps = side * np.stack([np.cos(directions), np.sin(directions)], axis=1)
    closure = float(np.linalg.norm(steps.sum(axis=0)))
    if closure > 1e-9:
        raise ValueError(f"hinge angles do not close the loop (gap {closure:.3g} m)")
    hinges = np.concatenate([[[0.0, 0.0]], np.cumsum(steps, axis=0)[:-1]])
    centres = hinges + steps / 2.0
    offset = np.asarray(center_m, dtype=float) - centres.mean(axis=0)
    return LoopLayout(
        subunit_positions_m=centres + offset,
        subunit_headings_rad=directions - math.pi / 2.0,
        hinge_positions_m=hinges + offset,
        turning_rad=turning,
    )
