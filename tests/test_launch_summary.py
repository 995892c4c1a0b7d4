"""The text summary ``bcsr launch`` prints at the end of a run."""

from bcsr.launch.launcher import _print


def hand_made_summary() -> dict:
    # As Launch.summary() makes it: agent ids as strings, pids oldest first; agent 3
    # was killed at 10 s and restarted at 20 s.
    return {
        "reached": True,
        "time_s": 42.0,
        "mean_speed_mps": 0.0123,
        "final_na": 0.91,
        "clock": "realtime",
        "endpoint": "tcp/127.0.0.1:7447",
        "agents": {"0": 1234, "1": 1235, "2": 1236, "3": 1301},
        "agent_pids": {
            "0": [1234],
            "1": [1235],
            "2": [1236],
            "3": [1240, 1301],
        },
        "failures": [
            {
                "id": 3,
                "time_s": 10.2,
                "reason": "heartbeat timeout",
                "detection_delay_s": 0.31,
            }
        ],
        "exits": [{"name": "agent-3", "code": -9, "time_s": 10.0}],
        "interrupted": False,
        "logs": "/tmp/logs",
    }


def test_summary_lists_pids_restarts_and_exits(capsys) -> None:
    _print(hand_made_summary())
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == "reached after 42.0 s (realtime clock, 4 agent processes)"
    assert "mean speed 1.23 cm/s, final NA 0.91" in lines
    assert (
        "subunit 3 failed at 10.2 s (heartbeat timeout, detected 310 ms after the kill)"
        in lines
    )
    assert "agent pids: 0:1234 1:1235 2:1236 3:1240→1301" in lines
    assert "restarts: 1 (agent 3)" in lines
    assert "process exits: agent-3 (code -9 at 10.0 s)" in lines


def test_summary_without_restarts_or_exits_says_nothing_of_them(capsys) -> None:
    summary = hand_made_summary()
    summary["agent_pids"]["3"] = [1240]
    summary["agents"]["3"] = 1240
    summary["failures"] = []
    summary["exits"] = []
    _print(summary)
    out = capsys.readouterr().out
    assert "agent pids: 0:1234 1:1235 2:1236 3:1240\n" in out
    assert "restarts" not in out
    assert "process exits" not in out


def test_agent_pids_are_in_id_order_not_text_order(capsys) -> None:
    summary = hand_made_summary()
    summary["agent_pids"] = {str(i): [100 + i] for i in (10, 2, 0)}
    _print(summary)
    assert "agent pids: 0:100 2:102 10:110" in capsys.readouterr().out
