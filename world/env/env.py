"""The boundary-constrained modular soft robot as a PettingZoo parallel env.

```python
from bcsr.world import bcsr_v1

env = bcsr_v1.parallel_env(subunits=12, align=True)
observations, infos = env.reset(seed=0)
while env.agents:
    actions = {agent: env.action_space(agent).sample() for agent in env.agents}
    observations, rewards, terminations, truncations, infos = env.step(actions)
env.close()
```

A loop of N rigid subunits fixed to a granule-filled membrane, each with a wheg that
drives forward or backward along its fixed outward heading, or is stowed while the
subunit vibrates (a *lifter*). Each subunit is an agent and chooses its η every control
tick (0.1 s). The physics is the world process's (``bcsr.world.physics.simulation``):
the same options and seed give the same run as ``bcsr sim`` and ``bcsr launch --clock
lockstep``. The paper's own controller is ``bcsr_v1.baseline_action``.

- **Agents**: ``subunit_0`` … ``subunit_{N-1}`` in loop order (N = ``subunits``).
- **Actions**: ``Discrete(3)``, η + 1: 0 drives backward (push), 1 lifts (η = 0: wheg
  stowed, vibrating), 2 drives forward (pull).
- **Observations**: ``Box`` of 18 float64 entries, what the subunit itself can know
  (``world.observation.FIELDS``).
- **State**: ``Box`` of 8N + 4 float64: per subunit x, y (m), heading (rad), vx, vy
  (m/s), failed, desired x, y (m; 0 for tracking); then jam level, time (s) and the
  target x, y (m).
- **Reward**: shared by the team, the progress of one tick in metres.
- **Termination**: Algorithm 1's stop condition (a subunit within 15 cm of the target),
  or the shape settled or stalled (``bcsr.world.coordinator.tasks.shape``); a subunit
  whose failure the schedule reaches is terminated alone. Subunits failed from step 0
  are never in ``env.agents``.
- **Truncation**: after ``max_cycles`` ticks.

**Observation** (``world.observation.FIELDS``, indices in ``world.observation.INDEX``):
the subunit's heading relative to the target direction α (from the robot's centre of
geometry, Fig 3b), its distance to the target, its velocity over the last tick in its
own frame, its two ring neighbours' positions in its own frame, the jam level, for
shapes the offset to its desired position in its own frame, the world clock, and the
coordinator's broadcast: Algorithm 1's lifter behaviour (vibrate, align, rock), whether
a goal has arrived yet, and the pump switch. As on the real robot, the broadcast goal is
computed from the previous tick's state, so at reset there is none.

**Reward.** Tracking: how much closer the robot's centre of geometry came to the target
this tick (m). Shapes: how much the RMS distance of the subunits from their desired
positions fell this tick (m). Every agent gets the same.

**Infos** (each agent, every step): ``normalised_alignment`` (NA, eq 7), ``f_active``
(eq 12), both against the target direction (for shapes, against +x), and
``distance_m`` (tracking: centre to target) or ``shape_rms_m`` (shapes).

**Options** (keywords of ``parallel_env``; an unknown or invalid one is a ``ValueError``
naming it). The scenario's options have the names they have everywhere
(``bcsr.world.scenario.ScenarioOptions``; ``bcsr sim --help`` gives the same as
flags):

- ``subunits`` (12): N ≥ 6 (even for a line start).
- ``arena`` (``"open"``): ``"open"``, ``"corridor"`` (a corridor narrower than the
  robot, ``corridor_width_m`` wide, 0.4 m; lifters rock at 0.2 Hz there unless
  ``rock`` says otherwise), ``"cube"``, ``"cylinder"`` (an object on a load cell) or
  ``"plates"`` (compression plates).
- ``shape`` (None): ``"circle"``, ``"line"``, ``"c"`` or ``"triangle"``: form it
  instead of tracking a target.
- ``target_m`` (None): the target (x, y) in metres; None is the arena's (1.5 m
  beyond the starting circle on the open floor, past the exit in the corridor); for
  shapes, the shape's centre (None: where the robot starts).
- ``align`` (False): Algorithm 1 broadcasts "align" to lifters while NA <
  NA_desired scaled to N (``na_desired``, 0.8 at N = 12); ``cost``
  (``"linearised"``): the role rule, eq (5), or ``"exact"``, eq (4).
- ``jam`` (``"never"``): ``"auto"`` jams by Algorithm 1's rule (once NA ≥ NA_desired
  scaled to N, then stays jammed), ``"never"``, or ``"always"`` (every pump on from
  the start, and Algorithm 1 treats the robot as jammed: no alignment);
  ``start_jammed`` (False): start fully jammed, and stay so.
- ``start`` (``"circle"``): ``"circle"`` or ``"line"``.
- ``rotation_deg`` (None): the robot's initial rotation in degrees (subunit 0 heads
  along it, the others follow counter-clockwise), as ``bcsr sim --rotation``; None:
  drawn from each reset's seed.
- ``robot_params`` ({}): robot parameters that differ from the defaults
  (``bcsr.world.physics.parameters.RobotParameters``), as a mapping or the path of a
  JSON or TOML file, as ``bcsr sim --robot-params``.

and the env's own:

- ``failures`` (None): ``{step: [subunit ids]}``; those subunits fail after that many
  steps (0: from the start) and leave ``env.agents``. A failed subunit neither drives
  nor vibrates, and its pump is off.
- ``max_cycles`` (3000, 300 s): ticks before truncation.
- ``render_mode`` (None): ``"rgb_array"`` (``render()`` returns a 480 × 480 × 3 uint8
  picture) or ``"human"`` (a matplotlib window).
- ``backend`` (``"local"``): ``"local"`` steps the physics in this process; ``"bus"``
  steps a running ``bcsr world --clock lockstep --serve`` over zenoh (``connect``,
  default ``tcp/127.0.0.1:7447``; ``robot``, default ``"robot"``; ``timeout_s``, 10 s;
  ``credentials``, the env role's file from ``bcsr keys`` for a secure world),
  taking the part of every agent and of the coordinator, so a policy developed here runs
  unchanged against the distributed world or a hardware bridge.

``reset(seed=s)`` starts from the robot turned by the angle ``bcsr sim --seed s`` uses
(unless ``rotation_deg`` fixes it); ``reset()`` without a seed draws the next episode's
seed from the last one given.

**Version history**

- v0: first release. Since bcsr 0.2 its options have the scenario's names
  (``subunits``, ``target_m``, ``arena``, ``corridor_width_m``; no ``task``): the
  dynamics are unchanged.
- v1 (bcsr 0.3): the calibrated model of the robot's dynamics (docs/physics.md,
  Calibration). Results from v0 are not comparable; ``bcsr_v0`` is retired and says so.
"""

