"""The env's options, checked: the scenario's own names, plus what only an env has.

The scenario options (``bcsr.world.scenario.ScenarioOptions``) keep their names here,
as on the command line and on the bus: ``subunits``, ``target_m``, ``align``, ``jam``,
``start_jammed``, ``rock``, ``arena``, ``corridor_width_m``, ``shape``, ``start``,
``rotation_deg``, ``cost``, ``na_desired`` and ``robot_params``. The seed comes with
each ``reset``; subunits failed from the start are step 0 of ``failures``;
``max_cycles`` stands for the time limit.
"""

import dataclasses
import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from bcsr.world.scenario import ScenarioOptions, read_robot_params

SCENARIO_DEFAULTS = ScenarioOptions()

SCENARIO_KEYS = tuple(
    f.name
    for f in dataclasses.fields(ScenarioOptions)
    if f.name not in ("failed", "seed", "max_time_s", "simulation", "simulation_params")
)
"""The scenario's options an env takes, under their scenario names: all but those
an env gives otherwise (``failures`` at step 0, the reset's seed, ``max_cycles``) and
the integration (``simulation``, ``simulation_params``), which a bus reset does not
carry: a served world integrates as it was started."""

ENV_DEFAULTS: dict[str, Any] = {
    "failures": None,
    "max_cycles": 3000,
    "render_mode": None,
    "backend": "local",
    "connect": "tcp/127.0.0.1:7447",
    "robot": "robot",
    "timeout_s": 10.0,
    "credentials": None,
}
"""The options only an env has, and their defaults."""

DEFAULTS: dict[str, Any] = {
    **{key: getattr(SCENARIO_DEFAULTS, key) for key in SCENARIO_KEYS},
    **ENV_DEFAULTS,
}
"""Every option of ``parallel_env`` and its default; see ``bcsr.world.env.env``."""

RENDER_MODES = ("rgb_array", "human")
BACKENDS = ("local", "bus")


def _is_integer(value: Any) -> bool:
    return not isinstance(value, bool) and isinstance(value, int | np.integer)


def _is_number(value: Any) -> bool:
    return not isinstance(value, bool) and isinstance(value, int | float | np.number)


def failure_schedule(failures: Any, subunits: int) -> dict[int, tuple[int, ...]]:
    """``failures`` checked: steps ≥ 0 to ids within 0..N-1, each id failing once."""
    if failures is None:
        return {}
    if not isinstance(failures, Mapping):
        raise ValueError(
            f"failures must map a step to subunit ids, e.g. {{50: [2, 7]}}; "
            f"got {failures!r}"
        )
    schedule: dict[int, tuple[int, ...]] = {}
    seen: set[int] = set()
    for step, ids in failures.items():
        if not _is_integer(step) or step < 0:
            raise ValueError(f"failures: step {step!r} must be an integer ≥ 0")
        try:
            members = (ids,) if _is_integer(ids) else tuple(ids)
        except TypeError:
            raise ValueError(
                f"failures: step {step} must map to subunit ids, got {ids!r}"
            ) from None
        for subunit in members:
            if not _is_integer(subunit):
                raise ValueError(f"failures: subunit id {subunit!r} is not an integer")
            if not 0 <= subunit < subunits:
                raise ValueError(
                    f"failures: subunit id {subunit} is outside 0..{subunits - 1}"
                )
            if subunit in seen:
                raise ValueError(f"failures: subunit {subunit} fails more than once")
            seen.add(int(subunit))
        schedule[int(step)] = tuple(int(s) for s in members)
    return schedule


def _target(value: Any) -> tuple[float, float] | None:
    if value is None:
        return None
    try:
        if len(value) != 2:
            raise ValueError
        return (float(value[0]), float(value[1]))
    except (TypeError, ValueError):
        raise ValueError(f"target_m must be (x, y) in metres, got {value!r}") from None


def _robot_params(value: Any) -> dict[str, float]:
    if isinstance(value, str | Path):
        return read_robot_params(value)
    if not isinstance(value, Mapping) or not all(map(_is_number, value.values())):
        raise ValueError(
            "robot_params must map parameter names to numbers, or name a JSON or "
            f"TOML file; got {value!r}"
        )
    return {str(name): float(number) for name, number in value.items()}


def check_options(
    options: dict[str, Any],
) -> tuple[dict[str, Any], ScenarioOptions, dict[int, tuple[int, ...]]]:
    """All options with defaults filled in, the scenario and the failure schedule.

    A ValueError names every unknown option, or the first bad one.
    """
    unknown = sorted(set(options) - set(DEFAULTS))
    if unknown:
        raise ValueError(
            f"unknown option{'s' if len(unknown) > 1 else ''} {', '.join(unknown)}; "
            f"bcsr_v1 takes {', '.join(DEFAULTS)}"
        )
    merged = {**DEFAULTS, **options}
    for name, allowed in (
        ("backend", BACKENDS),
        ("render_mode", (None, *RENDER_MODES)),
    ):
        if merged[name] not in allowed:
            raise ValueError(
                f"{name} must be one of {', '.join(map(repr, allowed))}, "
                f"got {merged[name]!r}"
            )
    for name in ("subunits", "max_cycles"):
        if not _is_integer(merged[name]) or merged[name] < 1:
            raise ValueError(f"{name} must be a positive integer, got {merged[name]!r}")
    for name in ("align", "start_jammed"):
        if not isinstance(merged[name], bool | np.bool_):
            raise ValueError(f"{name} must be True or False, got {merged[name]!r}")
    for name in ("corridor_width_m", "na_desired"):
        if not _is_number(merged[name]):
            raise ValueError(f"{name} must be a number, got {merged[name]!r}")
    rotation = merged["rotation_deg"]
    if rotation is not None and not (_is_number(rotation) and math.isfinite(rotation)):
        raise ValueError(
            f"rotation_deg must be None or a finite number of degrees, got {rotation!r}"
        )
    timeout = merged["timeout_s"]
    if not _is_number(timeout) or not 0 < timeout < math.inf:
        raise ValueError(f"timeout_s must be a positive number, got {timeout!r}")
    credentials = merged["credentials"]
    if credentials is not None and not isinstance(credentials, str | os.PathLike):
        raise ValueError(
            f"credentials must be None or the path of the env role's file (bcsr "
            f"keys), got {credentials!r}"
        )
    schedule = failure_schedule(merged["failures"], int(merged["subunits"]))
    try:
        scenario = ScenarioOptions(
            **{
                **{key: merged[key] for key in SCENARIO_KEYS},
                "subunits": int(merged["subunits"]),
                "target_m": _target(merged["target_m"]),
                "align": bool(merged["align"]),
                "start_jammed": bool(merged["start_jammed"]),
                "corridor_width_m": float(merged["corridor_width_m"]),
                "na_desired": float(merged["na_desired"]),
                "rotation_deg": None if rotation is None else float(rotation),
                "robot_params": _robot_params(merged["robot_params"]),
                "failed": schedule.get(0, ()),
            }
        )
    except TypeError as error:
        raise ValueError(str(error)) from None
    return merged, scenario, schedule
