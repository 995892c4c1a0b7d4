"""The world's runtime: the tick loop around a plant, on the bus or in this process.

``world_process`` is ``bcsr world``: the tick loop that publishes state frames, gathers
the agents' commands and advances its plant (the simulation, or the hardware bridge's
robot), with the episode server for the PettingZoo env; ``recording`` writes runs that
survive a crash; ``frames`` turns plant readings into state frames and back.
"""
