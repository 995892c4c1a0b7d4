"""Arenas: what surrounds the robot, one small module each, loaded by name.

The physics core (``bcsr.world.physics.simulation``) never knows which experiment runs;
an arena adds its static and moving scenery to the space, says where the robot starts
and where the default target is, and reads out its instruments (a load cell, a plate's
force).
"""

import functools
from collections.abc import Callable
from typing import Any

from bcsr.world.physics.arenas.base import Arena
from bcsr.world.physics.arenas.compression import CompressionPlates
from bcsr.world.physics.arenas.corridor import Corridor
from bcsr.world.physics.arenas.load_cell import LoadCell
from bcsr.world.physics.arenas.open_floor import OpenFloor

ARENAS: dict[str, Callable[..., Arena]] = {
    "open": OpenFloor,
    "corridor": Corridor,
    "cube": functools.partial(LoadCell, object_shape="cube"),
    "cylinder": functools.partial(LoadCell, object_shape="cylinder"),
    "plates": CompressionPlates,
}
"""Arena names as the command line and the env accept them."""


def make_arena(name: str, **options: Any) -> Arena:
    """Build the arena called ``name``; an option it does not take is an error."""
    try:
        factory = ARENAS[name]
    except KeyError:
        raise ValueError(
            f"unknown arena {name!r}; expected one of {', '.join(ARENAS)}"
        ) from None
    try:
        return factory(**options)
    except TypeError as error:
        raise ValueError(f"arena {name!r}: {error}") from None


def scenario_options_of(name: str) -> dict[str, str]:
    """The scenario options arena ``name`` takes, each with its keyword."""
    factory = ARENAS[name]
    arena_class = factory.func if isinstance(factory, functools.partial) else factory
    options: dict[str, str] = getattr(arena_class, "SCENARIO_OPTIONS", {})
    return options


__all__ = ["ARENAS", "Arena", "make_arena", "scenario_options_of"]
