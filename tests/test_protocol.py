"""The wire protocol: round trips, and decoding that never raises on bad input."""

import dataclasses
import math

import msgpack
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from bcsr.agents import protocol
from bcsr.agents.policy import ShapeGoal, TrackingGoal

finite = st.floats(-100.0, 100.0, allow_nan=False)


def tracking_goal(seq: int = 4, target=(1.5, 0.0), lifters="align"):
    return protocol.GoalMessage(
        seq=seq, state_seq=seq - 1, task="track", target_m=target, lifters=lifters
    )


def frame(n: int = 12, seq: int = 5, goal=None, **changes):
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


def wire(message) -> bytes:
    return protocol.encode(message)


def rewired(message, **overrides) -> bytes:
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
        (
            protocol.ResetMessage(seq=8, seed=3, max_ticks=90, rotation_deg=-30.5),
            lambda payload: protocol.decode_reset(payload, 12),
        ),
    ],
)
def test_every_message_round_trips(message, decode) -> None:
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
def test_a_state_frame_with_any_field_replaced_never_raises(overrides) -> None:
    payload = rewired(frame(goal=tracking_goal()), **overrides)
    decoded = protocol.decode_state(payload)
    view = protocol.SubunitViewDecoder(3).decode(payload)
    # Whatever the full decoder accepts, the subunit's decoder accepts too (if the
    # frame has a subunit 3).
    if decoded.message is not None and decoded.message.subunit_count > 3:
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
def test_the_subunit_view_is_that_subunits_part_of_the_frame(n, data, goal) -> None:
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

    def changed(goal) -> bool:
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
def test_the_command_encoder_writes_command_messages(subunit, seqs) -> None:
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


# --- the wire forms, spelled out: the generic codec writes exactly these -------------


def test_every_message_has_the_wire_form_of_protocol_version_1() -> None:
    goal = protocol.GoalMessage(
        seq=2, state_seq=1, task="shape", jam=True, desired_m=[(0.0, 1.0)], done=True
    )
    expected = [
        (
            goal,
            {
                "v": protocol.PROTOCOL_VERSION,
                "kind": "goal",
                "seq": 2,
                "state_seq": 1,
                "task": "shape",
                "jam": True,
                "lifters": "vibrate",
                "cost": "linearised",
                "target": None,
                "desired": [[0.0, 1.0]],
                "done": True,
            },
        ),
        (
            protocol.StateFrame(
                3, 0.3, [1.0], [2.0], [0.5], (1.0, 2.0), goal, [0], 0.5, 7, True, 4
            ),
            {
                "v": protocol.PROTOCOL_VERSION,
                "kind": "state",
                "seq": 3,
                "t": 0.3,
                "x": [1.0],
                "y": [2.0],
                "th": [0.5],
                "centre": [1.0, 2.0],
                "goal": goal.to_wire(),
                "failed": [0],
                "jam": 0.5,
                "dropped": 7,
                "lockstep": True,
                "episode": 4,
                "wall": None,
                "age": None,
                "jam_est": False,
            },
        ),
        (
            protocol.CommandMessage(5, 6, 3, -1, True, False),
            {
                "v": protocol.PROTOCOL_VERSION,
                "kind": "command",
                "id": 5,
                "seq": 6,
                "state_seq": 3,
                "eta": -1,
                "pump": True,
                "stop": False,
            },
        ),
        (
            protocol.EventMessage("failed", None, 1.5, 2.5, "gone"),
            {
                "v": protocol.PROTOCOL_VERSION,
                "kind": "event",
                "event": "failed",
                "id": None,
                "t": 1.5,
                "wall": 2.5,
                "detail": "gone",
            },
        ),
        (
            protocol.OutcomeMessage({"reached": True}),
            {
                "v": protocol.PROTOCOL_VERSION,
                "kind": "outcome",
                "summary": {"reached": True},
            },
        ),
        (
            protocol.ResetMessage(
                1,
                2,
                3,
                [4],
                "corridor",
                0.3,
                "line",
                True,
                {"wheg_speed_mps": 0.03},
                12,
                45.0,
            ),
            {
                "v": protocol.PROTOCOL_VERSION,
                "kind": "reset",
                "seq": 1,
                "seed": 2,
                "max_ticks": 3,
                "failed": [4],
                "arena": "corridor",
                "corridor_width_m": 0.3,
                "start": "line",
                "start_jammed": True,
                "robot_params": {"wheg_speed_mps": 0.03},
                "subunits": 12,
                "rotation_deg": 45.0,
            },
        ),
    ]
    for message, wire_map in expected:
        assert message.to_wire() == wire_map
        assert protocol.encode(message) == msgpack.packb(wire_map, use_bin_type=True)


