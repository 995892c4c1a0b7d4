"""Benchmark goals: which figures miss what an issue asks for."""

Goals = dict[str, tuple[str, float]]
"""Figure name to (">=" or "<=", the goal)."""


def goals_missed(figures: dict[str, float | None], goals: Goals) -> list[str]:
    """The names of the goals a figure misses, or that were not measured."""
    return [
        name
        for name, (sense, goal) in goals.items()
        if figures.get(name) is None
        or (figures[name] < goal if sense == ">=" else figures[name] > goal)
    ]


def report(
    section: str,
    figures: dict[str, float | None],
    goals: Goals,
    emit_json: bool,
) -> int:
    """Print the verdict (or one JSON object of the figures); the exit status."""
    import json

    missed = goals_missed(figures, goals)
    if emit_json:
        print(json.dumps({section: figures, "goals_missed": missed}))
    else:
        print("goals: " + ("all met" if not missed else "MISSED " + ", ".join(missed)))
    return 1 if missed else 0
