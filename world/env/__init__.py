"""The PettingZoo env: ``bcsr.world.bcsr_v0`` is its versioned name.

``env`` holds the env itself, ``options`` its checked options, ``observation`` what
one subunit observes, ``baseline`` the paper's controller as a policy, and
``local_backend`` / ``bus_backend`` the two ways it steps the physics.
"""
