"""The jam level: how far the membrane has gone from soft (0) to rigid (1).

Every subunit carries its own vacuum pump, and the pumps' inlets are in parallel
(§II-A), so the evacuation rate, and with it the transition's speed, is proportional to
the number of pumps running. All N pumps take ``jam_transition_s`` (about 5 s); k of N
take N/k times longer. With no pump running the membrane vents back to soft.
"""


def next_jam_level(
    level: float,
    pumps_running: int,
    pump_count: int,
    step_s: float,
    jam_transition_s: float,
    unjam_transition_s: float,
) -> float:
    """The jam level one step later.

    Pumps running raise the level at ``pumps_running / pump_count / jam_transition_s``
    per second; with none running it falls at ``1 / unjam_transition_s`` per second.
    """
    if pump_count <= 0:
        raise ValueError("pump_count must be positive")
    if pumps_running > 0:
        rate = pumps_running / pump_count / jam_transition_s
        return min(1.0, level + rate * step_s)
    return max(0.0, level - step_s / unjam_transition_s)
