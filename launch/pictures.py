"""Pictures of a run: an animated GIF of the robot, and the paper's Fig 10 style plot.

Frames are drawn with Pillow directly (fast enough for hundreds of frames); the plot
uses matplotlib's Agg backend. Both are imported here only, so headless physics never
needs them.

A run can end before its first frame (the world died at start-up, Ctrl-C at once):
then there is nothing to draw, and ``write_gif`` and ``write_plot`` write nothing and
return None, for the caller to report rather than crash on.
"""

from pathlib import Path

import numpy as np

from bcsr.launch.history import History
from bcsr.world import rendering

MAX_FRAMES = 240
"""A GIF of more frames plays too long to watch and grows past a few megabytes."""
FRAME_DURATION_MS = 50


def _view_box(history: History) -> rendering.Box:
    """Square bounds around everything the run shows."""
    others = []
    if history.target_m is not None:
        others.append(np.array([history.target_m]))
    for start, end in history.walls:
        others.append(np.array([start, end]))
    if history.desired_positions_m is not None:
        others.append(history.desired_positions_m)
    return rendering.view_box(np.concatenate(history.positions_m), others)


def frame_indices(count: int, max_frames: int = MAX_FRAMES) -> list[int]:
    """Evenly spread ticks to draw, always including the last."""
    if count <= max_frames:
        return list(range(count))
    return sorted(set(np.linspace(0, count - 1, max_frames).round().astype(int)))


def scene(history: History, tick: int) -> rendering.Scene:
    """What the picture of ``tick`` shows."""
    label = f"t = {history.times_s[tick]:5.1f} s   jam {history.jam_level[tick]:.2f}"
    if "normalised_alignment" in history.metrics:
        label += f"   NA {history.metrics['normalised_alignment'][tick]:.2f}"
    return rendering.Scene(
        positions_m=history.positions_m[tick],
        headings_rad=history.headings_rad[tick],
        hinges_m=history.hinge_positions_m(tick),
        eta=history.eta[tick].tolist(),
        lifters=history.lifters(tick).tolist(),
        failed=history.failed[tick].tolist(),
        jam_level=history.jam_level[tick],
        label=label,
        target_m=history.target_m,
        desired_positions_m=history.desired_positions_m,
        walls=history.walls,
        scenery=history.scenery[tick],
    )


def write_gif(history: History, path: Path) -> Path | None:
    """Animated GIF of the run: membrane, subunits coloured by role, target, walls.

    None, and no file, if the history has no frame.
    """
    from PIL import Image

    if len(history) == 0:
        return None
    box = _view_box(history)
    frames = [
        rendering.draw(scene(history, tick), box).convert(
            "P", palette=Image.Palette.ADAPTIVE, colors=32
        )
        for tick in frame_indices(len(history))
    ]
    path.parent.mkdir(parents=True, exist_ok=True)
    frames[0].save(
        path,
        save_all=True,
        append_images=frames[1:],
        duration=FRAME_DURATION_MS,
        loop=0,
        optimize=False,
    )
    return path


def write_plot(history: History, path: Path) -> Path | None:
    """Distance to target and NA over time (Fig 10), or the shape error for shapes.

    None, and no file, if there is nothing to plot: no frame, or no metric (a run
    that ended before the coordinator sent its first goal).
    """
    if len(history) == 0:
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    times = np.asarray(history.times_s)
    metrics = history.metrics
    panels = [
        key
        for key in (
            "distance_m",
            "normalised_alignment",
            "shape_rms_m",
            "load_cell_force_n",
            "plate_force_n",
        )
        if key in metrics
    ]
    if not panels:
        return None
    labels = {
        "distance_m": "distance to target (m)",
        "normalised_alignment": "normalised alignment NA",
        "shape_rms_m": "shape RMS error (m)",
        "load_cell_force_n": "load cell force (N)",
        "plate_force_n": "plate force (N)",
    }
    figure, axes = plt.subplots(
        len(panels),
        1,
        figsize=(6.4, 2.4 * len(panels) + 0.4),
        sharex=True,
        squeeze=False,
    )
    for axis, key in zip(axes[:, 0], panels, strict=True):
        axis.plot(times, metrics[key], color="tab:blue")
        axis.set_ylabel(labels[key])
        axis.grid(alpha=0.3)
        jam = np.asarray(history.jam_level)
        if jam.max() > 0:
            axis.fill_between(
                times,
                0,
                1,
                where=jam >= 0.999,
                color="grey",
                alpha=0.15,
                transform=axis.get_xaxis_transform(),
                label="jammed",
            )
    failures = np.asarray(history.failed)
    newly_failed = np.flatnonzero(np.any(failures[1:] & ~failures[:-1], axis=1)) + 1
    for tick in newly_failed:
        for axis in axes[:, 0]:
            axis.axvline(times[tick], color="tab:red", linestyle="--")
    axes[-1, 0].set_xlabel("time (s)")
    handles, names = axes[0, 0].get_legend_handles_labels()
    if handles:
        axes[0, 0].legend(loc="upper right")
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path
