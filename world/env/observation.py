"""What one subunit can know, as the PettingZoo env's local observation.

Everything here is something a real subunit has: its own pose and its neighbours' from
the overhead tracker's frame (``agents.protocol.StateFrame``), the world clock, the jam
level, and the coordinator's broadcast goal. Its velocity is the change of its tracked
position over the last control period, as a subunit would estimate it from two frames,
so the env gives the same observation in-process and over the bus. Vectors are in the
subunit's own frame: forward along its heading, left across it.
"""

import functools
import math

import numpy as np
from numpy.typing import NDArray

from bcsr.agents.alignment import LIFTER_BEHAVIOURS, LifterBehaviour
from bcsr.agents.policy import Goal, TrackingGoal, target_direction_rad

FIELDS = (
    "relative_heading_rad",
    "target_distance_m",
    "velocity_forward_mps",
    "velocity_left_mps",
    "previous_neighbour_forward_m",
    "previous_neighbour_left_m",
    "next_neighbour_forward_m",
    "next_neighbour_left_m",
    "jam_level",
    "desired_forward_m",
    "desired_left_m",
    "time_s",
    "lifters_vibrate",
    "lifters_align",
    "lifters_rock",
    "goal_received",
    "jam_commanded",
    "shape_task",
)
"""The observation vector's entries, in order.

- ``relative_heading_rad``: x_i = θ_i − α wrapped to [−π, π), α the direction from the
  robot's centre of geometry to the target (Fig 3b); for shapes, to the shape's centre.
- ``target_distance_m``: from the subunit to the target (shapes: the shape's centre).
- ``velocity_*``: the subunit's displacement over the last control period divided by
  the period, in its own frame (0 at reset).
- ``previous_neighbour_*``, ``next_neighbour_*``: ring neighbours i − 1 and i + 1,
  relative to the subunit, in its own frame.
- ``jam_level``: the membrane's jam level, 0 soft to 1 jammed.
- ``desired_*``: shapes only, the offset to the subunit's desired position in its own
  frame (its forward part is eq (9)'s c_i); 0 for tracking.
- ``time_s``: the world clock (the 0.2 Hz corridor rocking runs on it).
- ``lifters_*``: the broadcast Algorithm 1 mode, what lifters do (one-hot; all 0 before
  the first goal and for shapes).
- ``goal_received``: 1 once the coordinator's first goal has arrived (it is computed
  from the previous frame, so there is none at reset).
- ``jam_commanded``: the broadcast pump switch.
- ``shape_task``: 1 for a shape task, 0 for tracking.
"""

INDEX = {name: index for index, name in enumerate(FIELDS)}
"""The position of each entry of ``FIELDS``."""

_VECTORS = (
    ("velocity", "_mps"),
    ("previous_neighbour", "_m"),
    ("next_neighbour", "_m"),
    ("desired", "_m"),
)

_INF = math.inf
_BOUNDS = {
    "relative_heading_rad": (-math.pi, math.pi),
    "target_distance_m": (0.0, _INF),
    "jam_level": (0.0, 1.0),
    "time_s": (0.0, _INF),
    "lifters_vibrate": (0.0, 1.0),
    "lifters_align": (0.0, 1.0),
    "lifters_rock": (0.0, 1.0),
    "goal_received": (0.0, 1.0),
    "jam_commanded": (0.0, 1.0),
    "shape_task": (0.0, 1.0),
}
LOW = np.array([_BOUNDS.get(name, (-_INF, _INF))[0] for name in FIELDS])
HIGH = np.array([_BOUNDS.get(name, (-_INF, _INF))[1] for name in FIELDS])
"""Bounds of each entry (unbounded where physics sets none)."""

_VECTOR_COLUMNS_SHAPE = (
    [INDEX[f"{name}_forward{unit}"] for name, unit in _VECTORS],
    [INDEX[f"{name}_left{unit}"] for name, unit in _VECTORS],
)
_VECTOR_COLUMNS = tuple(columns[:3] for columns in _VECTOR_COLUMNS_SHAPE)
"""Where each vector's forward and left parts go; tracking has no desired offset."""
_LIFTER_COLUMNS = {
    behaviour: INDEX[f"lifters_{behaviour}"] for behaviour in LIFTER_BEHAVIOURS
}


