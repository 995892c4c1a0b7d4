"""``bcsr coordinator``: publishes goals only, never a single subunit's η.

For each state frame it runs the task's coordinator rule (``world.tasks``): Algorithm
1's mode switch from NA, jamming, the target direction α, or a shape's desired
positions; detects the stop condition; and at the end publishes the outcome.
"""

import argparse
import logging
import math
import signal
import sys
import time
from collections.abc import Sequence

import numpy as np
import zenoh

from agents import protocol
from agents.bus import (
    Inbox,
    add_process_arguments,
    bus_options,
    configure_logging,
    open_session,
)
from agents.policy import TrackingGoal
from launch.options import add_task_arguments, scenario_from_arguments
from world.options import add_world_arguments
from world.scenario import build_task
from world.simulation import WorldState
from world.tasks import Task

log = logging.getLogger("bcsr.coordinator")

LINGER_S = 10.0
"""Longest the coordinator stays after its outcome for the world to finish; the world
lingers at most 5 s for the outcome (``world.world_process.OUTCOME_WAIT_S``)."""


def world_state(frame: protocol.StateFrame) -> WorldState:
    """A state frame as the tasks see states."""
    failed = np.zeros(frame.subunit_count, dtype=bool)
    failed[frame.failed] = True
    return WorldState(
        time_s=frame.time_s,
        positions_m=np.column_stack([frame.x_m, frame.y_m]),
        headings_rad=np.array(frame.heading_rad),
        failed=failed,
        jam_level=frame.jam_level,
    )


def goal_message(seq: int, state_seq: int, goal, task: Task, done: bool):  # noqa: ANN001, ANN201
    """The wire form of a task's goal."""
    if isinstance(goal, TrackingGoal):
        return protocol.GoalMessage(
            seq=seq,
            state_seq=state_seq,
            task="track",
            jam=goal.jam,
            lifters=goal.lifters,
            cost=goal.cost,
            target_m=goal.target_m,
            done=done,
        )
    return protocol.GoalMessage(
        seq=seq,
        state_seq=state_seq,
        task="shape",
        jam=goal.jam,
        desired_m=[tuple(p) for p in np.asarray(goal.desired_positions_m).tolist()],
        done=done,
    )


class Coordinator:
    """Turns state frames into goals until the task ends."""

    def __init__(
        self,
        session: zenoh.Session,
        keys: protocol.Keys,
        task: Task,
        max_time_s: float,
        control_period_s: float = 0.1,
    ) -> None:
        self.session = session
        self.keys = keys
        self.task = task
        self.max_ticks = math.ceil(max_time_s / control_period_s - 1e-9)
        self.states = Inbox(keep_latest=True)
        self.running = True
        self.dropped = 0
        self.summary: dict | None = None
        # Subscribe and declare publishers before announcing ourselves, so the world's
        # first frame after it sees our token reaches us.
        subscriber = session.declare_subscriber(keys.state, self.states.callback)
        self.goals = session.declare_publisher(keys.goal, express=True)
        self.outcomes = session.declare_publisher(keys.outcome)
        self.world_presence = Inbox(keep_latest=True)
        self._declared = [
            subscriber,
            session.liveliness().declare_subscriber(
                keys.alive_world, self.world_presence.callback, history=True
            ),
            session.liveliness().declare_token(keys.alive_coordinator),
        ]

    def run(self) -> dict | None:
        """Publish a goal per new state frame until the task ends or time runs out.

        Returns the run's summary (also published as an outcome), or None if stopped
        first.
        """
        started = False
        last_seq = -1
        seq = 0
        while self.running:
            item = self.states.get(0.5)
            if item is None:
                continue
            decoded = protocol.decode_state(item[1])
            frame = decoded.message
            if frame is None:
                self.dropped += 1
                continue
            if frame.seq <= last_seq:
                continue
            last_seq = frame.seq
            state = world_state(frame)
            if not started:
                self.task.start(state)
                started = True
            status = self.task.update(state)
            finished = status.done or frame.seq >= self.max_ticks
            self.goals.put(
                protocol.encode(
                    goal_message(seq, frame.seq, status.goal, self.task, finished)
                )
            )
            seq += 1
            if finished:
                self.summary = {
                    "subunits": frame.subunit_count,
                    "task": self.task.name,
                    **self.task.summary(state),
                    "failed": frame.failed,
                    "jam_level": frame.jam_level,
                    "dropped_by_world": frame.dropped,
                }
                self.outcomes.put(
                    protocol.encode(protocol.OutcomeMessage(self.summary))
                )
                self._await_world_leaving()
                return self.summary
        return None

    def _await_world_leaving(self) -> None:
        """Stay until the world has left, or ``LINGER_S`` passes.

        Our token's removal can overtake our last goal (zenoh sends declarations at a
        higher priority than data); a lockstep world that saw us leave first would stop
        waiting for that goal and step once past the end of the task.
        """
        deadline = time.monotonic() + LINGER_S
        while self.running and time.monotonic() < deadline:
            item = self.world_presence.get(max(0.0, deadline - time.monotonic()))
            if item is not None and item[2] == zenoh.SampleKind.DELETE:
                return

    def close(self) -> None:
        """Undeclare the subscriber and the liveliness token."""
        for declared in self._declared:
            declared.undeclare()


def build_parser() -> argparse.ArgumentParser:
    """The command-line parser of ``bcsr coordinator``."""
    parser = argparse.ArgumentParser(
        prog="bcsr coordinator",
        description="Publish the task's goals (targets, shapes, Algorithm 1's mode and "
        "jamming) from the world's state frames; report the outcome.",
    )
    add_world_arguments(parser)
    add_task_arguments(parser)
    add_process_arguments(parser)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``bcsr coordinator`` with ``argv``; return the process exit status."""
    parser = build_parser()
    arguments = parser.parse_args(argv)
    configure_logging(arguments, "coordinator")
    try:
        options = scenario_from_arguments(arguments)
        task = build_task(options)
        keys = protocol.Keys(arguments.robot)
        session = open_session(bus_options(arguments))
    except (ValueError, ConnectionError) as error:
        parser.error(str(error))
    with session:
        coordinator = Coordinator(
            session, keys, task, options.max_time_s, options.simulation.control_period_s
        )

        def stop(signum: int, frame: object) -> None:
            coordinator.running = False
            coordinator.states.wake()

        signal.signal(signal.SIGTERM, stop)
        signal.signal(signal.SIGINT, stop)
        try:
            summary = coordinator.run()
        finally:
            coordinator.close()
    if summary is not None:
        import json

        print(json.dumps(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
