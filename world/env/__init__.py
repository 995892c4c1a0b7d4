"""The PettingZoo env: ``bcsr.world.bcsr_v1`` is its versioned name.

``env`` holds the env itself, ``options`` its checked options, ``observation`` what
one subunit observes, ``baseline`` the paper's controller as a policy, and
``local_backend`` / ``bus_backend`` the two ways it steps the physics.
"""

import pettingzoo

REGISTERED_ID = "bcsr/bcsr-v1"
"""The env's id in PettingZoo's registry (``pettingzoo.make("parallel", ...)``)."""

RETIRED_ID = "bcsr/bcsr-v0"
"""v0's id: making it raises ``DeprecatedEnv`` naming v1 and why (``bcsr_v0``)."""

# Newer PettingZoo keeps a registry (1.28 does); older ones have only the modules.
if hasattr(pettingzoo, "register") and REGISTERED_ID not in getattr(
    pettingzoo, "parallel_registry", {}
):
    pettingzoo.register(
        "parallel", REGISTERED_ID, "bcsr.world.bcsr_v1:parallel_env", max_cycles=3000
    )
    pettingzoo.register("aec", REGISTERED_ID, "bcsr.world.bcsr_v1:env", max_cycles=3000)
    # PettingZoo's registry cannot retire an id (left out, v0 would be a bare
    # VersionNotFound), so v0 stays, made by bcsr_v0.retired, which says why. Not by
    # bcsr_v0:parallel_env: make() reports an ImportError raised while it loads an
    # entry point as a missing dependency.
    pettingzoo.register("parallel", RETIRED_ID, "bcsr.world.bcsr_v0:retired")
    pettingzoo.register("aec", RETIRED_ID, "bcsr.world.bcsr_v0:retired")
