"""The physics of bcsr.

The pymunk model of the robot and its arenas, the world process that owns it on the
bus, and the same physics as a PettingZoo parallel env (``bcsr.world.bcsr_v1``). Imports
``agents`` for the paper's constants, control laws and wire protocol; never imported by
it.
"""