import dataclasses
from typing import TYPE_CHECKING, Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv
from pettingzoo.utils import conversions

from bcsr.agents.policy import Goal
from bcsr.agents.tracking import tracking_eta
from bcsr.world import rendering
from bcsr.world.coordinator import algorithm1
from bcsr.world.coordinator.tasks import ShapeTask, Task, TrackingTask
from bcsr.world.env import observation as local
from bcsr.world.env.options import RENDER_MODES, check_options
from bcsr.world.env.window import Window, check_display
from bcsr.world.physics.simulation import SEED_MAX, WorldState
from bcsr.world.scenario import build_task

if TYPE_CHECKING:  # each backend is imported only when an env uses it
    from bcsr.world.env.bus_backend import BusBackend
    from bcsr.world.env.local_backend import LocalBackend

_INTEGER_TYPES = (int, np.integer)
_PLAIN_INTEGER_TYPES = frozenset(
    (int, np.int8, np.int16, np.int32, np.int64, np.uint8, np.uint16, np.uint32)
)
"""Action types the step checks in one go; anything else is checked one by one."""


def _agent(index: int) -> str:
    return f"subunit_{index}"


class BcsrEnv(ParallelEnv):
    """The robot as a native PettingZoo ``ParallelEnv``: see the module docstring."""

    metadata: dict[str, Any] = {
        "name": "bcsr_v1",
        "render_modes": list(RENDER_MODES),
        "render_fps": 10,
        "is_parallelizable": True,
    }

    def __init__(self, **options: Any) -> None:
        self.options, self._scenario, self._schedule = check_options(options)
        subunits = self._scenario.subunits
        self.max_cycles = int(self.options["max_cycles"])
        self.render_mode = self.options["render_mode"]
        if self.render_mode == "human":
            check_display()
        self.jam_mode = self.options["jam"]
        self.possible_agents = [_agent(i) for i in range(subunits)]
        self.agents: list[str] = []
        self._index = {agent: i for i, agent in enumerate(self.possible_agents)}
        self._observation_space = spaces.Box(local.LOW, local.HIGH, dtype=np.float64)
        self._action_space = spaces.Discrete(3)
        self.state_space = spaces.Box(
            -np.inf, np.inf, shape=(8 * subunits + 4,), dtype=np.float64
        )
        self._backend: LocalBackend | BusBackend
        if self.options["backend"] == "bus":
            from bcsr.world.env import bus_backend

            self._backend = bus_backend.BusBackend(self._scenario, self.options)
        else:
            from bcsr.world.env import local_backend

            self._backend = local_backend.LocalBackend(self._scenario)
        self.period_s = self._scenario.simulation.control_period_s
        self._seeds = np.random.default_rng()
        self._window: Window | None = None
        self._state: WorldState | None = None

    # ------------------------------------------------------------ spaces
    def observation_space(self, agent: str) -> spaces.Box:
        """The same Box object for every agent (see ``world.observation.FIELDS``)."""
        return self._observation_space

    def action_space(self, agent: str) -> spaces.Discrete:
        """The same ``Discrete(3)`` object for every agent: η + 1."""
        return self._action_space

    # ------------------------------------------------------------ episode
    def reset(
        self, seed: int | None = None, options: dict | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, dict]]:
        """Start an episode; ``options`` is accepted for the API and ignored."""
        if seed is not None:
            if (
                isinstance(seed, bool)
                or not isinstance(seed, int | np.integer)
                or not 0 <= seed <= SEED_MAX
            ):
                raise ValueError(
                    f"seed must be an integer in 0..{SEED_MAX}, got {seed!r}"
                )
            self._seeds = np.random.default_rng(seed)
            episode_seed = int(seed)
        else:
            episode_seed = int(self._seeds.integers(2**31 - 1))
        scenario = dataclasses.replace(self._scenario, seed=episode_seed)
        # Fixed for the episode: a bus world learns it with the reset.
        self._episode_cycles = self._backend.max_ticks = self.max_cycles
        state = self._backend.reset(scenario)
        self._task: Task = build_task(scenario)
        self._task.start(state)
        self._failed = state.failed.copy()
        self._desired = None
        if isinstance(self._task, ShapeTask):
            self._desired = self._task.assigned_m
            self._target = tuple(self._desired.mean(axis=0).tolist())
        elif isinstance(self._task, TrackingTask):
            self._target = self._task.target_m
        self._status = self._task.update(state)
        self._goal: Goal | None = None  # the goal the subunits act on: none yet
        self._previous_positions = state.positions_m
        self._state = state
        self._eta = np.zeros(len(self.possible_agents), dtype=np.int8)
        self.cycles = 0
        self.agents = [
            a
            for a, failed in zip(self.possible_agents, self._failed, strict=True)
            if not failed
        ]
        observations = self._observe(state)
        info = self._info(state)
        result = (
            {agent: observations[self._index[agent]] for agent in self.agents},
            {agent: dict(info) for agent in self.agents},
        )
        if self._status.done:  # already there: as bcsr sim, the run ends at once
            self.agents = []
            self._backend.end_episode(self._with_jam_mode(self._status.goal))
        if self.render_mode == "human":
            self.render()
        return result

    def step(self, actions: dict[str, Any]):
        """Apply every live agent's action for one tick and advance the physics."""
        if not self.agents:
            return {}, {}, {}, {}, {}
        eta = self._eta_of(actions)
        if len(actions) > len(self.agents):  # actions for agents gone are ignored
            unknown = set(actions) - set(self._index)
            if unknown:
                raise ValueError(
                    f"actions for unknown agents: {', '.join(sorted(unknown))}"
                )
        live = ~self._failed
        pumps = live & self._pumps_on()
        acting = list(self.agents)
        # The coordinator's goal from the current frame: over the bus, the world
        # waits for it and relays it with the next frame, as it does here.
        broadcast = self._with_jam_mode(self._status.goal)
        state = self._backend.step(eta, pumps, broadcast)
        self.cycles += 1
        newly_failed = self._schedule.get(self.cycles, ())
        if newly_failed:
            self._backend.fail(newly_failed)
            self._failed[list(newly_failed)] = True
        np.copyto(state.failed, self._failed)  # over the bus, ours before the world's
        previous = self._status
        self._goal = broadcast
        self._status = self._task.update(state)
        reward = self._progress(previous, self._status)
        assert self._state is not None  # reset() came first: agents are live
        self._previous_positions = self._state.positions_m
        self._state, self._eta = state, eta
        observations = self._observe(state)
        done = self._status.done
        out_of_time = self.cycles >= self._episode_cycles
        failing = {_agent(i) for i in newly_failed}
        info = self._info(state)
        if len(acting) == len(self.possible_agents):  # the usual: nobody failed yet
            agent_observations = dict(zip(acting, observations, strict=True))
        else:
            agent_observations = {a: observations[self._index[a]] for a in acting}
        result = (
            agent_observations,
            dict.fromkeys(acting, reward),
            {agent: done or agent in failing for agent in acting}
            if failing
            else dict.fromkeys(acting, done),
            {
                agent: out_of_time and not done and agent not in failing
                for agent in acting
            }
            if failing
            else dict.fromkeys(acting, out_of_time and not done),
            {agent: dict(info) for agent in acting},
        )
        if done or out_of_time:
            self.agents = []
            self._backend.end_episode(self._with_jam_mode(self._status.goal))
        elif failing:
            self.agents = [a for a in acting if a not in failing]
            if not self.agents:  # every subunit failed: nobody is left to act
                self._backend.end_episode(self._with_jam_mode(self._status.goal))
        if self.render_mode == "human":
            self.render()
        return result

    def _eta_of(self, actions: dict[str, Any]) -> np.ndarray:
        """Every subunit's η from the live agents' actions (0 for the failed)."""
        if len(self.agents) == len(self.possible_agents):
            # The usual step: every agent acts; checked in one go, and one by one
            # below only to say what is wrong. Only plain integers: numpy would
            # take a True among them as 1, and a 0-d array as its value (a missing
            # action is None here).
            values = [actions.get(agent) for agent in self.agents]
            if _PLAIN_INTEGER_TYPES.issuperset(map(type, values)):
                chosen = np.array(values)  # an object array if an int is huge
                if chosen.dtype.kind in "iu" and 0 <= chosen.min() <= chosen.max() <= 2:
                    return (chosen - 1).astype(np.int8)
        eta = np.zeros(len(self.possible_agents), dtype=np.int8)
        for agent in self.agents:
            try:
                action = actions[agent]
            except KeyError:
                raise ValueError(f"no action for {agent}") from None
            if (
                isinstance(action, bool)
                or not isinstance(action, _INTEGER_TYPES)
                or not 0 <= action <= 2
            ):
                raise ValueError(
                    f"action for {agent} must be 0, 1 or 2 (η + 1), got {action!r}"
                )
            eta[self._index[agent]] = int(action) - 1
        return eta

    def _pumps_on(self) -> bool:
        if self.jam_mode == "always":
            return True
        if self.jam_mode == "never":
            return False
        return self._goal is not None and self._goal.jam

    def _with_jam_mode(self, goal: Goal) -> Goal:
        """The broadcast goal, its pump switch as the ``jam`` option says."""
        if self.jam_mode == "always" and not goal.jam:
            return dataclasses.replace(goal, jam=True)
        return goal

    def _progress(self, before, after) -> float:
        key = "shape_rms_m" if isinstance(self._task, ShapeTask) else "distance_m"
        return float(before.metrics[key] - after.metrics[key])

    def _observe(self, state: WorldState) -> np.ndarray:
        return local.local_observations(
            state.positions_m,
            state.headings_rad,
            self._previous_positions,
            self.period_s,
            state.jam_level,
            state.time_s,
            self._target,
            self._goal,
            self._desired,
        )

    def _info(self, state: WorldState) -> dict[str, float]:
        metrics = self._status.metrics
        if isinstance(self._task, TrackingTask):
            return {
                "normalised_alignment": metrics["normalised_alignment"],
                "f_active": metrics["f_active"],
                "distance_m": metrics["distance_m"],
            }
        return {
            "normalised_alignment": algorithm1.normalised_alignment_of(
                state.headings_rad, 0.0
            ),
            "f_active": algorithm1.active_driving_fraction(
                state.headings_rad, 0.0, ~state.failed
            ),
            "shape_rms_m": metrics["shape_rms_m"],
        }

    def state(self) -> np.ndarray:
        """The global state (see the module docstring's table)."""
        if self._state is None:
            raise RuntimeError("call reset() before state()")
        state = self._state
        n = len(self.possible_agents)
        velocity = (state.positions_m - self._previous_positions) / self.period_s
        per_subunit = np.zeros((n, 8))
        per_subunit[:, 0:2] = state.positions_m
        per_subunit[:, 2] = state.headings_rad
        per_subunit[:, 3:5] = velocity
        per_subunit[:, 5] = state.failed
        if self._desired is not None:
            per_subunit[:, 6:8] = self._desired
        tail = [state.jam_level, state.time_s, *self._target]
        return np.concatenate([per_subunit.reshape(-1), tail])

    # ------------------------------------------------------------ pictures
    def render(self) -> np.ndarray | None:
        """``rgb_array``: the picture as (480, 480, 3) uint8; ``human``: show it."""
        if self.render_mode is None:
            import warnings

            warnings.warn(
                "render() without a render_mode: pass render_mode='rgb_array' or "
                "'human' to parallel_env",
                stacklevel=2,
            )
            return None
        if self._state is None:
            raise RuntimeError("call reset() before render()")
        picture = np.asarray(self._picture(self._state))
        if self.render_mode == "rgb_array":
            return picture
        self._show(picture)
        return None

    def _picture(self, state: WorldState):
        hinges = rendering.hinge_positions_m(
            state.positions_m, state.headings_rad, self._backend.subunit_spacing_m
        )
        if isinstance(self._task, TrackingTask):
            alpha = algorithm1.target_direction_rad(state.positions_m, self._target)
            lifters = [
                tracking_eta(h - alpha) == 0 for h in state.headings_rad.tolist()
            ]
            target = self._target
        else:
            lifters = (self._eta == 0).tolist()
            target = None
        info = self._info(state)
        label = (
            f"t = {state.time_s:5.1f} s   jam {state.jam_level:.2f}   "
            f"NA {info['normalised_alignment']:.2f}"
        )
        walls = self._backend.walls()
        others = [np.array([self._target])] + [np.array(w) for w in walls]
        scene = rendering.Scene(
            positions_m=state.positions_m,
            headings_rad=state.headings_rad,
            hinges_m=hinges,
            eta=self._eta.tolist(),
            lifters=lifters,
            failed=state.failed.tolist(),
            jam_level=state.jam_level,
            label=label,
            target_m=target,
            desired_positions_m=self._desired,
            walls=walls,
            scenery=self._backend.scenery(),
        )
        return rendering.draw(scene, rendering.view_box(state.positions_m, others))

    def _show(self, picture: np.ndarray) -> None:
        if self._window is None:
            self._window = Window(self.metadata["render_fps"])
        self._window.show(picture)

    def close(self) -> None:
        """Close the window (human mode) and the backend."""
        if self._window is not None:
            self._window.close()
            self._window = None
        self._backend.close()


def parallel_env(**options: Any) -> BcsrEnv:
    """The env as a native PettingZoo ``ParallelEnv`` (options: module docstring)."""
    return BcsrEnv(**options)


raw_env = parallel_env
"""PettingZoo's name for the unwrapped env."""


def env(**options: Any):
    """The same env stepped one agent at a time (PettingZoo's AEC API)."""
    return conversions.parallel_to_aec(parallel_env(**options))
