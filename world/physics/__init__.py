"""The physics: the pymunk model of the robot, its parameters and its arenas.

It knows nothing of tasks, controllers or the bus: each control period it takes every
subunit's η and pump switch and advances (``simulation.Simulation``, the simulated
``Plant``).
"""
