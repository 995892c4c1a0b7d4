"""A subunit's side of bcsr: the paper's control laws as pure functions.

Nothing in this package imports pymunk or pettingzoo, so an agent process stays small
and could run on a subunit's own computer. The physics (``world``) and the launcher
(``launch``) import from here, never the other way round.
"""
