"""bcsr_v0: the robot as a PettingZoo parallel env (documented in ``bcsr.world.env.env``)."""

from bcsr.world.env.env import (
    DEFAULTS,
    LIFT_ACTION,
    BcsrEnv,
    baseline_action,
    baseline_actions,
    env,
    parallel_env,
    raw_env,
)
from bcsr.world.env.env import __doc__ as __doc__  # help(bcsr_v0) shows the env's

__all__ = [
    "DEFAULTS",
    "LIFT_ACTION",
    "BcsrEnv",
    "baseline_action",
    "baseline_actions",
    "env",
    "parallel_env",
    "raw_env",
]
