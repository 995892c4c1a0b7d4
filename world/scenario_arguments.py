"""Command-line options of the world itself (robot, arena, start).

Shared by ``bcsr world``, ``bcsr sim`` and ``bcsr launch`` so they mean the same
everywhere.
"""

import argparse
import math

from bcsr.agents import paper
from bcsr.world.physics.arenas import ARENAS
from bcsr.world.physics.simulation import SEED_MAX, STARTS


def point(text: str) -> tuple[float, float]:
    """Parse ``X,Y`` in metres."""
    try:
        x_text, y_text = text.split(",")
        value = (float(x_text), float(y_text))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected X,Y in metres such as 1.5,0 — got {text!r}"
        ) from None
    if not all(math.isfinite(v) for v in value):
        raise argparse.ArgumentTypeError(f"coordinates must be finite, got {text!r}")
    return value


def subunit_ids(text: str) -> tuple[int, ...]:
    """Parse ``ID,ID,...`` of subunits."""
    try:
        ids = tuple(int(part) for part in text.split(",") if part.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected subunit ids such as 0,3,7 — got {text!r}"
        ) from None
    if not ids or min(ids) < 0:
        raise argparse.ArgumentTypeError(f"expected subunit ids ≥ 0, got {text!r}")
    return ids


def _number(kind: type, text: str) -> float:
    """``kind(text)``, or the argparse error that says a number was expected."""
    try:
        return kind(text)
    except ValueError:
        whole = " whole" if kind is int else ""
        raise argparse.ArgumentTypeError(
            f"expected a{whole} number, got {text!r}"
        ) from None


def positive(kind: type):  # noqa: ANN201 - returns an argparse type function
    """An argparse type for a positive int or float."""

    def parse(text: str) -> float:
        value = _number(kind, text)
        if not (math.isfinite(value) and value > 0):
            raise argparse.ArgumentTypeError(f"must be positive, got {text!r}")
        return value

    return parse


def integer_in(low: int, high: int):  # noqa: ANN201 - returns an argparse type
    """An argparse type for an integer from ``low`` to ``high``."""

    def parse(text: str) -> int:
        value = _number(int, text)
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(
                f"must be from {low} to {high}, got {text!r}"
            )
        return value

    return parse


def add_world_arguments(parser: argparse.ArgumentParser) -> None:
    """The robot and its surroundings."""
    world = parser.add_argument_group("world")
    world.add_argument(
        "--subunits",
        type=positive(int),
        default=paper.SUBUNIT_COUNT_PROTOTYPE,
        metavar="N",
        help="number of subunits, at least 6 (default: %(default)s)",
    )
    world.add_argument(
        "--arena",
        choices=tuple(ARENAS),
        default="open",
        help="surroundings (default: %(default)s)",
    )
    world.add_argument(
        "--corridor-width",
        type=positive(float),
        default=0.4,
        metavar="M",
        help="corridor width in metres (default: %(default)s)",
    )
    world.add_argument(
        "--start",
        choices=STARTS,
        default="circle",
        help="initial configuration (default: %(default)s)",
    )
    world.add_argument(
        "--start-jammed",
        action="store_true",
        help="start fully jammed (the failure test's jammed circle)",
    )
    world.add_argument(
        "--fail",
        type=subunit_ids,
        default=(),
        metavar="ID,...",
        help="subunits failed from the start",
    )
    world.add_argument(
        "--seed",
        type=integer_in(0, SEED_MAX),
        default=0,
        help="seed of the initial rotation, 0 to 2⁶² (default: %(default)s)",
    )
    world.add_argument(
        "--max-time",
        type=positive(float),
        default=300.0,
        metavar="S",
        help="simulated seconds before giving up (default: %(default)s)",
    )
