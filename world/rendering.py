"""One picture of the robot: membrane, subunits coloured by role, target, scenery.

Drawn with Pillow directly, fast enough for a GIF of hundreds of frames and for the
PettingZoo env's ``render()``. ``bcsr.launch.pictures`` makes GIFs of recorded runs from
the same drawing. Pillow is imported on first use only, so headless physics never needs
it.
"""

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

FRAME_SIZE_PX = 480
"""Width and height of a picture."""

PULL_COLOURS = {1: (40, 110, 220), -1: (120, 70, 200)}
"""Pullers: blue drives forward, purple backward (pushes), as Fig 3c's blue."""
LIFTER_COLOUR = (220, 60, 50)
"""Lifters, red as in Fig 3c; a lifter that drives (aligning, rocking) gets a white
core and an arrow."""
FAILED_COLOUR = (90, 90, 90)
MEMBRANE_COLOUR = (200, 200, 200)
JAMMED_COLOUR = (120, 120, 120)
LEGEND = (
    "blue: pull  purple: push  red: lift (white core: lifter driving)  grey: failed"
)

Box = tuple[float, float, float, float]
"""A view in metres: x0, y0, x1, y1."""
Wall = tuple[tuple[float, float], tuple[float, float]]
Scenery = list[tuple[str, tuple[float, float], float, float]]
"""Moving scenery: (kind, position, angle, size); kind is circle, box or plate."""


@dataclass
class Scene:
    """What one picture shows, in metres and radians."""

    positions_m: NDArray[np.float64]  # (N, 2)
    headings_rad: NDArray[np.float64]  # (N,)
    hinges_m: NDArray[np.float64]  # (N, 2): hinge i is between subunits i − 1 and i
    eta: Sequence[int]
    lifters: Sequence[bool]
    failed: Sequence[bool]
    jam_level: float
    label: str = ""
    target_m: tuple[float, float] | None = None
    desired_positions_m: NDArray[np.float64] | None = None
    walls: list[Wall] = field(default_factory=list)
    scenery: Scenery = field(default_factory=list)


def hinge_positions_m(
    positions_m: NDArray[np.float64],
    headings_rad: NDArray[np.float64],
    spacing_m: float,
) -> NDArray[np.float64]:
    """Where each hinge is: half a spacing behind each subunit along the membrane.

    A subunit's local y axis is the membrane's direction around the loop.
    """
    tangent = np.stack([-np.sin(headings_rad), np.cos(headings_rad)], axis=1)
    return positions_m - (spacing_m / 2.0) * tangent


def scenery_of(arena) -> Scenery:
    """The arena's moving scenery as it is now (objects, plates), for drawing."""
    import pymunk

    items: Scenery = []
    for body in arena.bodies_to_draw():
        for shape in body.shapes:
            if isinstance(shape, pymunk.Circle):
                items.append(("circle", tuple(body.position), body.angle, shape.radius))
            elif isinstance(shape, pymunk.Poly):
                extent = max(abs(v.x) for v in shape.get_vertices()) * 2.0
                items.append(("box", tuple(body.position), body.angle, extent))
            elif isinstance(shape, pymunk.Segment):
                items.append(
                    ("plate", tuple(body.position), body.angle, shape.b.y - shape.a.y)
                )
    return items


def view_box(
    robot_points_m: NDArray[np.float64],
    other_points_m: Sequence[NDArray[np.float64]] = (),
) -> Box:
    """A square view around the robot and the other things worth showing.

    Things far away (long walls) are clipped to a metre around the robot.
    """
    everything = np.concatenate([robot_points_m, *other_points_m])
    low = np.maximum(everything.min(axis=0), robot_points_m.min(axis=0) - 1.0)
    high = np.minimum(everything.max(axis=0), robot_points_m.max(axis=0) + 1.0)
    centre = (low + high) / 2.0
    half = max(float(np.max(high - low)) / 2.0 + 0.15, 0.5)
    return centre[0] - half, centre[1] - half, centre[0] + half, centre[1] + half