def test_the_sequence_bound_is_one_constant() -> None:
    assert protocol.SEQUENCE_MAX == protocol.SEED_MAX == 2**62
    top = protocol.SEQUENCE_MAX
    for field in ("seq", "state_seq"):
        good = protocol.CommandMessage(0, 0, 0, 0, False)
        assert protocol.decode_command(rewired(good, **{field: top}), 1).message
        assert not protocol.decode_command(rewired(good, **{field: top + 1}), 1).message
    reset = protocol.ResetMessage(seq=1, seed=0, max_ticks=1)
    assert protocol.decode_reset(rewired(reset, seed=top), 1).message.seed == top
    assert protocol.decode_reset(rewired(reset, seed=top + 1), 1).message is None


@pytest.mark.parametrize(
    "kind, limit, decode",
    [
        ("command", 4096, lambda p: protocol.decode_command(p, 12)),
        ("reset", 65536, lambda p: protocol.decode_reset(p, 12)),
        ("state", 1 << 20, protocol.decode_state),
        ("goal", 1 << 20, protocol.decode_goal),
        ("event", 1 << 20, protocol.decode_event),
        ("outcome", 1 << 20, protocol.decode_outcome),
    ],
)
def test_each_kind_has_its_byte_limit(kind: str, limit: int, decode) -> None:
    padded = msgpack.packb(
        {"v": protocol.PROTOCOL_VERSION, "kind": kind, "pad": "x" * limit}
    )
    decoded = decode(padded)
    assert decoded.message is None and f"over the {limit} byte limit" in decoded.error


def test_optional_keys_may_be_left_out_by_older_senders() -> None:
    pack = lambda value: msgpack.packb(value, use_bin_type=True)  # noqa: E731
    state = frame().to_wire()
    del state["episode"]
    assert protocol.decode_state(pack(state)).message.episode == 0
    reset = pack(
        {
            "v": protocol.PROTOCOL_VERSION,
            "kind": "reset",
            "seq": 1,
            "seed": 0,
            "max_ticks": 9,
        }
    )
    assert protocol.decode_reset(reset, 12).message == protocol.ResetMessage(1, 0, 9)
    assert protocol.decode_reset(reset, 12).message.rotation_deg is None
    event = protocol.EventMessage("started", None, 0.0, 1.0).to_wire()
    del event["detail"]
    assert protocol.decode_event(pack(event)).message.detail == ""
    # A required key left out is refused, saying which.
    del state["jam"]
    assert "jam" in protocol.decode_state(pack(state)).error


def test_a_goal_carries_what_its_task_needs() -> None:
    track = protocol.GoalMessage(1, 0, "track", target_m=(1.0, 0.0))
    assert "needs a target" in protocol.decode_goal(rewired(track, target=None)).error
    shape = protocol.GoalMessage(1, 0, "shape", desired_m=[(1.0, 0.0)])
    assert "desired" in protocol.decode_goal(rewired(shape, desired=None)).error
    assert protocol.decode_goal(rewired(shape, desired=[])).message is None


# --- goals between the control laws and the wire -------------------------------------


def test_a_tracking_goal_crosses_the_wire_unchanged() -> None:
    goal = TrackingGoal(target_m=(1.5, -2.0), lifters="rock", jam=True, cost="exact")
    message = protocol.goal_message(7, 6, goal, done=False)
    assert (message.seq, message.state_seq, message.task) == (7, 6, "track")
    received = protocol.decode_goal(protocol.encode(message)).message
    assert protocol.policy_goal(received, subunit_id=3) == goal


