"""The physics of bcsr.

The pymunk model of the robot, its arenas, and (later) the PettingZoo env and the world
process. Imports ``agents`` for the paper's constants and shape geometry; never
imported by it.
"""