def draw(scene: Scene, box: Box, size_px: int = FRAME_SIZE_PX, radius_m: float = 0.04):
    """The scene as an RGB Pillow image of ``size_px`` square, viewing ``box``."""
    from PIL import Image, ImageDraw

    x0, y0, x1, _ = box
    scale = size_px / (x1 - x0)

    def px(point: Sequence[float]) -> tuple[float, float]:
        return ((point[0] - x0) * scale, size_px - (point[1] - y0) * scale)

    image = Image.new("RGB", (size_px, size_px), (255, 255, 255))
    canvas = ImageDraw.Draw(image)
    for start, end in scene.walls:
        canvas.line([px(start), px(end)], fill=(0, 0, 0), width=4)
    if scene.desired_positions_m is not None:
        for point in scene.desired_positions_m:
            cx, cy = px(point)
            canvas.ellipse([cx - 3, cy - 3, cx + 3, cy + 3], outline=(0, 160, 0))
    if scene.target_m is not None:
        cx, cy = px(scene.target_m)
        r = 0.15 * scale  # the stop distance of Algorithm 1
        canvas.ellipse([cx - r, cy - r, cx + r, cy + r], outline=(0, 160, 0), width=2)
        canvas.line([cx - 6, cy, cx + 6, cy], fill=(0, 160, 0), width=2)
        canvas.line([cx, cy - 6, cx, cy + 6], fill=(0, 160, 0), width=2)
    for kind, position, angle, extent in scene.scenery:
        _draw_scenery(canvas, px, scale, kind, position, angle, extent)
    positions, hinges = scene.positions_m, scene.hinges_m
    count = len(positions)
    # The membrane path: hinge i, subunit i, hinge i + 1, ...
    membrane = []
    for i in range(count):
        membrane += [px(hinges[i]), px(positions[i])]
    membrane.append(membrane[0])
    canvas.line(
        membrane,
        fill=JAMMED_COLOUR if scene.jam_level >= 0.999 else MEMBRANE_COLOUR,
        width=max(2, int(0.1 * scale)),
        joint="curve",
    )
    r = radius_m * scale
    for i in range(count):
        cx, cy = px(positions[i])
        eta = int(scene.eta[i])
        lifter = bool(scene.lifters[i])
        if scene.failed[i]:
            colour = FAILED_COLOUR
        elif lifter:
            colour = LIFTER_COLOUR
        else:
            colour = PULL_COLOURS.get(eta, LIFTER_COLOUR)
        canvas.ellipse([cx - r, cy - r, cx + r, cy + r], fill=colour)
        if lifter and eta != 0:
            core = r / 2.5
            canvas.ellipse([cx - core, cy - core, cx + core, cy + core], fill="white")
        cos, sin = math.cos(scene.headings_rad[i]), math.sin(scene.headings_rad[i])
        tip = (cx + 1.6 * r * cos, cy - 1.6 * r * sin)
        canvas.line([(cx, cy), tip], fill=(0, 0, 0), width=2)
        if eta != 0:  # an arrowhead in the direction the wheg drives
            ax, ay = cx + eta * 2.2 * r * cos, cy - eta * 2.2 * r * sin
            canvas.line(
                [(cx + eta * 1.2 * r * cos, cy - eta * 1.2 * r * sin), (ax, ay)],
                fill=colour,
                width=2,
            )
    canvas.text((8, 8), scene.label, fill=(0, 0, 0))
    canvas.text((8, size_px - 16), LEGEND, fill=(80, 80, 80))
    return image


def _draw_scenery(canvas, px, scale, kind, position, angle, extent) -> None:
    cx, cy = px(position)
    if kind == "circle":
        r = extent * scale
        canvas.ellipse([cx - r, cy - r, cx + r, cy + r], fill=(240, 180, 40))
    elif kind == "box":
        h = extent / 2.0
        corners = [(h, h), (-h, h), (-h, -h), (h, -h)]
        c, s = math.cos(angle), math.sin(angle)
        canvas.polygon(
            [
                px((position[0] + c * a - s * b, position[1] + s * a + c * b))
                for a, b in corners
            ],
            fill=(240, 180, 40),
        )
    elif kind == "plate":
        h = extent / 2.0
        canvas.line(
            [px((position[0], position[1] - h)), px((position[0], position[1] + h))],
            fill=(60, 60, 160),
            width=5,
        )
