"""``bcsr bridge``: the world process with the real robot as its plant.

It runs the world's tick loop (``bcsr.world.runtime.tick_loop``) around a
``HardwarePlant``: the same state frames, events and liveliness token as ``bcsr
world``, so agents, the coordinator and ``bcsr launch --plant hardware`` run as they
are. Realtime only: real physics does not wait for the agents. Whatever ends it (the
task done, Ctrl-C, SIGTERM, an exception in the loop), every unit is sent all-off,
several times, in a ``finally``.
"""

import argparse
import sys
import threading
import time
from collections.abc import Sequence

from bcsr.agents import protocol
from bcsr.agents.bus import (
    BusOptions,
    add_process_arguments,
    configure_logging,
    open_session,
)
from bcsr.world.hardware import config as robot_file
from bcsr.world.hardware.plant import HardwarePlant
from bcsr.world.hardware.tracker import BusTracker, CameraTracker, Tracker
from bcsr.world.hardware.units import UnitLinks
from bcsr.world.runtime.plant import MAX_TIME_S
from bcsr.world.runtime.recording import Recorder
from bcsr.world.runtime.tick_loop import (
    JOIN_TIMEOUT_S,
    MAX_TIMEOUT_S,
    StopOnSignals,
    WorldProcess,
    log,
)

READY_NOTICE_S = 3.0
"""How often a bridge still waiting for its units and tags says so."""


def build_parser() -> argparse.ArgumentParser:
    """The command-line parser of ``bcsr bridge``."""
    parser = argparse.ArgumentParser(
        prog="bcsr bridge",
        description="Run the real robot as the world process: poses from the "
        "tracker, commands to the units over TCP, the same bus protocol as "
        "bcsr world. The robot file (--robot FILE.toml, docs/hardware.md) says "
        "where everything is.",
    )
    run = parser.add_argument_group("run")
    run.add_argument(
        "--clock",
        choices=("realtime", "lockstep"),
        default="realtime",
        help="realtime only: a real robot does not wait for its agents "
        "(lockstep is refused; the option is here to say so)",
    )
    run.add_argument(
        "--max-time",
        dest="max_time_s",
        type=float,
        default=600.0,
        metavar="S",
        help="stop after this many seconds (default: %(default)s)",
    )
    run.add_argument("--record", metavar="FILE", help="record the run (msgpack stream)")
    run.add_argument(
        "--join-timeout",
        type=float,
        default=JOIN_TIMEOUT_S,
        metavar="S",
        help="seconds to wait for the units, their tags, the agents and the "
        "coordinator before starting; whatever is missing then starts failed "
        "(default: %(default)s)",
    )
    add_process_arguments(
        parser,
        robot_help="the robot file (TOML: units, modes, tracker, rates); its "
        "'robot' key names the robot on the bus",
    )
    parser.set_defaults(robot=None)  # no robot name to fall back on: a file is needed
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``bcsr bridge`` with ``argv``; return the process exit status."""
    parser = build_parser()
    arguments = parser.parse_args(argv)
    configure_logging(arguments, "bridge")
    if arguments.clock == "lockstep":
        parser.error(
            "the hardware bridge runs in realtime only: real physics does not wait "
            "for the agents (no --clock lockstep)"
        )
    for flag, seconds, most in (
        ("--max-time", arguments.max_time_s, MAX_TIME_S),
        ("--join-timeout", arguments.join_timeout, MAX_TIMEOUT_S),
    ):
        if not 0 < seconds <= most:
            parser.error(
                f"{flag} must be a positive number of seconds, at most {most:g}, "
                f"got {seconds:g}"
            )
    if arguments.robot is None:
        parser.error("--robot FILE.toml is needed: the robot file (docs/hardware.md)")
    try:
        config = robot_file.load(arguments.robot)
    except robot_file.ConfigError as error:
        parser.error(str(error))
    keys = protocol.Keys(config.robot)
    try:
        links = UnitLinks(config)
    except OSError as error:
        parser.error(f"cannot listen for the units on {config.host}: {error}")
    try:
        session = open_session(
            BusOptions(
                tuple(arguments.listen),
                tuple(arguments.connect),
                arguments.config,
                config.robot,
                arguments.credentials,
            ),
            serves=True,
        )
    except (ValueError, ConnectionError) as error:
        links.close()
        parser.error(str(error))
    with session:
        tracker: Tracker
        try:
            tracker = (
                BusTracker(session, keys)
                if config.tracker.source == "bus"
                else CameraTracker(config.tracker)
            )
        except RuntimeError as error:
            links.close()
            parser.error(str(error))
        plant = HardwarePlant(config, links, tracker)
        return _run(arguments, config, session, keys, plant)


def _run(
    arguments: argparse.Namespace,
    config: robot_file.RobotConfig,
    session,
    keys: protocol.Keys,
    plant: HardwarePlant,
) -> int:
    recorder = None
    world: WorldProcess | None = None
    signals = StopOnSignals()
    try:
        plant.links.start()
        _wait_until_ready(plant, arguments.join_timeout, signals.requested)
        if arguments.record:
            recorder = Recorder(
                arguments.record,
                {
                    "robot": config.robot,
                    "subunits": config.subunit_count,
                    **plant.recording_header(),
                    "clock": "realtime",
                },
            )
        world = WorldProcess(
            session,
            keys,
            plant,
            "realtime",
            set(range(config.subunit_count)),
            arguments.max_time_s,
            recorder,
        )
        signals.attach(world)
        try:
            world.join(arguments.join_timeout)
            world.run()
        finally:
            world.close()
    finally:
        # All-off to every unit, whatever ended the run: done, a signal, an error.
        plant.close()
        if recorder is not None:
            recorder.close()
    counters = plant.links.counters()
    print(
        f"bridge: {world.frames_published} ticks, {world.dropped} malformed messages "
        f"dropped, {counters.bad_packets} bad unit packets, {counters.framing_drops} "
        f"links dropped for framing, {counters.refused_connections} connections "
        f"refused, {counters.sends_dropped} sends dropped",
        file=sys.stderr,
    )
    camera = plant.tracker
    if isinstance(camera, CameraTracker):
        print(
            f"bridge: camera {camera.frames_detected} frames detected, "
            f"{camera.frames_skipped} skipped for a newer one, "
            f"{camera.dropped} unusable",
            file=sys.stderr,
        )
    return 0


def _wait_until_ready(
    plant: HardwarePlant, timeout_s: float, stop_requested: threading.Event
) -> None:
    """Wait for every unit's link and tag (or the timeout), saying what is missing."""
    deadline = time.monotonic() + timeout_s
    next_word = time.monotonic() + READY_NOTICE_S
    while not stop_requested.is_set() and time.monotonic() < deadline:
        missing = plant.ready()
        if not missing:
            return
        if time.monotonic() >= next_word:
            log.warning("waiting for %s", ", ".join(missing))
            next_word += READY_NOTICE_S
        stop_requested.wait(0.05)
    missing = plant.ready()
    if missing:
        log.warning("starting without %s", ", ".join(missing))


if __name__ == "__main__":
    sys.exit(main())
