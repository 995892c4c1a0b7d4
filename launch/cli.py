"""The ``bcsr`` command and its subcommands.

``bcsr sim`` runs the robot in one process, ``bcsr bench`` measures speed. Every
subcommand prints ``--help``; bad options exit with status 2 and a message that names
them.
"""

import argparse
import json
import math
import sys
from collections.abc import Sequence
from pathlib import Path

from agents import paper
from agents.shapes import SHAPE_NAMES
from agents.tracking import TRACKING_COSTS
from world.arenas import ARENAS
from world.simulation import STARTS

SHORT_NAMES = {
    "distance_m": "distance m",
    "normalised_alignment": "NA",
    "shape_rms_m": "shape rms m",
    "load_cell_force_n": "load N",
    "plate_force_n": "plate N",
}


def _point(text: str) -> tuple[float, float]:
    """Parse ``X,Y`` in metres."""
    try:
        x_text, y_text = text.split(",")
        point = (float(x_text), float(y_text))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected X,Y in metres such as 1.5,0 — got {text!r}"
        ) from None
    if not all(math.isfinite(v) for v in point):
        raise argparse.ArgumentTypeError(f"coordinates must be finite, got {text!r}")
    return point


def _ids(text: str) -> tuple[int, ...]:
    """Parse ``ID,ID,...`` of subunits."""
    try:
        ids = tuple(int(part) for part in text.split(",") if part.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected subunit ids such as 0,3,7 — got {text!r}"
        ) from None
    if not ids:
        raise argparse.ArgumentTypeError("expected at least one subunit id")
    return ids


def _positive(kind: type) -> "callable":  # type: ignore[valid-type]
    def parse(text: str) -> float:
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"expected a number, got {text!r}"
            ) from None
        if not (math.isfinite(value) and value > 0):
            raise argparse.ArgumentTypeError(f"must be positive, got {text!r}")
        return value

    return parse


def add_scenario_options(parser: argparse.ArgumentParser) -> None:
    """The task options shared by every command that runs the robot."""
    task = parser.add_argument_group("task")
    task.add_argument(
        "--subunits",
        type=_positive(int),
        default=paper.SUBUNIT_COUNT_PROTOTYPE,
        metavar="N",
        help="number of subunits, at least 6 (default: %(default)s)",
    )
    task.add_argument(
        "--target",
        type=_point,
        metavar="X,Y",
        help="target position in metres (default: the arena's, 1.5,0 on the "
        "open floor); for --shape, the shape's centre",
    )
    task.add_argument(
        "--align",
        action="store_true",
        help="lifters drive forward while NA < NA_desired (Algorithm 1)",
    )
    task.add_argument(
        "--jam", action="store_true", help="jam once NA ≥ NA_desired (Algorithm 1)"
    )
    task.add_argument(
        "--rock",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="lifters rock at 0.2 Hz (default: on in a corridor only)",
    )
    task.add_argument(
        "--na-desired",
        type=_positive(float),
        default=paper.NORMALISED_ALIGNMENT_DESIRED_SIMULATION,
        metavar="NA",
        help="NA_desired of Algorithm 1 (default: %(default)s, the paper's simulation)",
    )
    task.add_argument(
        "--cost",
        choices=TRACKING_COSTS,
        default="linearised",
        help="role rule: eq (5) linearised (default) or eq (4) exact",
    )
    task.add_argument(
        "--shape", choices=SHAPE_NAMES, help="form a shape instead of tracking a target"
    )
    world = parser.add_argument_group("world")
    world.add_argument(
        "--arena",
        choices=tuple(ARENAS),
        default="open",
        help="surroundings (default: %(default)s)",
    )
    world.add_argument(
        "--corridor-width",
        type=_positive(float),
        default=0.4,
        metavar="M",
        help="corridor width in metres (default: %(default)s)",
    )
    world.add_argument(
        "--start",
        choices=STARTS,
        default="circle",
        help="initial configuration (default: %(default)s)",
    )
    world.add_argument(
        "--start-jammed",
        action="store_true",
        help="start fully jammed (the failure test's jammed circle)",
    )
    world.add_argument(
        "--fail",
        type=_ids,
        default=(),
        metavar="ID,...",
        help="subunits failed from the start",
    )
    world.add_argument(
        "--seed",
        type=int,
        default=0,
        help="seed of the initial rotation (default: %(default)s)",
    )
    world.add_argument(
        "--max-time",
        type=_positive(float),
        default=300.0,
        metavar="S",
        help="simulated seconds before giving up (default: %(default)s)",
    )


