"""The coordinator: it only publishes targets, shapes and jam commands.

Algorithm 1's mode switch (``algorithm1``), the shapes' outlines (``shapes``), the
tasks that turn tracked states into broadcast goals (``tasks``), and the coordinator
process on the bus (``process``, ``bcsr coordinator``). It never sets a subunit's η.
"""
