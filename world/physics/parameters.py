"""Every physical parameter of the model, in one documented configuration object.

Values the paper gives come from ``bcsr.agents.paper``. Every other value is named here
with the reason it has that value, and the same value serves every experiment: nothing
is tuned for one result.
"""

import math
from dataclasses import dataclass, fields, replace

from bcsr.agents import paper

STANDARD_GRAVITY_MPS2 = 9.81

SUBUNIT_BODY_FRICTION = 0.3
"""Kinetic friction of a subunit's plastic body on the paper-covered floor, not
vibrating: a textbook 0.2-0.4 for plastics on paper (the same class as the
membrane's polypropylene on paper)."""


ZERO_ALLOWED = frozenset(
    {
        "motor_variation",
        "soft_membrane_floor_friction",
        "membrane_links_per_span",
        "membrane_link_armature_kgm2",
    }
)
"""Parameters that may be zero: identical motors, a membrane that never drags, the
paper's one joint per span, links without a solver armature."""


@dataclass(frozen=True)
class RobotParameters:
    """The robot: subunits, whegs, membrane and jamming. SI units throughout."""

    subunit_count: int = paper.SUBUNIT_COUNT_PROTOTYPE
    subunit_spacing_m: float = paper.SUBUNIT_SPACING_M
    subunit_mass_kg: float = paper.SUBUNIT_MASS_KG
    wheg_traction_n: float = paper.WHEG_TRACTION_N
    """The wheg's stall force along its heading; a geared DC motor's force falls
    linearly from it to zero at the no-load speed."""
    wheg_speed_mps: float = paper.WHEG_SPEED_MPS
    wheg_lateral_grip_n: float = paper.WHEG_TRACTION_N
    """How hard a driving wheg resists sideways slip: this force at 4 cm/s of slip,
    proportionally less at slower slip. The paper measured 1.6 N as the force at which a
    subunit's silicone-covered wheg gives way along its heading (§II-A); the same rubber
    on the same paper is taken to resist sideways at the same rate."""
    vibrating_friction_n: float = paper.VIBRATING_FRICTION_N

    failed_friction_n: float = (
        SUBUNIT_BODY_FRICTION * paper.SUBUNIT_MASS_KG * STANDARD_GRAVITY_MPS2
    )
    """A failed subunit (battery off) neither drives, vibrates nor pumps. Its wheg is
    stowed, as every subunit's is when it does not drive (§II-A), and its body slides
    on the floor without the vibration that lowers a lifter's friction: 0.3 × 0.35 kg ×
    g = 1.03 N, above the vibrating 0.76 N as §V-F says ("the inactive vibration motors
    of the failed subunits ... lead to higher sliding friction"). Its ring carries its
    neighbours' shaking to it while any of them vibrates, so its friction is then
    regularised like theirs (``vibration_slip_speed_mps``). Not the wheg's 1.6 N: that
    is the grip of a wheg that is out, and a failed subunit's is in."""

    stowed_load_share: float = 0.46
    """Share of its weight a stowed subunit (vibrating or failed, its wheg retracted)
    keeps on the floor while the ring is jammed and some wheg drives. A jammed ring is
    a rigid frame, and its driving whegs protrude below the bodies, so it stands partly
    on them and takes weight off its stowed subunits; soft, each subunit rests on its
    own contact (share 1). Friction scales with the weight it presses. Fitted on one
    calibration point, Fig 13's six failed (§V-F: "reduced by 40 %"); plausible within
    (0, 1): a share. ``launch/experiments/calibration.py``."""

    vibration_slip_speed_mps: float = 0.005
    """The slip speed below which a vibrating contact's friction falls in proportion to
    the drift (``floor.regularised_friction_n``). The paper measured only the kinetic
    0.76 N. Estimated from the vibration: two coin vibration motors (§II-A) of the
    usual 10 mm class shake at about 200 Hz with about 0.8 N each; on a 0.39 kg subunit
    that is a velocity amplitude of about 1.6 N / (0.39 kg × 1260 s⁻¹) ≈ 3.3 mm/s, and
    the smooth law's v_s is π/2 of it. An estimate to within a factor of about two."""

    soft_membrane_floor_friction: float = 0.3
    """Coefficient of friction of the soft membrane's polypropylene on the paper-
    covered floor (PP on paper, a textbook 0.2-0.4). Soft, the band sags onto the floor
    and drags; jammed, the subunits carry it as a rigid beam (§II-B: a soft membrane
    "increas[es] the robot/surface friction"; §V-D: jamming helps "due to eliminating
    the robot's deformation")."""

    wheg_spokes: float = 6
    """A wheg is a six-spoke wheel-leg (§IV models it as six cylinders)."""

    wheg_circumference_m: float = 0.04
    """One wheg turn rolls 4 cm: the paper's "wheg periphery (4 cm)" at 60 r/min gives
    its 4 cm/s (§III-A)."""

    motor_variation: float = 0.1
    """Unit-to-unit spread of the geared DC motors: each unit's stall force and no-load
    speed are drawn, per seed, uniformly within ±10 % of nominal, the usual tolerance
    of small brushed gearmotors. The paper's cost function assumes identical
    motors."""

    subunit_radius_m: float = 0.04
    """Contact radius of a subunit seen from above. The paper gives no diameter; the
    subunit must fit the 10 cm membrane with room for granules to flow past (§II-B), and
    8 cm does."""

    friction_torque_arm_m: float = 2.0 / 3.0 * 0.04
    """Friction torque = friction force × this arm: 2/3 of the contact radius, the mean
    lever arm of a uniformly loaded disc spinning on the floor."""

    membrane_width_m: float = paper.MEMBRANE_WIDTH_M
    """Width of the membrane seen from above: its contact thickness against scenery."""

    membrane_mass_per_subunit_kg: float = 0.04
    """The membrane and granules between two subunits: 18 cm of an 8 cm tube 40 % full
    of 1 cm hollow PP spheres (§II-B) is about 40 g. Each body carries its length's
    share: a subunit its mount's, a link its own."""

    hinge_bend_limit_rad: float = paper.MAX_BENDING_RAD
    """Largest bending between neighbouring subunits, about 90° (§IV). The membrane
    joints of one span share it equally: each of its ``membrane_links_per_span`` + 1
    joints bends at most this over their number."""

    membrane_links_per_span: float = 2
    """Rigid membrane links between two subunits' mounts. Each subunit carries the
    membrane across its own mount (its diameter) and the rest of the span is this many
    links, so the span bends at this + 1 joints. The lab's own simulators use 2 and 7
    bodies per gap (``dmulroy/Boundary_constrained_sim``,
    ``eflopez1/SoftRobotRL-RAL2022``); 2 is the fewest that lets a span curve round an
    object (each link is 5 cm, half the band's width). 0 is the paper's §IV model:
    each subunit carries half the membrane to either side, and the span bends at one
    joint midway (``docs/physics.md``, "The membrane's links")."""

    membrane_link_armature_kgm2: float = 1e-3
    """Moment of inertia added to each membrane link, for the solver and not the
    physics (MuJoCo's "armature" does the same for light joints). A link's own moment,
    3 × 10⁻⁵ kg·m², is a tenth of a subunit's, and Chipmunk's iterations cannot then
    hold its joints. Over a 30 s alignment run at N = 12 and 25 iterations (joint
    overshoot past its limit; end point, 4 against 16 physics steps a period):
    nothing added, 18.7° and 9.1 cm; 3 × 10⁻⁴, 0.3° and 1.6 cm; 1 × 10⁻³, 0.4° and
    0.9 cm (the paper's one-joint model: 0.75 cm). Chosen on that run's convergence
    alone, not on any behaviour. The link's fast rotation, its moment over its joints'
    damping, stays well inside the control period (1 × 10⁻³ / 0.03 N·m·s/rad = 33 ms).
    Unused without links."""

    soft_bending_stiffness_nm_per_rad: float = 0.02
    """Weak elastic return of the soft membrane toward its natural loop shape. The paper
    only says the soft membrane conforms easily; at 0.02 N·m/rad a hinge bent by 90°
    pushes back with 0.03 N·m, a fifth of one wheg's moment over one gap
    (1.6 N × 9 cm)."""

    soft_bending_damping_nms_per_rad: float = 0.01
    """Viscous loss of granules flowing in the soft membrane; it damps hinge
    swinging. It falls with each joint's jam, × (1 − jam): jammed granules do not
    flow, and a jammed joint bends by its clutch alone."""

    jam_transition_s: float = paper.JAM_TRANSITION_S
    """Soft to rigid with every pump running (§II-A). With k of N pumps running the flow
    is k/N of full and the transition takes N/k times longer (the pumps' inlets are in
    parallel)."""

    unjam_transition_s: float = paper.JAM_TRANSITION_S
    """Rigid back to soft once the pumps stop; the paper gives no figure, so the same
    time as jamming."""

    jam_yield_torque_nm: float = 2.0
    """Bending moment a fully jammed hinge holds before the granules shear. It exceeds
    what the subunits' own traction puts on one hinge in locomotion (three subunits at
    0.18, 0.36 and 0.54 m pulling 1.6 N each: about 1.7 N·m), so a jammed robot keeps
    its shape while it drives, as in the paper, and yields to larger external loads."""

    jam_packing_bend_rad: float = 0.2
    """How far a jammed hinge bends past its jammed angle before its holding torque
    has doubled: the granules pack as the band bends (Fig 7b's strain-stiffening,
    §V-A). Bending a hinge by θ shortens the band's inner side by (W/2)·θ; at 0.2 rad
    that is 1 cm, one granule's diameter (the prototype's 1 cm particles) of
    compaction. An estimate from the geometry; the paper gives the curve's shape, not
    its numbers."""

    def __post_init__(self) -> None:
        if self.subunit_count < 6:
            raise ValueError(
                f"the model needs at least 6 subunits, got {self.subunit_count}"
            )
        for field in fields(self):
            value = getattr(self, field.name)
            if field.name == "subunit_count":
                continue
            may_be_zero = field.name in ZERO_ALLOWED
            if not (
                isinstance(value, int | float)
                and math.isfinite(value)
                and (value >= 0 if may_be_zero else value > 0)
            ):
                kind = "a non-negative" if may_be_zero else "a positive"
                raise ValueError(f"{field.name} must be {kind} number, got {value!r}")
        if self.motor_variation >= 0.5:
            raise ValueError(
                f"motor_variation must stay below 0.5, got {self.motor_variation}"
            )
        if self.wheg_spokes < 3 or self.wheg_spokes != int(self.wheg_spokes):
            raise ValueError(
                f"wheg_spokes must be a whole number >= 3, got {self.wheg_spokes}"
            )
        if 2 * self.subunit_radius_m >= self.subunit_spacing_m:
            raise ValueError("subunits are wider than their spacing")
        if self.membrane_links_per_span != int(self.membrane_links_per_span):
            raise ValueError(
                "membrane_links_per_span must be a whole number, got "
                f"{self.membrane_links_per_span}"
            )

    @property
    def subunit_mount_length_m(self) -> float:
        """Length of membrane a subunit carries rigidly.

        Its own diameter, or the whole span when the span has no free links.
        """
        if self.membrane_links_per_span == 0:
            return self.subunit_spacing_m
        return 2.0 * self.subunit_radius_m

    @property
    def membrane_link_length_m(self) -> float:
        """Length of one free membrane link."""
        links = max(int(self.membrane_links_per_span), 1)
        return (self.subunit_spacing_m - self.subunit_mount_length_m) / links

    @property
    def joints_per_span(self) -> int:
        """Membrane joints between two neighbouring subunits."""
        return int(self.membrane_links_per_span) + 1

    @property
    def subunit_mount_share(self) -> float:
        """The part of a span's membrane that a subunit carries across its mount."""
        return self.subunit_mount_length_m / self.subunit_spacing_m

    @property
    def subunit_body_mass_kg(self) -> float:
        """A subunit's body: the subunit and the membrane across its mount."""
        share = self.subunit_mount_share
        return self.subunit_mass_kg + share * self.membrane_mass_per_subunit_kg

    @property
    def loop_length_m(self) -> float:
        """Length of the loop along the membrane: N × spacing."""
        return self.subunit_count * self.subunit_spacing_m

    def with_subunits(self, count: int) -> "RobotParameters":
        """The same robot with another number of subunits."""
        return replace(self, subunit_count=count)