def test_a_shape_goal_from_numpy_rows_crosses_the_wire_as_plain_floats() -> None:
    rows = np.array([[0.1, 0.2], [0.3, 0.4]])
    message = protocol.goal_message(1, 0, ShapeGoal(rows, jam=True), done=True)
    assert message.desired_m == [(0.1, 0.2), (0.3, 0.4)]
    assert all(type(v) is float for point in message.desired_m for v in point)
    received = protocol.decode_goal(protocol.encode(message)).message
    assert protocol.policy_goal(received, 1) == ShapeGoal(message.desired_m, jam=True)
    assert protocol.policy_goal(received, 2) is None  # no row for subunit 2
    assert protocol.policy_goal(None, 0) is None


# --- the agent's decoder agrees with the generic codec --------------------------------

goals = st.one_of(
    st.none(),
    st.builds(
        protocol.GoalMessage,
        seq=st.integers(0, protocol.SEQUENCE_MAX),
        state_seq=st.integers(0, protocol.SEQUENCE_MAX),
        task=st.just("track"),
        jam=st.booleans(),
        lifters=st.sampled_from(protocol.LIFTER_BEHAVIOURS),
        cost=st.sampled_from(protocol.COSTS),
        target_m=st.tuples(finite, finite),
        done=st.booleans(),
    ),
    st.builds(
        protocol.GoalMessage,
        seq=st.integers(0, 50),
        state_seq=st.integers(0, 50),
        task=st.just("shape"),
        jam=st.booleans(),
        desired_m=st.lists(st.tuples(finite, finite), min_size=1, max_size=5),
    ),
)


@st.composite
def frame_sequences(draw) -> list[protocol.StateFrame]:
    """A few frames of one robot, whose goals repeat (as the world relays them)."""
    n = draw(st.integers(1, 8))
    entries = st.lists(finite, min_size=n, max_size=n)
    pool = draw(st.lists(goals, min_size=1, max_size=2))
    sequence = []
    for _ in range(draw(st.integers(1, 6))):
        goal = draw(st.sampled_from(pool))
        if goal is not None:  # the same goal, computed from another frame
            seqs = st.integers(0, protocol.SEQUENCE_MAX)
            goal = dataclasses.replace(goal, seq=draw(seqs), state_seq=draw(seqs))
        sequence.append(
            protocol.StateFrame(
                seq=draw(st.integers(0, protocol.SEQUENCE_MAX)),
                time_s=draw(finite),
                x_m=draw(entries),
                y_m=draw(entries),
                heading_rad=draw(entries),
                centre_m=draw(st.tuples(finite, finite)),
                goal=goal,
                failed=draw(st.lists(st.integers(0, n - 1), max_size=n)),
                jam_level=draw(st.floats(0.0, 1.0)),
                dropped=draw(st.integers(0, 10)),
                lockstep=draw(st.booleans()),
                episode=draw(st.integers(0, 10)),
            )
        )
    return sequence


bad_values = st.one_of(
    st.sampled_from(
        [math.nan, math.inf, -math.inf, -1, 0, 1, 2, 1.5, -0.5, True, False, None, "x"]
        + [protocol.SEQUENCE_MAX, protocol.SEQUENCE_MAX + 1, [], [0], [0] * 9, {}]
    ),
    values,  # and anything else msgpack carries
)


def mutated(wire_map: dict, data) -> dict:
    """``wire_map`` with one entry (maybe nested, maybe in a list) replaced or gone, or
    a list made longer (repeating its last entry) or one entry shorter."""
    target = wire_map
    while True:
        keys = list(target) if isinstance(target, dict) else list(range(len(target)))
        if not keys:
            return wire_map
        key = data.draw(st.sampled_from(keys))
        inner = target[key]
        if isinstance(inner, dict | list) and inner and data.draw(st.booleans()):
            target = inner
            continue
        change = data.draw(
            st.sampled_from(["replace", "delete", "lengthen", "shorten"])
        )
        if change == "delete" and isinstance(target, dict):
            del target[key]
        elif change == "lengthen" and isinstance(inner, list):
            inner.extend([inner[-1] if inner else 0] * data.draw(st.integers(1, 9)))
        elif change == "shorten" and isinstance(inner, list) and inner:
            inner.pop()
        else:
            target[key] = data.draw(bad_values)
        return wire_map


