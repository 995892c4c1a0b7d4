"""bcsr_v1: the robot as a PettingZoo parallel env (documented in bcsr.world.env)."""

from bcsr.world.env import env as _documented
from bcsr.world.env.baseline import LIFT_ACTION, baseline_action, baseline_actions
from bcsr.world.env.env import BcsrEnv, env, parallel_env, raw_env
from bcsr.world.env.options import DEFAULTS

__doc__ = _documented.__doc__  # help(bcsr_v1) shows the env's whole documentation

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
