"""How a trial runs.

The scenario in this process, the same through real processes, and the two bench tests
that are not a task of their own (grasp and pull, compression).

Each procedure takes a ``Trial`` and returns ``(summary, series)``: the figures the
experiment's table needs and thinned time series for its plots.
"""

import json
import math
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from bcsr.agents.policy import TrackingGoal
from bcsr.launch.experiments.trials import Trial, thin
from bcsr.launch.sim import run
from bcsr.world.coordinator.tasks.shape import ShapeTask
from bcsr.world.runtime.local import control_loop, holding
from bcsr.world.scenario import build, build_simulation
from bcsr.world.scenario_arguments import (
    TASK_FIELDS,
    WORLD_FIELDS,
    robot_params_argv,
    scenario_argv,
)

Result = tuple[dict[str, Any], dict[str, list[float]]]

SERIES_KEYS = ("normalised_alignment", "distance_m", "shape_rms_m")


def scenario(trial: Trial) -> Result:
    """The trial's scenario as ``bcsr sim`` runs it, in this process."""
    result = run(trial.options)
    history = result.history
    series = {"time_s": thin(history.times_s), "jam_level": thin(history.jam_level)}
    for key in SERIES_KEYS:
        if key in history.metrics:
            series[key] = thin(history.metrics[key])
    summary = dict(result.summary)
    summary["final_positions_m"] = history.positions_m[-1].tolist()
    if history.desired_positions_m is not None:
        summary["desired_positions_m"] = np.asarray(
            history.desired_positions_m
        ).tolist()
    return summary, series


DISTRIBUTED_GRACE_S = 15.0
"""After a distributed trial's time limit, how long ``bcsr launch`` has to stop its
processes on SIGTERM before it is killed."""


