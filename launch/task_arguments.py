"""Task options (what the coordinator does) and the checked scenario they make.

Shared by ``bcsr sim``, ``bcsr coordinator`` and ``bcsr launch``.
"""

import argparse

from bcsr.agents import paper
from bcsr.world.coordinator.shapes import SHAPE_NAMES
from bcsr.agents.tracking import TRACKING_COSTS
from bcsr.world.scenario_arguments import add_world_arguments, point, positive
from bcsr.world.scenario import ScenarioOptions


def add_task_arguments(parser: argparse.ArgumentParser) -> None:
    """What the robot is asked to do."""
    task = parser.add_argument_group("task")
    task.add_argument(
        "--target",
        type=point,
        metavar="X,Y",
        help="target position in metres (default: the arena's, 1.5,0 on "
        "the open floor); for --shape, the shape's centre",
    )
    task.add_argument(
        "--align",
        action="store_true",
        help="lifters drive forward while NA < NA_desired (Algorithm 1)",
    )
    task.add_argument(
        "--jam", action="store_true", help="jam once NA ≥ NA_desired (Algorithm 1)"
    )
    task.add_argument(
        "--rock",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="lifters rock at 0.2 Hz (default: on in a corridor only)",
    )
    task.add_argument(
        "--na-desired",
        type=positive(float),
        default=paper.NORMALISED_ALIGNMENT_DESIRED_SIMULATION,
        metavar="NA",
        help="NA_desired of Algorithm 1 (default: %(default)s, the paper's simulation)",
    )
    task.add_argument(
        "--cost",
        choices=TRACKING_COSTS,
        default="linearised",
        help="role rule: eq (5) linearised (default) or eq (4) exact",
    )
    task.add_argument(
        "--shape", choices=SHAPE_NAMES, help="form a shape instead of tracking a target"
    )


def add_scenario_arguments(parser: argparse.ArgumentParser) -> None:
    """World and task options together."""
    add_world_arguments(parser)
    add_task_arguments(parser)


def scenario_from_arguments(arguments: argparse.Namespace) -> ScenarioOptions:
    """The checked ScenarioOptions; raises ValueError naming what is wrong."""
    return ScenarioOptions(
        subunits=arguments.subunits,
        target_m=arguments.target,
        align=arguments.align,
        jam=arguments.jam,
        rock=arguments.rock,
        arena=arguments.arena,
        corridor_width_m=arguments.corridor_width,
        shape=arguments.shape,
        failed=arguments.fail,
        seed=arguments.seed,
        start=arguments.start,
        start_jammed=arguments.start_jammed,
        cost=arguments.cost,
        alignment_desired=arguments.na_desired,
        max_time_s=arguments.max_time,
    )