def content(goal) -> object:
    """A goal but for its sequence numbers."""
    return None if goal is None else dataclasses.replace(goal, seq=0, state_seq=0)


def check_the_agents_decoder_agrees(payloads: list[bytes], subunit: int) -> None:
    """Frame by frame, the agent's decoder drops what the generic codec drops, and
    reads what it reads; it says the goal changed whenever its content did."""
    decoder = protocol.SubunitViewDecoder(subunit)
    previous = None
    for payload in payloads:
        expected = protocol.decode(payload, protocol.StateFrame, subunit_id=subunit)
        view = decoder.decode(payload).message
        assert (view is None) == (expected.message is None), expected.error
        if view is None:
            continue
        frame = expected.message
        assert (view.seq, view.time_s, view.subunit_count) == (
            frame.seq,
            frame.time_s,
            frame.subunit_count,
        )
        assert view.position_m == (frame.x_m[subunit], frame.y_m[subunit])
        assert view.heading_rad == frame.heading_rad[subunit]
        assert view.centre_m == frame.centre_m
        assert content(view.goal) == content(frame.goal)
        if content(frame.goal) != previous:
            assert view.goal_changed
        previous = content(frame.goal)


@given(frame_sequences(), st.integers(0, 9))
def test_the_agents_decoder_agrees_with_the_codec_on_valid_frames(
    sequence: list, subunit: int
) -> None:
    payloads = [wire(message) for message in sequence]
    check_the_agents_decoder_agrees(payloads, subunit)
    # From the encoder, the same goal is the same bytes: a change is never made up.
    decoder = protocol.SubunitViewDecoder(subunit)
    previous = None
    for message, payload in zip(sequence, payloads, strict=True):
        view = decoder.decode(payload).message
        if view is not None:
            assert view.goal_changed == (content(message.goal) != previous)
            previous = content(message.goal)


@given(frame_sequences(), st.data())
def test_the_agents_decoder_agrees_with_the_codec_on_mutated_frames(
    sequence: list, data
) -> None:
    subunit = data.draw(st.integers(0, sequence[0].subunit_count))  # or just outside
    payloads = []
    for message in sequence:
        how = data.draw(st.sampled_from(["as sent", "mutated", "mutated", "garbage"]))
        if how == "as sent":  # some frames as sent, for the decoder to remember goals
            payloads.append(wire(message))
        elif how == "garbage":
            payloads.append(data.draw(st.binary(max_size=200)))
        else:
            raw = mutated(message.to_wire(), data)
            payloads.append(msgpack.packb(raw, use_bin_type=True))
    check_the_agents_decoder_agrees(payloads, subunit)


def test_a_remembered_goal_lets_no_number_pass_as_a_flag() -> None:
    decoder = protocol.SubunitViewDecoder(0)
    goal = tracking_goal()
    assert decoder.decode(wire(frame(goal=goal))).message.goal_changed
    # False == 0 in Python: the remembered goal must not let a 0 pass as a flag.
    bad = frame(goal=goal).to_wire()
    bad["goal"]["jam"] = 0
    assert decoder.decode(msgpack.packb(bad)).message is None
    assert protocol.decode_state(msgpack.packb(bad)).message is None


@pytest.mark.parametrize("field", ["seq", "state_seq"])
@pytest.mark.parametrize("bad", [-1, protocol.SEQUENCE_MAX + 1, 1.0, True, None])
def test_a_remembered_goal_still_has_its_numbers_checked(field: str, bad) -> None:
    decoder = protocol.SubunitViewDecoder(0)
    assert decoder.decode(wire(frame(goal=tracking_goal(seq=3)))).message.goal_changed
    again = frame(goal=tracking_goal(seq=4)).to_wire()
    assert not decoder.decode(msgpack.packb(again)).message.goal_changed
    again["goal"][field] = bad
    assert decoder.decode(msgpack.packb(again)).message is None
    assert protocol.decode_state(msgpack.packb(again)).message is None


