"""The wire protocol: round trips, and decoding that never raises on bad input."""

import math

import msgpack
import pytest
from hypothesis import given
from hypothesis import strategies as st

from bcsr.agents import protocol

finite = st.floats(-100.0, 100.0, allow_nan=False)


def tracking_goal(seq: int = 4, target=(1.5, 0.0), lifters="align"):  # noqa: ANN001, ANN201
    return protocol.GoalMessage(
        seq=seq, state_seq=seq - 1, task="track", target_m=target, lifters=lifters
    )


def frame(n: int = 12, seq: int = 5, goal=None, **changes):  # noqa: ANN001, ANN003, ANN201
    fields = dict(
        seq=seq,
        time_s=0.5,
        x_m=[0.1 * i for i in range(n)],
        y_m=[-0.2 * i for i in range(n)],
        heading_rad=[0.3 * i - 1.0 for i in range(n)],
        centre_m=(0.4, -0.1),
        goal=goal,
        failed=[1],
        jam_level=0.25,
    )
    fields.update(changes)
    return protocol.StateFrame(**fields)


def wire(message) -> bytes:  # noqa: ANN001
    return protocol.encode(message)


def rewired(message, **overrides) -> bytes:  # noqa: ANN001, ANN003
    data = message.to_wire()
    data.update(overrides)
    return msgpack.packb(data)


@pytest.mark.parametrize(
    "message, decode",
    [
        (frame(goal=tracking_goal()), protocol.decode_state),
        (
            protocol.GoalMessage(
                seq=1, state_seq=0, task="shape", desired_m=[(0.0, 1.0), (2.0, 3.0)]
            ),
            protocol.decode_goal,
        ),
        (tracking_goal(), protocol.decode_goal),
        (
            protocol.CommandMessage(
                subunit_id=3, seq=9, state_seq=8, eta=-1, pump_on=True
            ),
            lambda payload: protocol.decode_command(payload, 12),
        ),
        (protocol.EventMessage("failed", 3, 1.5, 1e9, "gone"), protocol.decode_event),
        (protocol.OutcomeMessage({"reached": True}), protocol.decode_outcome),
        (
            protocol.ResetMessage(
                seq=7,
                seed=3,
                max_ticks=90,
                failed=[1, 4],
                arena="corridor",
                corridor_width_m=0.35,
                start="line",
            ),
            lambda payload: protocol.decode_reset(payload, 12),
        ),
    ],
)
def test_every_message_round_trips(message, decode) -> None:  # noqa: ANN001
    decoded = decode(wire(message))
    assert decoded.error == ""
    assert decoded.message == message


@given(st.binary(max_size=300))
def test_decoding_random_bytes_never_raises(payload: bytes) -> None:
    for decode in (
        protocol.decode_state,
        protocol.decode_goal,
        protocol.decode_event,
        protocol.decode_outcome,
        lambda p: protocol.decode_command(p, 12),
        protocol.SubunitViewDecoder(3).decode,
    ):
        assert decode(payload).message is None


values = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(2**63), 2**64 - 1),  # what msgpack can carry
    st.floats(),
    st.text(max_size=5),
    st.lists(st.floats(), max_size=20),
)


@given(st.dictionaries(st.sampled_from(["x", "y", "th", "t", "seq", "goal"]), values))
def test_a_state_frame_with_any_field_replaced_never_raises(overrides) -> None:  # noqa: ANN001
    payload = rewired(frame(goal=tracking_goal()), **overrides)
    decoded = protocol.decode_state(payload)
    view = protocol.SubunitViewDecoder(3).decode(payload)
    # Whatever the full decoder accepts, the subunit's decoder accepts too.
    if decoded.message is not None:
        assert view.message is not None
        assert view.message.position_m == (
            decoded.message.x_m[3],
            decoded.message.y_m[3],
        )


