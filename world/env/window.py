"""The env's ``render_mode="human"`` window: a matplotlib figure showing each frame.

matplotlib is imported only here, and only when a window is asked for, so a headless
env never loads it.
"""

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # matplotlib is imported only when a window opens
    from matplotlib.image import AxesImage

NON_INTERACTIVE_BACKENDS = ("agg", "cairo", "pdf", "pgf", "ps", "svg", "template")
"""matplotlib backends that cannot open a window."""


def check_display() -> None:
    """Refuse ``render_mode="human"`` where no window can open."""
    import matplotlib

    backend = matplotlib.get_backend().lower()
    if backend in NON_INTERACTIVE_BACKENDS:
        raise ValueError(
            f"render_mode 'human' needs a display, but matplotlib's backend is "
            f"{backend!r} (no window can open here); use render_mode='rgb_array'"
        )


class Window:
    """One figure, its picture replaced at each frame, at ``frames_per_s``."""

    def __init__(self, frames_per_s: float) -> None:
        import matplotlib.pyplot as plt

        plt.ion()
        self._figure, axes = plt.subplots(figsize=(5, 5))
        axes.set_axis_off()
        self._image: AxesImage | None = None
        self._axes = axes
        self._pause_s = 1.0 / frames_per_s

    def show(self, picture: np.ndarray) -> None:
        """Show ``picture`` (H × W × 3 uint8) and let the window draw it."""
        import matplotlib.pyplot as plt

        if self._image is None:
            self._image = self._axes.imshow(picture)
        else:
            self._image.set_data(picture)
        plt.pause(self._pause_s)

    def close(self) -> None:
        """Close the figure."""
        import matplotlib.pyplot as plt

        plt.close(self._figure)