big = 1.7e308  # finite, but two of them sum to infinity
DELETE = object()


@pytest.mark.parametrize(
    "overrides",
    [
        {"failed": [0] * 13},
        {"failed": [12]},
        {"failed": [-1]},
        {"failed": [True]},
        {"failed": None},
        {"jam": 1.0000001},
        {"jam": 1},
        {"jam": True},
        {"jam": DELETE},
        {"seq": protocol.SEQUENCE_MAX},
        {"seq": protocol.SEQUENCE_MAX + 1},
        {"seq": -1},
        {"seq": 1.0},
        {"dropped": protocol.SEQUENCE_MAX + 1},
        {"episode": -1},
        {"episode": None},
        {"episode": DELETE},
        {"lockstep": 1},
        {"t": 1},
        {"t": math.nan},
        {"t": big, "centre": [big, 0.0]},
        {"centre": [0.0]},
        {"centre": None},
        {"x": [0.0] * 11},
        {"th": [0.0] * 13},
        {"y": [0.0] * 3},
    ],
)
def test_the_agents_decoder_agrees_with_the_codec_at_every_bound(overrides) -> None:
    wire_map = frame(goal=tracking_goal()).to_wire()
    for key, value in overrides.items():
        if value is DELETE:
            del wire_map[key]
        else:
            wire_map[key] = value
    check_the_agents_decoder_agrees([msgpack.packb(wire_map)], subunit=3)


def test_a_reset_rotation_is_nil_or_a_finite_number() -> None:
    reset = protocol.ResetMessage(seq=1, seed=0, max_ticks=1)
    assert protocol.decode_reset(rewired(reset, rotation_deg=None), 12).message
    assert (
        protocol.decode_reset(rewired(reset, rotation_deg=90), 12).message.rotation_deg
        == 90.0
    )
    for bad in (math.nan, math.inf, "north", [1.0]):
        decoded = protocol.decode_reset(rewired(reset, rotation_deg=bad), 12)
        assert decoded.message is None and "rotation_deg" in decoded.error, bad


def _taken(stream: list[int]) -> list[bool]:
    window = protocol.SequenceWindow()
    return [window.take(seq) for seq in stream]


def test_one_forged_frame_costs_a_receiver_at_most_two_genuine_frames() -> None:
    """Brute force: a genuine stream 0..59 with one forged frame, of every number from
    far behind to far beyond the window, inserted at every place. The receiver never
    loses more than RESYNC_FRAMES - 1 genuine frames, and ends on the genuine last."""
    genuine = list(range(60))
    ahead = protocol.FRAME_WINDOW
    for place in range(1, len(genuine) - protocol.RESYNC_FRAMES):
        for forged in [*range(-3, 70), place + ahead - 1, place + ahead, 10**9, 2**62]:
            stream = genuine[:place] + [forged] + genuine[place:]
            window = protocol.SequenceWindow()
            taken = [window.take(seq) for seq in stream]
            lost = sum(not t for t in taken[:place] + taken[place + 1 :])
            assert lost <= protocol.RESYNC_FRAMES - 1, (place, forged)
            assert window.last == genuine[-1]


def test_a_jump_beyond_the_window_is_followed_after_three_frames_in_a_row() -> None:
    far = 10 * protocol.FRAME_WINDOW
    assert _taken([0, 1, far, far + 1, far + 2, far + 3]) == [
        True, True, False, False, True, True,
    ]  # fmt: skip
    # Scattered frames far away never move it.
    assert _taken([0, far, 2 * far, 3 * far, 1]) == [True, False, False, False, True]


def test_a_restart_takes_the_next_frame_whatever_its_number() -> None:
    window = protocol.SequenceWindow()
    assert window.take(5000) and not window.take(0)
    window.restart()  # the world's liveliness token went
    assert window.take(0) and window.take(1) and window.refused == 1