def distributed(trial: Trial) -> Result:
    """The trial through ``bcsr launch``: one OS process per subunit, lockstep clock.

    Subunits the trial fails are started and then SIGKILLed at 0 s, so the world
    learns of each failure as it would of a real one: its liveliness token drops.
    No ``--out``: the launch would render a GIF the experiment does not use. Its
    logs (a ``bcsr-launch-*`` folder in the temporary directory) are removed when it
    succeeds and kept when it does not.
    """
    options = trial.options
    command = [sys.executable, "-m", "bcsr.launch", "launch", "--clock", "lockstep"]
    # The failed subunits are started and killed rather than failed from the start.
    fields = tuple(f for f in WORLD_FIELDS + TASK_FIELDS if f != "failed")
    command += scenario_argv(options, fields) + ["--json"]
    if options.robot_params:
        folder = Path(tempfile.mkdtemp(prefix="bcsr-trial-"))
        command += robot_params_argv(options, folder)
    if options.failed:
        command += ["--kill", ",".join(map(str, options.failed)) + "@0"]
    launcher = subprocess.Popen(
        command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    try:
        stdout, stderr = launcher.communicate(
            timeout=max(120.0, 3.0 * options.max_time_s)
        )
    except subprocess.TimeoutExpired:
        # SIGTERM first: the launcher then stops its world and agents itself.
        launcher.terminate()
        try:
            launcher.communicate(timeout=DISTRIBUTED_GRACE_S)
        except subprocess.TimeoutExpired:
            launcher.kill()
            launcher.communicate()
        raise
    except BaseException:  # Ctrl-C: the launcher has it too; wait for its cleanup
        launcher.terminate()
        launcher.wait()
        raise
    lines = [line for line in stdout.splitlines() if line.startswith("{")]
    if launcher.returncode != 0 or not lines:
        raise RuntimeError(
            f"bcsr launch exited {launcher.returncode}: {stderr[-2000:]}"
        )
    summary = json.loads(lines[-1])
    logs = summary.pop("logs", None)
    if logs and Path(logs).is_dir() and Path(logs).name.startswith("bcsr-launch-"):
        shutil.rmtree(logs, ignore_errors=True)
    summary["killed"] = sorted(f["id"] for f in summary.get("failures", ()))
    return summary, {}


# --- grasp and pull (Fig 8) ---------------------------------------------------------

C_SHAPE_S = 120.0
"""Longest time to form the C the robot approaches in (the shape experiment's C settles
within 80 s); the approach starts from wherever it got to."""
APPROACH_S = 40.0
"""Driving into the object: long enough for the soft C to reach it and conform (a gap of
about 0.4 m at the loop's 2-3 cm/s, then pressing)."""
JAM_HOLD_S = 8.0
"""Pumps on while still pressing: the 5 s transition (§II-A) and settling."""
PULL_S = 60.0
"""Pulling away from the load cell: long past the peak in every run tried. The press
can shove the object up to 35 cm toward the anchor, its tether slack (a string does
not push back), and the tether then tightens late: at 30 s the reading was still
rising in some trials."""
PULL_TARGET_M = (-5.0, 0.0)
"""Far behind the start, straight away from the load cell: the pull direction."""


def _drive(simulation, goal, seconds: float, on_tick: Callable) -> None:
    """Each subunit runs its local tracking decision toward ``goal`` for ``seconds``.

    The pumps run as ``goal.jam`` says. ``on_tick`` sees each state the ticks reach.
    """
    ticks = round(seconds / simulation.parameters.control_period_s)
    control_loop(
        simulation,
        holding(goal),
        ticks,
        lambda state, status, eta, goal: on_tick(state),
        goal=goal,
    )


def grasp(trial: Trial) -> Result:
    """Approach in a C, conform, jam (or not), then pull the object away (Fig 8, §V-B).

    The paper's sequence: "approach an object, conform to it, secure the grasp by
    jamming, and pull". The robot first forms a C where it starts, its mouth toward the
    object (the shape law, Fig 9c: "forming a C-shape is useful for grasping"). Then its
    subunits run the paper's target tracking toward the object, lifters vibrating, so
    the soft C closes on it and presses; in the jammed condition the pumps then run
    while it keeps pressing; then the target moves behind the robot and the whegs pull.
    The load cell's maximum reading during the pull is the trial's pull force; its
    whole reading is the force curve.
    """
    jammed = bool(trial.parameters["jammed"])
    scale = float(trial.parameters.get("time_scale", 1.0))
    simulation = build_simulation(trial.options)
    object_m = simulation.arena.default_target_m
    period_s = simulation.parameters.control_period_s
    times, forces = [], []

    def record(state) -> None:
        # Each phase starts from the state the last one ended in: read it once.
        if state.time_s > (times[-1] if times else 0.0):
            times.append(state.time_s)
            forces.append(state.readouts["load_cell_force_n"])

    start = simulation.state()
    centre = start.positions_m.mean(axis=0)
    mouth_rad = math.atan2(object_m[1] - centre[1], object_m[0] - centre[0])
    c_shape = ShapeTask(
        "c",
        simulation.robot_parameters.subunit_spacing_m,
        (float(centre[0]), float(centre[1])),
        orientation_rad=mouth_rad,  # the C's mouth (its outline's +x) to the object
    )
    c_shape.start(start)
    formed = control_loop(
        simulation,
        c_shape.update,
        round(C_SHAPE_S / period_s),  # not shortened by --quick: cheap, and needed
        lambda state, status, eta, goal: record(state),
    )
    shape_rms_m = c_shape.update(formed).metrics["shape_rms_m"]
    toward = TrackingGoal(target_m=object_m, lifters="vibrate", jam=False)
    _drive(simulation, toward, APPROACH_S * scale, record)
    pull_starts_s = simulation.time_s
    if jammed:
        _drive(simulation, replace(toward, jam=True), JAM_HOLD_S, record)
        pull_starts_s = simulation.time_s
    away = TrackingGoal(target_m=PULL_TARGET_M, lifters="vibrate", jam=jammed)
    _drive(simulation, away, PULL_S * scale, record)
    pulling = [f for t, f in zip(times, forces, strict=True) if t > pull_starts_s]
    summary = {
        "max_pull_force_n": max(pulling),
        "c_shape_rms_m": shape_rms_m,
        "pull_starts_s": pull_starts_s,
        "jam_level_at_pull": simulation.jam_level,
        "final_positions_m": simulation.state().positions_m.tolist(),
    }
    return summary, {"time_s": thin(times), "load_cell_force_n": thin(forces)}


# --- compression of a C shape (Fig 7) ----------------------------------------------

SHAPE_TIME_S = 120.0
"""Longest time to form the C before the test starts from wherever it got to."""
PLATE_SPEED_MPS = 0.01
"""The plates close at 1 cm/s each side: slow against the loop's dynamics, so the
reading is quasi-static (a 2 cm interval takes 1 s, ten control periods)."""
COMPRESSION_M = 0.2
"""Plate travel after first contact: the paper's curves span about 20 cm (Fig 7b, c)."""
CONTACT_FORCE_N = 0.05
"""A plate touches the robot once it reads more than this."""
STIFFNESS_INTERVAL_M = 0.02
"""Average stiffness is the mean slope over 2 cm intervals (§V-A, Fig 7)."""


def compression(trial: Trial) -> Result:
    """Form a C, jam it (or not), close two plates on it; force against displacement.

    The subunits stop (unpowered, as on the test platform) once the C is formed; in the
    jammed condition the pumps then run for the full transition before the plates move.
    """
    jammed = bool(trial.parameters["jammed"])
    scale = float(trial.parameters.get("time_scale", 1.0))
    options = trial.options
    simulation, task = build(options)
    n = simulation.subunit_count
    period_s = simulation.parameters.control_period_s
    state = control_loop(
        simulation, task.update, round(SHAPE_TIME_S * scale / period_s)
    )
    shape_rms_m = task.update(state).metrics["shape_rms_m"]
    still = np.zeros(n, dtype=np.int8)
    stopped = np.ones(n, dtype=bool)
    pumps = np.full(n, jammed)
    for _ in range(round(JAM_HOLD_S / period_s)):
        simulation.step(still, pumps, stopped)
    arena = simulation.arena
    arena.plate_speed_mps = PLATE_SPEED_MPS
    gaps, forces = [], []
    contact_gap_m = None
    limit = round(2.0 * arena.initial_gap_m / (2 * PLATE_SPEED_MPS) / period_s)
    for _ in range(limit):
        state = simulation.step(still, pumps, stopped)
        gap, force = state.readouts["plate_gap_m"], state.readouts["plate_force_n"]
        if contact_gap_m is None and force > CONTACT_FORCE_N:
            contact_gap_m = gap
        if contact_gap_m is not None:
            gaps.append(contact_gap_m - gap)
            forces.append(force)
            if contact_gap_m - gap >= COMPRESSION_M:
                break
    arena.plate_speed_mps = 0.0
    displacement = np.array(gaps)
    force_n = np.array(forces)
    summary = {
        "shape_rms_m": shape_rms_m,
        "contact_gap_m": contact_gap_m,
        "average_stiffness_n_per_m": average_stiffness(displacement, force_n),
        "max_force_n": float(force_n.max()) if len(force_n) else 0.0,
    }
    return summary, {"displacement_m": thin(gaps), "force_n": thin(forces)}


def average_stiffness(displacement_m: np.ndarray, force_n: np.ndarray) -> float:
    """Mean slope of force against displacement over 2 cm intervals (§V-A).

    The force is read at every 2 cm of displacement (interpolated); the slopes between
    successive readings are averaged. Over equal intervals that mean is the secant
    (F(last mark) − F(0)) / displacement, so a curve that loses contact before its end
    reads low: the compression procedure presses past contact throughout.
    """
    if len(displacement_m) < 2 or displacement_m[-1] < STIFFNESS_INTERVAL_M:
        return math.nan
    order = np.argsort(displacement_m, kind="stable")
    marks = np.arange(0.0, displacement_m[-1] + 1e-12, STIFFNESS_INTERVAL_M)
    readings = np.interp(marks, displacement_m[order], force_n[order])
    return float(np.mean(np.diff(readings) / STIFFNESS_INTERVAL_M))


PROCEDURES: dict[str, Callable[[Trial], Result]] = {
    "scenario": scenario,
    "distributed": distributed,
    "grasp": grasp,
    "compression": compression,
}
"""Procedures by name, as a ``Trial`` refers to them."""
