"""Numbers the paper gives, in SI units, shared by the control laws and the physics.

Each constant cites where the paper states it. ``bcsr.world.physics.parameters`` builds
the physics configuration from these, so the controller's model of the robot and the
simulated robot start from the same values.
"""

import math

SUBUNIT_COUNT_PROTOTYPE = 12
"""Subunits in the prototype (§II)."""

SUBUNIT_SPACING_M = 0.18
"""Distance between neighbouring subunits along the membrane (§II)."""

SUBUNIT_MASS_KG = 0.35
"""Subunit mass after adding lead weights (§II-A)."""

WHEG_TRACTION_N = 1.6
"""Wheg traction force f_w (§II-A, eq 1)."""

VIBRATING_FRICTION_N = 0.76
"""Kinetic friction f_k of a subunit with its wheg stowed and vibrating
(§II-A, eq 2)."""

WHEG_SPEED_MPS = 0.04
"""Wheg no-load speed: 60 rpm times a 4 cm periphery (§III-B)."""

SHAPE_TIME_STEP_S = 1.0
"""δt of the shape-formation law, eq (9)-(11) (§III-B)."""

SHAPE_DEADBAND_M = WHEG_SPEED_MPS * SHAPE_TIME_STEP_S / 2.0
"""Half of ||V||_max·δt = 4 cm: a subunit moves only if its error projects beyond
2 cm."""

STOP_DISTANCE_M = 0.15
"""Algorithm 1, line 7: the task ends when any subunit is this close to the target."""

NORMALISED_ALIGNMENT_DESIRED_SIMULATION = 0.8
"""NA_desired used in the paper's simulation (Fig 6 caption)."""

NORMALISED_ALIGNMENT_DESIRED_EXPERIMENT = 0.75
"""NA_desired used in the paper's experiments (Fig 6 caption, §V-D)."""

ROCKING_FREQUENCY_HZ = 0.2
"""Lifters' rocking frequency in a corridor (§III-A-b, Fig 3e)."""

JAM_TRANSITION_S = 5.0
"""Soft-to-rigid transition time with every pump running (§II-A)."""

MAX_BENDING_RAD = math.radians(90.0)
"""Largest bending angle between neighbouring subunits (§IV)."""

MEMBRANE_WIDTH_M = 0.10
"""Membrane width seen from above (§II-B)."""

MEMBRANE_HEIGHT_M = 0.027
"""The prototype membrane's height: an 8 cm tube flattened to about 10 × 2.7 cm
(§II-B)."""

GRANULE_DIAMETER_M = 0.01
"""The smallest granules, the ones of the best grasp and stiffness (§V-A, Fig 8)."""

JAM_VACUUM_PA = 44e3
"""The vacuum that jams the membrane (§V-A: 0 kPa soft, 44 kPa jammed)."""
