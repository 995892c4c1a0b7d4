"""``bcsr world``: the world process, sole owner of the simulated robot.

It runs the tick loop (``bcsr.world.runtime.tick_loop``) around the pymunk simulation,
or with ``--serve`` the episode server (``bcsr.world.runtime.episodes``) for the
PettingZoo env. A hardware bridge runs the same loop around the real robot, so it
speaks the same protocol (``bcsr.agents.protocol``).
"""

import argparse
import math
import sys
from collections.abc import Sequence

from bcsr.agents import protocol
from bcsr.agents.bus import (
    add_process_arguments,
    bus_options,
    configure_logging,
    open_session,
)
from bcsr.world.runtime.episodes import EpisodeServer
from bcsr.world.runtime.recording import Recorder, unwritable
from bcsr.world.runtime.tick_loop import (
    JOIN_TIMEOUT_S,
    LOCKSTEP_TIMEOUT_S,
    MAX_TIMEOUT_S,
    StopOnSignals,
    WorldProcess,
)
from bcsr.world.scenario import build_simulation
from bcsr.world.scenario_arguments import add_world_arguments, scenario_from_arguments


def build_parser() -> argparse.ArgumentParser:
    """The command-line parser of ``bcsr world``."""
    parser = argparse.ArgumentParser(
        prog="bcsr world",
        description="Run the simulated robot as the world process: publish state "
        "frames, apply the agents' commands, detect failed agents.",
    )
    add_world_arguments(parser)
    run = parser.add_argument_group("run")
    run.add_argument(
        "--clock",
        choices=("realtime", "lockstep"),
        default="realtime",
        help="pace ticks to the wall clock, or advance when every agent "
        "has answered (default: %(default)s)",
    )
    run.add_argument("--record", metavar="FILE", help="record the run (msgpack stream)")
    run.add_argument(
        "--serve",
        action="store_true",
        help="lockstep only: serve episodes to the PettingZoo env "
        "(bcsr_v1.parallel_env(backend='bus')), each started by its reset, until "
        "stopped; seed, rotation, failed subunits, length, arena, corridor width, "
        "start and robot are then each reset's to choose",
    )
    run.add_argument(
        "--join-timeout",
        type=float,
        default=JOIN_TIMEOUT_S,
        metavar="S",
        help="seconds to wait for agents before starting, at most a day "
        "(default: %(default)s)",
    )
    run.add_argument(
        "--lockstep-timeout",
        type=float,
        default=LOCKSTEP_TIMEOUT_S,
        metavar="S",
        help="seconds a lockstep tick waits for the agents, and then for the "
        "coordinator's goal, at most a day (default: %(default)s)",
    )
    run.add_argument(
        "--hold-at",
        type=_seconds_list,
        default=[],
        metavar="S[,S...]",
        help="lockstep only: before the first frame at or after each of these "
        "simulated times, hold until bcsr launch has applied its faults (it passes "
        "this itself)",
    )
    add_process_arguments(parser)
    return parser


def _seconds_list(text: str) -> list[float]:
    try:
        seconds = [float(part) for part in text.split(",")]
    except ValueError:
        seconds = []
    if not seconds or not all(0 <= s < math.inf for s in seconds):
        raise argparse.ArgumentTypeError(
            f"expected finite times ≥ 0 such as 10,20.5, got {text!r}"
        )
    return seconds


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``bcsr world`` with ``argv``; return the process exit status."""
    parser = build_parser()
    arguments = parser.parse_args(argv)
    configure_logging(arguments, "world")
    for flag, seconds in (
        ("--join-timeout", arguments.join_timeout),
        ("--lockstep-timeout", arguments.lockstep_timeout),
    ):
        if not 0 < seconds <= MAX_TIMEOUT_S:
            parser.error(
                f"{flag} must be a positive number of seconds, at most "
                f"{MAX_TIMEOUT_S:.15g} (a day), got {seconds:g}"
            )
    problem = unwritable(arguments.record) if arguments.record else None
    if problem:
        parser.error(f"--record: {problem}")
    if arguments.serve and arguments.clock != "lockstep":
        parser.error("--serve needs --clock lockstep")
    if arguments.hold_at and (arguments.clock != "lockstep" or arguments.serve):
        parser.error("--hold-at needs --clock lockstep (and no --serve)")
    for flag, given in (
        ("--start-jammed", arguments.start_jammed),
        ("--rotation", arguments.rotation_deg is not None),
    ):
        if arguments.serve and given:
            parser.error(f"--serve starts every episode as its reset says: no {flag}")
    try:
        options = scenario_from_arguments(arguments)
        keys = protocol.Keys(arguments.robot)
        plant = build_simulation(options)
        session = open_session(bus_options(arguments), serves=True)
    except (ValueError, ConnectionError) as error:
        parser.error(str(error))
    recorder = None
    if arguments.record:
        recorder = Recorder(
            arguments.record,
            {
                "robot": arguments.robot,
                "subunits": options.subunits,
                **plant.recording_header(),
                "clock": arguments.clock,
                "seed": options.seed,
                "arena": options.arena,
            },
        )
    expected = set(range(options.subunits)) - set(options.failed)
    with session:
        signals = StopOnSignals()
        world: WorldProcess
        if arguments.serve:
            world = EpisodeServer(
                session,
                keys,
                options,
                build_simulation,
                recorder,
                lockstep_timeout_s=arguments.lockstep_timeout,
            )
        else:
            world = WorldProcess(
                session,
                keys,
                plant,
                arguments.clock,
                expected,
                options.max_time_s,
                recorder,
                lockstep_timeout_s=arguments.lockstep_timeout,
                hold_at_s=arguments.hold_at,
            )
        signals.attach(world)
        try:
            if isinstance(world, EpisodeServer):
                world.serve(arguments.join_timeout)
            else:
                world.join(arguments.join_timeout)
                world.run()
        finally:
            world.close()
            if recorder is not None:
                recorder.close()
    print(
        f"world: {world.frames_published} ticks, {world.dropped} malformed messages "
        f"dropped, {world.lockstep_timeouts} lockstep timeouts",
        file=sys.stderr,
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