@dataclass(frozen=True)
class SimulationParameters:
    """How the model is integrated and how often the controller runs."""

    control_period_s: float = 0.1
    """Subunits decide and poses are tracked at 10 Hz: an overhead webcam's tracking
    rate, and fast against the 1 s step of the shape law (§III-B)."""

    physics_substeps: int = 4
    """pymunk steps per control period: 25 ms steps.

    The floor's laws are applied velocity-implicitly (``floor.py``), so the step is
    not bound by their steepness. A 30 s tracking run's end point moves by
    millimetres against steps of a sixteenth of the period (``tests/test_physics.py``
    checks the convergence). A six-spoke wheg's ripple at full speed lasts 6.7
    steps.
    """

    solver_iterations: int = 25
    """Passes of Chipmunk's solver over the constraints each step (its default is 10).
    With two membrane links per span, over 30 s of alignment at N = 12 the joints came
    3.4 mm apart at 10 iterations, 2.0 mm at 20 and 1.7 mm at 25
    (``tests/test_physics.py`` asks for under 2 mm). One joint per span needs only
    10."""

    collision_slop_m: float = 0.001
    """How far two shapes may overlap before the solver pushes them apart. Chipmunk's
    default, 0.1, is meant for worlds measured in pixels: in metres it leaves whatever
    overlap an impact or the solver's error makes, up to 10 cm, for good (an object that
    hits the membrane at 0.5 m/s stays 1.1 cm inside it). 1 mm is small against every
    shape here (the 10 cm band, 1 cm granules, 5 cm objects)."""

    overlap_correction_per_60th_s: float = 0.3
    """Share of an overlap beyond the slop that Chipmunk pushes apart each 1/60 s (its
    ``collision_bias`` is (1 − this)^60 per second; its default is 0.1). At 0.1 a free
    object pressed onto the soft band sank past the band's 1 cm core and through it
    from 6 N; at 0.3 it is held up to 12 N and passes at 15 N (docs/physics.md, The
    band against scenery). Chosen on that press alone, a numerical property like
    the slop."""

    tracker_heading_noise_rad: float = math.radians(1.0)
    """Standard deviation of the overhead tracker's heading error, white from frame to
    frame: about 1° for AprilTag poses from a webcam (``world/physics/tracker.py`` has
    the sources). The subunits decide from tracked poses; the physics is true."""

    tracker_position_noise_m: float = 0.002
    """Standard deviation of the tracker's position error: a few millimetres (about
    two pixels of a 1080p camera over a 2 m stage)."""

    def __post_init__(self) -> None:
        for name in ("tracker_heading_noise_rad", "tracker_position_noise_m"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and 0.0 <= value < 1.0):
                raise ValueError(f"{name} must be within [0, 1), got {value!r}")
        if not (math.isfinite(self.control_period_s) and self.control_period_s > 0):
            raise ValueError("control_period_s must be positive")
        if self.physics_substeps < 1 or self.solver_iterations < 1:
            raise ValueError("physics_substeps and solver_iterations must be >= 1")
        if not (math.isfinite(self.collision_slop_m) and self.collision_slop_m >= 0):
            raise ValueError("collision_slop_m must be >= 0")
        if not 0.0 < self.overlap_correction_per_60th_s < 1.0:
            raise ValueError("overlap_correction_per_60th_s must be within (0, 1)")

    @property
    def physics_step_s(self) -> float:
        """Duration of one pymunk step."""
        return self.control_period_s / self.physics_substeps