def scenario_from_arguments(arguments: argparse.Namespace):  # noqa: ANN201
    """Build the checked ScenarioOptions; raises ValueError naming what is wrong."""
    from world.scenario import ScenarioOptions

    return ScenarioOptions(
        subunits=arguments.subunits,
        target_m=arguments.target,
        align=arguments.align,
        jam=arguments.jam,
        rock=arguments.rock,
        arena=arguments.arena,
        corridor_width_m=arguments.corridor_width,
        shape=arguments.shape,
        failed=arguments.fail,
        seed=arguments.seed,
        start=arguments.start,
        start_jammed=arguments.start_jammed,
        cost=arguments.cost,
        alignment_desired=arguments.na_desired,
        max_time_s=arguments.max_time,
    )


def command_sim(arguments: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    """Run the paper's controller on the model in this process."""
    from launch.pictures import write_gif, write_plot
    from launch.progress import Progress
    from launch.sim import run

    try:
        options = scenario_from_arguments(arguments)
    except ValueError as error:
        parser.error(str(error))
    progress = None if arguments.json else Progress(options.max_time_s, "bcsr sim")

    def report(time_s: float, metrics: dict[str, float]) -> None:
        if progress is not None:
            progress.update(
                time_s,
                {
                    SHORT_NAMES.get(k, k): v
                    for k, v in metrics.items()
                    if k in SHORT_NAMES
                },
            )

    try:
        result = run(options, report)
    finally:
        if progress is not None:
            progress.close()
    summary = result.summary
    if arguments.out is not None:
        out = Path(arguments.out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
        gif = write_gif(result.history, out / "run.gif")
        plot = write_plot(result.history, out / "run.png")
        summary = {**summary, "gif": str(gif), "plot": str(plot)}
    if arguments.json:
        print(json.dumps(summary))
    else:
        _print_summary(summary)
    return 130 if summary["interrupted"] else 0


def _print_summary(summary: dict[str, object]) -> None:
    lines = []
    outcome = "reached" if summary.get("reached") else "not reached"
    if summary.get("task") == "shape":
        outcome = "formed" if summary.get("reached") else "not settled"
        lines.append(
            f"shape {summary.get('shape')}: {outcome} after "
            f"{summary['time_s']:.1f} s, RMS error "
            f"{100 * float(summary['final_shape_rms_m']):.1f} cm"
        )
    else:
        lines.append(
            f"target {summary.get('target_m')}: {outcome} after "
            f"{summary['time_s']:.1f} s"
        )
        lines.append(
            f"mean speed {100 * float(summary['mean_speed_mps']):.2f} cm/s, "
            f"final NA {float(summary['final_na']):.2f}, "
            f"jam level {float(summary['jam_level']):.2f}"
        )
    if summary.get("interrupted"):
        lines.append("interrupted: the run stopped early; what it recorded is kept")
    if summary.get("failed"):
        lines.append(f"failed subunits: {summary['failed']}")
    for key in ("gif", "plot"):
        if key in summary:
            lines.append(f"{key}: {summary[key]}")
    print("\n".join(lines))


def command_bench(
    arguments: argparse.Namespace, parser: argparse.ArgumentParser
) -> int:
    """Run a benchmark."""
    from launch.bench import bench_physics

    if arguments.what == "physics":
        return bench_physics(arguments.seconds, arguments.json)
    parser.error(f"unknown benchmark {arguments.what!r}")
    return 2


def build_parser() -> argparse.ArgumentParser:
    """The ``bcsr`` argument parser with its subcommands."""
    parser = argparse.ArgumentParser(
        prog="bcsr",
        description="Run, simulate and study boundary-constrained modular soft robots.",
    )
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    sim = commands.add_parser(
        "sim",
        help="run the paper's controller on the simulated robot, in one process",
        description="Run the paper's controller on the pymunk model in one process. "
        "Prints a summary (or one JSON object with --json); with --out, "
        "writes run.gif, run.png and summary.json there.",
    )
    add_scenario_options(sim)
    output = sim.add_argument_group("output")
    output.add_argument(
        "--out", metavar="DIR", help="write a GIF, a plot and the summary"
    )
    output.add_argument(
        "--json",
        action="store_true",
        help="print one JSON object instead of text and progress",
    )
    sim.set_defaults(handler=command_sim, parser=sim)

    bench = commands.add_parser(
        "bench",
        help="measure speed",
        description="Measure speed and print the figures. 'physics': real-time factor "
        "of the in-process loop for N = 12, 24, 48 and 96; exits 1 if a goal "
        "is missed.",
    )
    bench.add_argument("what", choices=("physics",), help="what to measure")
    bench.add_argument(
        "--seconds",
        type=_positive(float),
        default=60.0,
        help="simulated seconds per measurement (default: %(default)s)",
    )
    bench.add_argument("--json", action="store_true", help="print one JSON object")
    bench.set_defaults(handler=command_bench, parser=bench)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``bcsr`` console script."""
    parser = build_parser()
    arguments = parser.parse_args(argv)
    try:
        return arguments.handler(arguments, arguments.parser)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