@given(
    n=st.integers(1, 100),
    data=st.data(),
    goal=st.one_of(
        st.none(),
        st.builds(tracking_goal, target=st.tuples(finite, finite)),
    ),
)
def test_the_subunit_view_is_that_subunits_part_of_the_frame(n, data, goal) -> None:  # noqa: ANN001
    subunit = data.draw(st.integers(0, n - 1))
    full = frame(
        n,
        goal=goal,
        x_m=data.draw(st.lists(finite, min_size=n, max_size=n)),
        y_m=data.draw(st.lists(finite, min_size=n, max_size=n)),
        heading_rad=data.draw(st.lists(finite, min_size=n, max_size=n)),
        failed=[],
    )
    view = protocol.SubunitViewDecoder(subunit).decode(wire(full)).message
    assert view.seq == full.seq and view.time_s == full.time_s
    assert view.subunit_count == n
    assert view.position_m == (full.x_m[subunit], full.y_m[subunit])
    assert view.heading_rad == full.heading_rad[subunit]
    assert view.centre_m == full.centre_m
    assert view.goal == goal
    assert view.goal_changed == (goal is not None)


@pytest.mark.parametrize("field", ["x", "y", "th"])
@pytest.mark.parametrize("bad", [math.nan, math.inf, "1.0", None])
def test_a_bad_entry_of_its_own_drops_the_frame_for_that_subunit_only(
    field: str, bad: object
) -> None:
    good = frame()
    entries = list(good.to_wire()[field])
    entries[3] = bad
    payload = rewired(good, **{field: entries})
    assert protocol.SubunitViewDecoder(3).decode(payload).message is None
    # Another subunit's agent does not act on entry 3, so it keeps the frame; the
    # full decoder (the coordinator's, the recorder's) refuses it.
    assert protocol.SubunitViewDecoder(4).decode(payload).message is not None
    assert protocol.decode_state(payload).message is None


def test_a_subunit_outside_the_frame_gets_nothing() -> None:
    decoded = protocol.SubunitViewDecoder(12).decode(wire(frame(12)))
    assert decoded.message is None and "not in a frame of 12" in decoded.error


def test_the_goal_counts_as_changed_only_when_its_content_changes() -> None:
    decoder = protocol.SubunitViewDecoder(0)

    def changed(goal) -> bool:  # noqa: ANN001
        return decoder.decode(wire(frame(goal=goal))).message.goal_changed

    assert changed(tracking_goal(seq=1))
    assert not changed(tracking_goal(seq=2))  # new numbers, same goal
    assert changed(tracking_goal(seq=3, lifters="vibrate"))  # Algorithm 1 switched
    assert not changed(tracking_goal(seq=4, lifters="vibrate"))
    assert changed(None)
    assert not changed(None)
    assert changed(tracking_goal(seq=5, target=(0.0, 2.0)))


def test_a_dropped_frame_does_not_hide_a_goal_change() -> None:
    decoder = protocol.SubunitViewDecoder(0)
    assert decoder.decode(wire(frame(goal=tracking_goal(seq=1)))).message.goal_changed
    new_goal = tracking_goal(seq=2, lifters="rock")
    bad = rewired(frame(goal=new_goal), t=math.nan)
    assert decoder.decode(bad).message is None
    view = decoder.decode(wire(frame(goal=new_goal))).message
    assert view.goal_changed and view.goal.lifters == "rock"


@given(
    subunit=st.integers(0, 11),
    seqs=st.lists(
        st.tuples(
            st.integers(0, 2**62),
            st.integers(0, 2**62),
            st.sampled_from([-1, 0, 1]),
            st.booleans(),
            st.booleans(),
        ),
        min_size=1,
        max_size=4,
    ),
)
def test_the_command_encoder_writes_command_messages(subunit, seqs) -> None:  # noqa: ANN001
    encoder = protocol.CommandEncoder(subunit)
    for seq, state_seq, eta, pump, stop in seqs:  # one map reused: no stale fields
        expected = protocol.CommandMessage(subunit, seq, state_seq, eta, pump, stop)
        payload = encoder.encode(seq, state_seq, eta, pump, stop)
        assert payload == protocol.encode(expected)
        assert protocol.decode_command(payload, 12).message == expected


@pytest.mark.parametrize(
    "field, bad",
    [
        (field, bad)
        for field in ("id", "seq", "state_seq", "eta")
        for bad in (None, "1", 1.0, True, -2, 2**63, math.nan)
    ]
    + [("id", 12), ("eta", 2)]
    + [(flag, bad) for flag in ("pump", "stop") for bad in (None, 0, 1, "true")],
)
def test_a_command_with_any_bad_field_is_refused(field: str, bad: object) -> None:
    good = protocol.CommandMessage(3, 5, 4, 1, True)
    decoded = protocol.decode_command(rewired(good, **{field: bad}), 12)
    assert decoded.message is None and field in decoded.error
