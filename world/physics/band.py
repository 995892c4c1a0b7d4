"""The membrane band against scenery: its width gives way while soft, grips when jammed.

The band is a 10 cm wide bag of loose granules (§II-B). Pressed by an object while
soft, the granules flow aside along the band and its skin wraps the object: scenery
(objects, walls, plates) meets only the band's core, the band pressed flat down to one
granule between its skins, and the subunits, which sit in holes through the band at
its centreline (§II-B). The band's full outline still meets the band itself, so the
loop cannot fold through itself.

Under vacuum the granules lock (§V-A), which has two effects here:

- the jammed band cannot be indented further: a shell of the band's full outline meets
  scenery, except what is already embedded in it when jamming starts;
- an embedded object is held in its pocket as in a jamming gripper (the paper cites
  the universal gripper, [2]): one pivot per object, from the band segment it sits
  deepest in (on that segment's body, or the nearer subunit of a light link's span),
  holds its position up to the friction of the vacuum-pressed skin on it,
  jam level × μ × p × H × L. Here μ is the robot-scenery friction, p the 44 kPa of
  vacuum (§V-A), H the band's height and L the length of the object's outline inside
  the band. Two pivots on neighbouring segments would lock their joint past its
  clutch, so there is one.

Nothing of this acts on an open floor: it costs the open-floor experiments nothing
and leaves them exactly as they were.
"""

import math

import numpy as np
import pymunk
from numpy.typing import NDArray

from bcsr.agents import paper

CORE_RADIUS_M = paper.GRANULE_DIAMETER_M / 2.0
"""The band pressed flat: one granule between its two skins."""

POCKET_MAX_BIAS_MPS = 0.0
"""A pocket holds its object where it is, as friction does, and never pulls it back
to where it was gripped (the hinges' clutches do the same). Pulling back made the pivot
lever the object against a neighbouring subunit and fold the jammed hinge between
them: 80° under a 3 N pull, measured."""

OUTLINE_SAMPLES = 240
"""Points on an object's outline when measuring how much of it the band wraps."""

SHELL_COLLISION_TYPE = 1


def outline_points_m(shape: pymunk.Shape) -> tuple[NDArray[np.float64], float]:
    """Evenly spaced world points on a circle's or a polygon's outline, and its length.

    Other shapes (walls, plates) have no pocket: ``(empty, 0.0)``.
    """
    body = shape.body
    if body is None:
        return np.empty((0, 2)), 0.0
    if isinstance(shape, pymunk.Circle):
        centre = np.array(body.local_to_world(shape.offset))
        angle = np.linspace(0.0, 2.0 * math.pi, OUTLINE_SAMPLES, endpoint=False)
        points = centre + shape.radius * np.column_stack([np.cos(angle), np.sin(angle)])
        return points, 2.0 * math.pi * shape.radius
    if isinstance(shape, pymunk.Poly):
        corners = np.array([body.local_to_world(v) for v in shape.get_vertices()])
        edges = np.roll(corners, -1, axis=0) - corners
        lengths = np.hypot(edges[:, 0], edges[:, 1])
        ends = np.cumsum(lengths)
        along = np.linspace(0.0, ends[-1], OUTLINE_SAMPLES, endpoint=False)
        edge = np.searchsorted(ends, along, side="right")
        fraction = (along - (ends[edge] - lengths[edge])) / lengths[edge]
        return corners[edge] + fraction[:, None] * edges[edge], float(ends[-1])
    return np.empty((0, 2)), 0.0


def distances_to_segments_m(
    points_m: NDArray[np.float64],
    starts_m: NDArray[np.float64],
    ends_m: NDArray[np.float64],
) -> NDArray[np.float64]:
    """Distance (P, S) from each point to each segment (its centreline)."""
    along = ends_m - starts_m  # (S, 2)
    offset = points_m[:, None, :] - starts_m[None, :, :]  # (P, S, 2)
    t = np.clip(
        np.einsum("psk,sk->ps", offset, along) / np.einsum("sk,sk->s", along, along),
        0.0,
        1.0,
    )
    nearest = starts_m[None, :, :] + t[:, :, None] * along[None, :, :]
    return np.linalg.norm(points_m[:, None, :] - nearest, axis=2)


def pocket_force_n(wrapped_m: float, contact_friction: float) -> float:
    """What a fully jammed pocket holds: μ × p × H × the wrapped outline's length."""
    return contact_friction * paper.JAM_VACUUM_PA * paper.MEMBRANE_HEIGHT_M * wrapped_m


