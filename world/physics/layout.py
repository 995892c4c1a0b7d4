"""Poses of the loop's subunits and membrane links for a given bending of its spans.

Seen from above, subunit i carries the membrane across its own mount, a straight piece
centred on it whose direction is the subunit's heading rotated by +90°. Between two
mounts the membrane is ``membrane_links_per_span`` rigid links, joined to each other and
to the mounts by joints (§IV models a span as two links and one joint; the default is
finer, see ``RobotParameters.membrane_links_per_span``). Span i, the one before subunit
i, turns the path by ``turning_rad[i]`` (positive: left), shared equally by its joints.
A counter-clockwise loop turns by 2π in all.
"""

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from bcsr.world.physics.parameters import RobotParameters


@dataclass(frozen=True)
class LoopLayout:
    """World poses of every subunit and membrane link, in metres and radians.

    A body's angle is the direction of its membrane piece rotated by −90°: for a
    subunit that is its heading. Angles run on continuously around the loop (the
    links before subunit 0 continue from subunit N − 1), so neighbours' angles differ
    by their joint's bending plus whole turns only where the loop closes.
    """

    subunit_positions_m: NDArray[np.float64]  # (N, 2)
    subunit_headings_rad: NDArray[np.float64]  # (N,)
    link_positions_m: NDArray[np.float64]  # (N, K, 2): span i's links, before subunit i
    link_angles_rad: NDArray[np.float64]  # (N, K)
    turning_rad: NDArray[np.float64]  # (N,), the bending each span was built with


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
    """March along the membrane, then place its subunits' centroid at ``center_m``.

    Subunit 0 heads along ``rotation_rad``; the others follow counter-clockwise.
    """
    turning = np.asarray(turning_rad, dtype=float)
    n = parameters.subunit_count
    if turning.shape != (n,):
        raise ValueError(f"need {n} span angles, got shape {turning.shape}")
    limit = parameters.hinge_bend_limit_rad
    if np.any(np.abs(turning) > limit + 1e-9):
        raise ValueError("a span is bent beyond the bending limit")
    links = int(parameters.membrane_links_per_span)
    mount = parameters.subunit_mount_length_m
    link = parameters.membrane_link_length_m
    # Subunit i's mount runs along directions[i]; subunit 0's heading is rotation_rad.
    directions = rotation_rad + math.pi / 2.0 - turning[0] + np.cumsum(turning)
    # Span i starts along the previous mount's direction (continuous: span 0 continues
    # from subunit N − 1) and each of its joints turns it by an equal share.
    before = np.concatenate([[directions[-1] - 2.0 * math.pi], directions[:-1]])
    share = turning / (links + 1)
    link_directions = before[:, None] + share[:, None] * np.arange(1, links + 1)
    link_steps = link * np.exp(1j * link_directions)  # (N, K), as x + iy
    steps = (
        mount / 2.0 * np.exp(1j * before)
        + link_steps.sum(axis=1)
        + mount / 2.0 * np.exp(1j * directions)
    )  # steps[i]: from subunit i − 1's centre to subunit i's
    closure = abs(steps.sum())
    if closure > 1e-9:
        raise ValueError(f"span angles do not close the loop (gap {closure:.3g} m)")
    centres = np.concatenate([[0.0], np.cumsum(steps[1:])])
    previous = np.roll(centres, 1)
    link_centres = (
        previous[:, None]
        + mount / 2.0 * np.exp(1j * before)[:, None]
        + np.cumsum(link_steps, axis=1)
        - link_steps / 2.0
    )
    offset = complex(*center_m) - centres.mean()
    centres = centres + offset
    link_centres = link_centres + offset
    return LoopLayout(
        subunit_positions_m=np.stack([centres.real, centres.imag], axis=1),
        subunit_headings_rad=directions - math.pi / 2.0,
        link_positions_m=np.stack([link_centres.real, link_centres.imag], axis=2),
        link_angles_rad=link_directions - math.pi / 2.0,
        turning_rad=turning,
    )
