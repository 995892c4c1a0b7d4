"""The PettingZoo env's bus backend: a running ``bcsr world --clock lockstep --serve``.

The env speaks for every agent and for the coordinator, over the same protocol
(``bcsr.agents.protocol``) as the agent and coordinator processes: it holds each live
subunit's liveliness token and the coordinator's, publishes each live subunit's command
and the coordinator's goal for every state frame, and starts each episode with a reset.
A subunit the env fails loses its token, as a killed agent does, and the world fails it.
Until the world notices, the subunit has no command, and a lockstep world stops a
subunit without one for the tick exactly as a failed one, so the run does not depend on
when the token's removal arrives.
"""

import atexit
import itertools
import threading
import time
from typing import Any

import numpy as np
import zenoh

from bcsr.agents import protocol
from bcsr.agents.bus import BusOptions, Inbox, guarded, open_session
from bcsr.agents.policy import Goal
from bcsr.world.physics.simulation import WorldState
from bcsr.world.rendering import Scenery, Wall
from bcsr.world.runtime.frames import world_state
from bcsr.world.scenario import ScenarioOptions, build_arena


class BusBackend:
    """Steps a world process over zenoh, speaking for the agents and the coordinator."""

    def __init__(self, scenario: ScenarioOptions, options: dict[str, Any]) -> None:
        self.subunits = scenario.subunits
        self.subunit_spacing_m = scenario.robot.subunit_spacing_m
        self._walls = build_arena(scenario).walls()
        self.timeout_s = float(options["timeout_s"])
        self.endpoint = options["connect"]
        self.keys = protocol.Keys(options["robot"])
        self.dropped = 0
        self.max_ticks = 1
        self._condition = threading.Condition()
        self._frames: dict[int, protocol.StateFrame] = {}
        self._episode = 0
        self._episodes = itertools.count(time.time_ns() // 1000 % 2**40 + 1)
        self._frame: protocol.StateFrame | None = None
        self._failed: set[int] = set()
        self._goals_sent = 0
        self._ticks_answered = 0
        self._world_up = False
        self._closed = False
        self._episode_open = False
        self._last_goal: Goal | None = None
        self._refusal = ""
        try:
            credentials = options.get("credentials")
            self.session = open_session(
                BusOptions(
                    connect=(self.endpoint,),
                    robot=self.keys.robot,
                    credentials_file=None if credentials is None else str(credentials),
                ),
                give_up_after_s=self.timeout_s,
            )
        except ValueError as error:  # unreadable credentials
            raise ValueError(f"bcsr_v1 backend='bus': {error}") from None
        except ConnectionError as error:
            raise ConnectionError(
                f"bcsr_v1 backend='bus': no zenoh peer at {self.endpoint} ({error}); "
                "start `bcsr world --clock lockstep --serve` there first"
            ) from None
        self._world = Inbox(keep_latest=True, condition=self._condition)
        # Callbacks run on zenoh's own threads (not indirect): zenoh-python's indirect
        # callbacks run on Python threads that keep the interpreter from exiting while
        # the session is open, and a user's script may end without env.close().
        self._declared: list[Any] = [
            self.session.declare_subscriber(
                self.keys.state,
                zenoh.handlers.Callback(
                    guarded(self._on_state, self._error), indirect=False
                ),
            ),
            self.session.liveliness().declare_subscriber(
                self.keys.alive_world,
                zenoh.handlers.Callback(self._world.callback, indirect=False),
                history=True,
            ),
            self.session.declare_subscriber(
                self.keys.event,
                zenoh.handlers.Callback(
                    guarded(self._on_event, self._error), indirect=False
                ),
            ),
            self.session.liveliness().declare_token(self.keys.alive_coordinator),
        ]
        # Every tick sends N commands and a goal at once from this one session: with
        # zenoh's default congestion control (drop) a burst can lose some, and the
        # world would stop those subunits for the tick. Blocking never loses one.
        block = zenoh.CongestionControl.BLOCK
        self._resets = self.session.declare_publisher(
            self.keys.reset, congestion_control=block
        )
        self._goals = self.session.declare_publisher(
            self.keys.goal, express=True, congestion_control=block
        )
        self._commands = [
            self.session.declare_publisher(
                self.keys.command(i), express=True, congestion_control=block
            )
            for i in range(self.subunits)
        ]
        self._encoders = [protocol.CommandEncoder(i) for i in range(self.subunits)]
        self._tokens: dict[int, Any] = {}
        self._declared.append(
            self._resets.declare_matching_listener(
                zenoh.handlers.Callback(self._notify_matching, indirect=False)
            )
        )
        atexit.register(self.close)  # leave the bus cleanly if the user never closes
        self._await_world()

    # ------------------------------------------------------------ bus
    def _error(self, error: Exception) -> None:
        with self._condition:
            self.dropped += 1

    def _on_state(self, sample: zenoh.Sample) -> None:
        frame = protocol.decode_state(sample.payload.to_bytes()).message
        with self._condition:
            if frame is None:
                self.dropped += 1
            elif frame.episode == self._episode:
                self._frames[frame.seq] = frame
                self._condition.notify_all()

    def _notify_matching(self, _status: Any) -> None:
        with self._condition:
            self._condition.notify_all()

    def _on_event(self, sample: zenoh.Sample) -> None:
        event = protocol.decode_event(sample.payload.to_bytes()).message
        if event is None or event.kind != "refused":
            return
        with self._condition:
            if event.detail.startswith(f"reset {self._episode}: "):
                self._refusal = event.detail.split(": ", 1)[1]
                self._condition.notify_all()

    def _world_is_up(self) -> bool:
        item = self._world.get(0)
        if item is not None:
            self._world_up = item[2] == zenoh.SampleKind.PUT
        return self._world_up

    def _world_hears_resets(self) -> bool:
        # zenoh-python's stub types matching_status as a bool; it is a MatchingStatus.
        status: Any = self._resets.matching_status
        return bool(status.matching)

    def _await_world(self) -> None:
        # The world's token can arrive before its reset subscriber's declaration (under
        # access control a router checks that first), and a reset put with no matching
        # subscriber is lost: so wait for both, the subscriber through zenoh's matching
        # status.
        deadline = time.monotonic() + self.timeout_s
        while not (self._world_is_up() and self._world_hears_resets()):
            if time.monotonic() > deadline:
                self.close()
                raise ConnectionError(
                    f"bcsr_v1 backend='bus': no world for robot {self.keys.robot!r} at "
                    f"{self.endpoint} within {self.timeout_s:g} s; start `bcsr world "
                    f"--clock lockstep --serve --robot {self.keys.robot}` first"
                )
            self._world.wait(min(0.1, max(0.0, deadline - time.monotonic())))

    def _await_frame(self, seq: int | None) -> protocol.StateFrame:
        """Frame ``seq`` of this episode (None: its first), or a clear error."""
        deadline = time.monotonic() + self.timeout_s
        with self._condition:
            while True:
                if seq is None and self._frames:
                    seq = min(self._frames)
                if self._refusal:
                    refusal, self._refusal = self._refusal, ""
                    raise ValueError(
                        f"bcsr_v1 backend='bus': the world for robot "
                        f"{self.keys.robot!r} refused the episode: {refusal}"
                    )
                if seq is not None and seq in self._frames:
                    frame = self._frames.pop(seq)
                    self._frames = {k: v for k, v in self._frames.items() if k > seq}
                    return frame
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    raise TimeoutError(
                        f"bcsr_v1 backend='bus': no state frame from the world for "
                        f"robot {self.keys.robot!r} within {self.timeout_s:g} s; is "
                        "`bcsr world --clock lockstep --serve` still running, with "
                        f"--subunits {self.subunits} and no other env on it? (its "
                        "log says why it refused a reset)"
                    )
                self._condition.wait(remaining)

    def _set_tokens(self, live: set[int]) -> None:
        """Hold exactly the live subunits' liveliness tokens."""
        for subunit in sorted(set(self._tokens) - live):
            self._tokens.pop(subunit).undeclare()
        for subunit in sorted(live - set(self._tokens)):
            self._tokens[subunit] = self.session.liveliness().declare_token(
                self.keys.alive_agent(subunit)
            )

    @property
    def _frame_seq(self) -> int:
        """The current frame's number (the env resets before it steps)."""
        if self._frame is None:
            raise RuntimeError("no frame yet: reset the env first")
        return self._frame.seq

    def _publish(self, eta: np.ndarray, pumps: np.ndarray, safe_stop: bool) -> None:
        seq = self._frame_seq
        for subunit in range(self.subunits):
            if subunit in self._failed:
                continue
            self._commands[subunit].put(
                self._encoders[subunit].encode(
                    self._ticks_answered,
                    seq,
                    int(eta[subunit]),
                    bool(pumps[subunit]),
                    safe_stop,
                )
            )
        self._ticks_answered += 1

    def _publish_goal(self, goal: Goal, done: bool) -> None:
        message = protocol.goal_message(self._goals_sent, self._frame_seq, goal, done)
        self._goals.put(protocol.encode(message))
        self._goals_sent += 1

    # ------------------------------------------------------------ backend
    def reset(self, scenario: ScenarioOptions) -> WorldState:
        """Start an episode of ``scenario`` on the world; its first state."""
        if scenario.subunits != self.subunits:
            raise ValueError("the scenario changed its number of subunits")
        self._failed = set(scenario.failed)
        self._set_tokens(set(range(self.subunits)) - self._failed)
        with self._condition:
            self._episode = next(self._episodes)
            self._frames.clear()
        reset = protocol.ResetMessage(
            seq=self._episode,
            seed=int(scenario.seed or 0),
            max_ticks=int(self.max_ticks),
            failed=sorted(self._failed),
            arena=scenario.arena,
            corridor_width_m=scenario.corridor_width_m,
            start=scenario.start,
            start_jammed=scenario.start_jammed,
            robot_params=dict(scenario.robot_params),
            subunits=self.subunits,
            rotation_deg=scenario.rotation_deg,
        )
        self._resets.put(protocol.encode(reset))
        self._episode_open, self._last_goal = True, None
        self._frame = self._await_frame(None)
        if self._frame.subunit_count != self.subunits:
            raise ValueError(
                f"the world for robot {self.keys.robot!r} has "
                f"{self._frame.subunit_count} subunits; this env was made with "
                f"subunits={self.subunits}: start the world with --subunits "
                f"{self.subunits}"
            )
        return world_state(self._frame)

    def step(self, eta: np.ndarray, pumps: np.ndarray, goal: Goal) -> WorldState:
        """Answer the current frame for every live subunit and the coordinator."""
        self._publish(eta, pumps, safe_stop=False)
        self._publish_goal(goal, done=False)
        self._last_goal = goal
        self._frame = self._await_frame(self._frame_seq + 1)
        return world_state(self._frame)

    def fail(self, subunit_ids: tuple[int, ...]) -> None:
        """These subunits' agents leave, as killed ones would."""
        self._failed |= set(subunit_ids)
        self._set_tokens(set(self._tokens) - self._failed)

    def end_episode(self, goal: Goal) -> None:
        """Answer the last frame with safe stops and a done goal: the episode ends."""
        if self._frame is None or not self._episode_open:
            return
        zeros = np.zeros(self.subunits, dtype=np.int8)
        self._publish(zeros, zeros.astype(bool), safe_stop=True)
        self._publish_goal(goal, done=True)
        self._episode_open = False

    def walls(self) -> list[Wall]:
        """The arena's walls, for pictures (the world has the same arena)."""
        return self._walls

    def scenery(self) -> Scenery:
        """Moving scenery is not on the bus; the env's tasks have none."""
        return []

    def close(self) -> None:
        """Leave the bus: the world sees every agent and the coordinator go."""
        if self._closed:
            return
        self._closed = True
        atexit.unregister(self.close)
        if self._episode_open and self._last_goal is not None:
            self.end_episode(self._last_goal)  # else the world sees us leave
        self._set_tokens(set())
        for declared in self._declared:
            declared.undeclare()
        self._declared = []
        self.session.close()