class Band:
    """The band's jammed shell and pockets, in ``space``.

    ``outlines`` are the band's full-width capsules, one per membrane piece; the shell
    copies them with ``shell_filter`` while jammed. ``pocket_bodies`` (one per
    outline; by default the outline's own body) are where its pockets pivot.
    ``scenery_category`` says which shapes are scenery, and ``contact_friction`` is
    the skin's friction on them.
    """

    def __init__(
        self,
        space: pymunk.Space,
        outlines: list[pymunk.Segment],
        shell_filter: pymunk.ShapeFilter,
        scenery_category: int,
        contact_friction: float,
        pocket_bodies: list[pymunk.Body] | None = None,
    ) -> None:
        self._space = space
        self._outlines = outlines
        self._bodies: list[pymunk.Body] = [
            outline.body for outline in outlines if outline.body is not None
        ]
        # The body each outline's pocket pivots on: by default its own. A light
        # membrane link hands its pockets to a subunit of its span (jammed, the span
        # is locked whole): a pivot of up to 100 N on an 11 g body is more than
        # Chipmunk's iterations can hold, and it jerks the object.
        self._pocket_bodies = pocket_bodies or self._bodies
        self._scenery_category = scenery_category
        self._friction = contact_friction
        self.shells: list[pymunk.Segment] = []
        for body, outline in zip(self._bodies, outlines, strict=True):
            shell = pymunk.Segment(body, outline.a, outline.b, outline.radius)
            shell.friction = contact_friction
            shell.filter = shell_filter
            shell.collision_type = SHELL_COLLISION_TYPE
            self.shells.append(shell)
        self._embedded: set[tuple[pymunk.Shape, pymunk.Shape]] = set()
        # Each pocket: its pivot and what it holds fully jammed (newtons).
        self.pockets: list[tuple[pymunk.PivotJoint, float]] = []
        self._jammed = False
        space.on_collision(SHELL_COLLISION_TYPE, None, pre_solve=self._shell_contact)

    def _shell_contact(
        self, arbiter: pymunk.Arbiter, space: pymunk.Space, data: dict
    ) -> None:
        # What was inside the band when it jammed stays in its pocket, not pushed out.
        if arbiter.shapes in self._embedded:
            arbiter.process_collision = False

    def set_jam_level(self, level: float) -> None:
        """Form the shell and pockets as jamming starts, hold by level, drop at 0."""
        if level > 0.0 and not self._jammed:
            self._jam()
        elif level == 0.0 and self._jammed:
            self._vent()
        for pivot, full_n in self.pockets:
            pivot.max_force = level * full_n

    def _scenery(self) -> list[pymunk.Shape]:
        return [
            shape
            for shape in self._space.shapes
            if shape.filter.categories & self._scenery_category
        ]

    def _jam(self) -> None:
        self._jammed = True
        for shell in self.shells:
            # The shell's filter sees only scenery; it is not in the space yet.
            for hit in self._space.shape_query(shell):
                if hit.shape is not None:
                    self._embedded.add((shell, hit.shape))
        bodies = self._bodies
        pairs = list(zip(bodies, self._outlines, strict=True))
        starts = np.array([body.local_to_world(o.a) for body, o in pairs])
        ends = np.array([body.local_to_world(o.b) for body, o in pairs])
        half_width = self._outlines[0].radius
        for shape in self._scenery():
            held = shape.body
            if held is None or held.body_type != pymunk.Body.DYNAMIC:
                continue  # walls and plates are not grasped
            points, length = outline_points_m(shape)
            if not len(points):
                continue
            distance = distances_to_segments_m(points, starts, ends)
            wrapped_m = float(np.mean(distance.min(axis=1) < half_width)) * length
            if wrapped_m == 0.0:
                continue
            deepest = int(np.argmin(distance.min(axis=0)))
            body = self._pocket_bodies[deepest]
            pivot = pymunk.PivotJoint(
                body, held, body.world_to_local(held.position), (0, 0)
            )
            pivot.max_bias = POCKET_MAX_BIAS_MPS
            pivot.max_force = 0.0
            self._space.add(pivot)
            self.pockets.append((pivot, pocket_force_n(wrapped_m, self._friction)))
            # The pocket alone holds what it grips: a shell pushing the same object
            # would fight its pivot.
            self._embedded.update((shell, shape) for shell in self.shells)
        self._space.add(*self.shells)

    def _vent(self) -> None:
        self._jammed = False
        self._space.remove(*self.shells, *(pivot for pivot, _ in self.pockets))
        self.pockets = []
        self._embedded = set()
