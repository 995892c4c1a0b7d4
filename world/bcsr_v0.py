"""bcsr_v0: retired, use ``bcsr.world.bcsr_v1``.

v1 steps the calibrated model of the robot's dynamics (docs/physics.md, Calibration), so
results from v0 are not comparable with v1's. Every name v0 exported, and the registry
id ``bcsr/bcsr-v0``, raises PettingZoo's ``DeprecatedEnv`` saying so.

PettingZoo retires a version by deleting its module: the package's ``__getattr__``
(``pettingzoo.utils.deprecated_module.deprecated_handler``) then hands back a
``DeprecatedModule`` whose functions raise ``DeprecatedEnv`` when called. Here the
module stays, so that ``import bcsr.world.bcsr_v0`` also reaches the message, and it
raises the same exception as soon as a name is looked up, with the reason, which
PettingZoo's fixed "use ..._v1 instead" leaves out.
"""

from typing import NoReturn

from pettingzoo.utils.deprecated_module import DeprecatedEnv

RETIRED = (
    "bcsr_v0 is retired: use bcsr_v1 (from bcsr.world import bcsr_v1, or the registry "
    "id bcsr/bcsr-v1). The robot's dynamics changed to the calibrated model "
    "(docs/physics.md, Calibration), so results from bcsr_v0 are not comparable with "
    "bcsr_v1's."
)

__all__ = ["RETIRED", "retired"]

RETIRED_NAMES = frozenset(
    {  # what v0 exported: bcsr_v1's __all__ (tests/test_env_versions.py checks)
        "DEFAULTS",
        "LIFT_ACTION",
        "BcsrEnv",
        "baseline_action",
        "baseline_actions",
        "env",
        "parallel_env",
        "raw_env",
    }
)


def retired(*_args: object, **_kwargs: object) -> NoReturn:
    """Raise ``DeprecatedEnv``: the registry's entry point for ``bcsr/bcsr-v0``."""
    raise DeprecatedEnv(RETIRED)


def __getattr__(name: str) -> NoReturn:
    # An ImportError, not an AttributeError, for v0's names: `from bcsr_v0 import
    # parallel_env` would turn an AttributeError into a bare "cannot import name".
    # Any other name stays an AttributeError, so hasattr() and getattr(m, k, default)
    # keep working.
    if name in RETIRED_NAMES:
        raise DeprecatedEnv(RETIRED)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
