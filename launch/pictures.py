"""Pictures of a run: an animated GIF of the robot, and the paper's Fig 10 style plot.

Frames are drawn with Pillow directly (fast enough for hundreds of frames); the plot
uses matplotlib's Agg backend. Both are imported here only, so headless physics never
needs them.
"""

import math
from pathlib import Path

import numpy as np

from launch.history import History

FRAME_SIZE_PX = 480
MAX_FRAMES = 240
"""A GIF of more frames plays too long to watch and grows past a few megabytes."""
FRAME_DURATION_MS = 50

_PULL_COLOURS = {1: (40, 110, 220), -1: (120, 70, 200)}
"""Pullers: blue drives forward, purple backward (pushes), as Fig 3c's blue."""
_LIFTER_COLOUR = (220, 60, 50)
"""Lifters, red as in Fig 3c; a lifter that drives (aligning, rocking) gets a white
core and an arrow."""
_FAILED_COLOUR = (90, 90, 90)
_MEMBRANE_COLOUR = (200, 200, 200)
_JAMMED_COLOUR = (120, 120, 120)


def _view_box(history: History) -> tuple[float, float, float, float]:
    """Square bounds around everything the run shows."""
    points = [np.concatenate(history.positions_m)]
    if history.target_m is not None:
        points.append(np.array([history.target_m]))
    for start, end in history.walls:
        points.append(np.array([start, end]))
    if history.desired_positions_m is not None:
        points.append(history.desired_positions_m)
    everything = np.concatenate(points)
    # Walls may reach far beyond the action; clip to the robot's neighbourhood.
    robot = np.concatenate(history.positions_m)
    low = np.maximum(everything.min(axis=0), robot.min(axis=0) - 1.0)
    high = np.minimum(everything.max(axis=0), robot.max(axis=0) + 1.0)
    centre = (low + high) / 2.0
    half = max(float(np.max(high - low)) / 2.0 + 0.15, 0.5)
    return centre[0] - half, centre[1] - half, centre[0] + half, centre[1] + half


def frame_indices(count: int, max_frames: int = MAX_FRAMES) -> list[int]:
    """Evenly spread ticks to draw, always including the last."""
    if count <= max_frames:
        return list(range(count))
    return sorted(set(np.linspace(0, count - 1, max_frames).round().astype(int)))


def write_gif(history: History, path: Path, radius_m: float = 0.04) -> Path:
    """Animated GIF of the run: membrane, subunits coloured by role, target, walls."""
    from PIL import Image, ImageDraw

    x0, y0, x1, y1 = _view_box(history)
    scale = FRAME_SIZE_PX / (x1 - x0)

    def px(point: tuple[float, float] | np.ndarray) -> tuple[float, float]:
        return ((point[0] - x0) * scale, FRAME_SIZE_PX - (point[1] - y0) * scale)

    frames = []
    for tick in frame_indices(len(history)):
        image = Image.new("RGB", (FRAME_SIZE_PX, FRAME_SIZE_PX), (255, 255, 255))
        draw = ImageDraw.Draw(image)
        for start, end in history.walls:
            draw.line([px(start), px(end)], fill=(0, 0, 0), width=4)
        if history.desired_positions_m is not None:
            for point in history.desired_positions_m:
                cx, cy = px(point)
                draw.ellipse([cx - 3, cy - 3, cx + 3, cy + 3], outline=(0, 160, 0))
        if history.target_m is not None:
            cx, cy = px(history.target_m)
            r = 0.15 * scale
            draw.ellipse([cx - r, cy - r, cx + r, cy + r], outline=(0, 160, 0), width=2)
            draw.line([cx - 6, cy, cx + 6, cy], fill=(0, 160, 0), width=2)
            draw.line([cx, cy - 6, cx, cy + 6], fill=(0, 160, 0), width=2)
        for kind, position, angle, size in history.scenery[tick]:
            _draw_scenery(draw, px, scale, kind, position, angle, size)
        positions = history.positions_m[tick]
        hinges = history.hinge_positions_m(tick)
        # The membrane path: hinge i, subunit i, hinge i + 1, ...
        membrane = []
        for i in range(history.subunit_count):
            membrane += [px(hinges[i]), px(positions[i])]
        membrane.append(membrane[0])
        jammed = history.jam_level[tick] >= 0.999
        draw.line(
            membrane,
            fill=_JAMMED_COLOUR if jammed else _MEMBRANE_COLOUR,
            width=max(2, int(0.1 * scale)),
            joint="curve",
        )
        headings = history.headings_rad[tick]
        lifters = history.lifters(tick)
        r = radius_m * scale
        for i in range(history.subunit_count):
            cx, cy = px(positions[i])
            eta = int(history.eta[tick][i])
            lifter = bool(lifters[i])
            if history.failed[tick][i]:
                colour = _FAILED_COLOUR
            elif lifter:
                colour = _LIFTER_COLOUR
            else:
                colour = _PULL_COLOURS.get(eta, _LIFTER_COLOUR)
            draw.ellipse([cx - r, cy - r, cx + r, cy + r], fill=colour)
            if lifter and eta != 0:
                core = r / 2.5
                draw.ellipse([cx - core, cy - core, cx + core, cy + core], fill="white")
            cos, sin = math.cos(headings[i]), math.sin(headings[i])
            tip = (cx + 1.6 * r * cos, cy - 1.6 * r * sin)
            draw.line([(cx, cy), tip], fill=(0, 0, 0), width=2)
            if eta != 0:  # an arrowhead in the direction the wheg drives
                ax, ay = cx + eta * 2.2 * r * cos, cy - eta * 2.2 * r * sin
                draw.line(
                    [(cx + eta * 1.2 * r * cos, cy - eta * 1.2 * r * sin), (ax, ay)],
                    fill=colour,
                    width=2,
                )
        label = (
            f"t = {history.times_s[tick]:5.1f} s   jam {history.jam_level[tick]:.2f}"
        )
        if "normalised_alignment" in history.metrics:
            label += f"   NA {history.metrics['normalised_alignment'][tick]:.2f}"
        draw.text((8, 8), label, fill=(0, 0, 0))
        draw.text(
            (8, FRAME_SIZE_PX - 16),
            "blue: pull  purple: push  red: lift (white core: lifter driving)"
            "  grey: failed",
            fill=(80, 80, 80),
        )
        frames.append(image.convert("P", palette=Image.Palette.ADAPTIVE, colors=32))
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


def _draw_scenery(draw, px, scale, kind, position, angle, size) -> None:  # noqa: ANN001
    cx, cy = px(position)
    if kind == "circle":
        r = size * scale
        draw.ellipse([cx - r, cy - r, cx + r, cy + r], fill=(240, 180, 40))
    elif kind == "box":
        h = size / 2.0
        corners = [(h, h), (-h, h), (-h, -h), (h, -h)]
        c, s = math.cos(angle), math.sin(angle)
        draw.polygon(
            [
                px((position[0] + c * a - s * b, position[1] + s * a + c * b))
                for a, b in corners
            ],
            fill=(240, 180, 40),
        )
    elif kind == "plate":
        h = size / 2.0
        draw.line(
            [px((position[0], position[1] - h)), px((position[0], position[1] + h))],
            fill=(60, 60, 160),
            width=5,
        )


def write_plot(history: History, path: Path) -> Path:
    """Distance to target and NA over time (Fig 10), or the shape error for shapes."""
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
