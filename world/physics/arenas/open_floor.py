"""The open floor of the tracking, scaling and failure tests (Figs 10, 11, 13)."""

from bcsr.world.physics.arenas.base import Arena


class OpenFloor(Arena):
    """Nothing but floor; the target is 1.5 m away along +x."""

    name = "open"

    def __init__(self, target_distance_m: float = 1.5) -> None:
        if target_distance_m <= 0:
            raise ValueError("target_distance_m must be positive")
        self.default_target_m = (float(target_distance_m), 0.0)
