"""The PettingZoo env: ``bcsr.world.bcsr_v0`` is its versioned name.

``env`` holds the env itself, ``options`` its checked options, ``observation`` what
one subunit observes, ``baseline`` the paper's controller as a policy, and
``local_backend`` / ``bus_backend`` the two ways it steps the physics.
"""

import pettingzoo

REGISTERED_ID = "bcsr/bcsr-v0"
"""The env's id in PettingZoo's registry (``pettingzoo.make("parallel", ...)``)."""

# Newer PettingZoo keeps a registry (1.28 does); older ones have only the modules.
if hasattr(pettingzoo, "register") and REGISTERED_ID not in getattr(
    pettingzoo, "parallel_registry", {}
):
    pettingzoo.register(
        "parallel", REGISTERED_ID, "bcsr.world.bcsr_v0:parallel_env", max_cycles=3000
    )
    pettingzoo.register("aec", REGISTERED_ID, "bcsr.world.bcsr_v0:env", max_cycles=3000)