def _own_frame(
    dx: NDArray[np.float64],
    dy: NDArray[np.float64],
    cos: NDArray[np.float64],
    sin: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """World-frame vectors (dx, dy) as (forward, left) in each subunit's frame.

    Forward is computed as ``bcsr.agents.shape_control.heading_projection_m`` computes
    c_i, term for term, so a policy reading it decides exactly as the shape law would.
    """
    return dx * cos + dy * sin, dy * cos - dx * sin


@functools.cache
def _ring_neighbours(count: int) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """Each subunit's ring neighbours i − 1 and i + 1 (the loop closes)."""
    ids = np.arange(count)
    return (ids - 1) % count, (ids + 1) % count


def local_observations(
    positions_m: NDArray[np.float64],
    headings_rad: NDArray[np.float64],
    previous_positions_m: NDArray[np.float64],
    period_s: float,
    jam_level: float,
    time_s: float,
    target_m: tuple[float, float],
    goal: Goal | None,
    desired_positions_m: NDArray[np.float64] | None,
) -> NDArray[np.float64]:
    """Every subunit's observation, one row each (N, len(FIELDS)).

    ``target_m``: the tracking target, or the shape's centre. ``goal``: the broadcast
    goal the subunits act on now (None before the first). ``desired_positions_m``: the
    shape's assignment, None for tracking.
    """
    count = len(positions_m)
    # What every subunit hears alike, set once and copied to every row.
    shared = np.zeros(len(FIELDS))
    shared[INDEX["jam_level"]] = jam_level
    shared[INDEX["time_s"]] = time_s
    if desired_positions_m is not None:
        shared[INDEX["shape_task"]] = 1.0
    if goal is not None:
        shared[INDEX["goal_received"]] = 1.0
        shared[INDEX["jam_commanded"]] = float(goal.jam)
        if isinstance(goal, TrackingGoal):
            shared[_LIFTER_COLUMNS[goal.lifters]] = 1.0
    observations = np.empty((count, len(FIELDS)))
    observations[:] = shared
    x, y = positions_m[:, 0], positions_m[:, 1]
    cos, sin = np.cos(headings_rad), np.sin(headings_rad)
    centre = (positions_m.sum(axis=0) / count).tolist()
    alpha = target_direction_rad(centre, target_m)
    relative = headings_rad - alpha
    observations[:, 0] = (relative + math.pi) % (2.0 * math.pi) - math.pi
    observations[:, 1] = np.hypot(target_m[0] - x, target_m[1] - y)
    # Every vector a subunit sees, turned into its own frame in one go: its
    # velocity, its two neighbours' offsets and (shapes) its desired position's.
    vectors = np.empty((3 if desired_positions_m is None else 4, count, 2))
    np.subtract(positions_m, previous_positions_m, out=vectors[0])
    vectors[0] /= period_s
    previous, following = _ring_neighbours(count)
    np.subtract(positions_m[previous], positions_m, out=vectors[1])
    np.subtract(positions_m[following], positions_m, out=vectors[2])
    columns = _VECTOR_COLUMNS
    if desired_positions_m is not None:
        np.subtract(desired_positions_m, positions_m, out=vectors[3])
        columns = _VECTOR_COLUMNS_SHAPE
    forward, left = _own_frame(vectors[..., 0], vectors[..., 1], cos, sin)
    observations[:, columns[0]] = forward.T
    observations[:, columns[1]] = left.T
    return observations


def lifters_of(observation: NDArray[np.float64]) -> LifterBehaviour | None:
    """The broadcast lifter behaviour in one observation, None if there is none."""
    for behaviour, column in _LIFTER_COLUMNS.items():
        if observation[column] == 1.0:
            return behaviour
    return None
