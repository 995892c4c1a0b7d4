"""A bus fuzzer: mutated real payloads and garbage, published on a live robot's keys.

It learns what is in use by listening (every key it may read, with a payload of each),
then publishes, round-robin over every key of the robot, a bounded number of messages:
random bytes, valid msgpack of the wrong shape, real payloads with a field changed to
a wrong type, NaN or infinity, a huge integer or string, another protocol version,
stale and future sequence numbers, and a few oversized (10 MB) payloads. It never
waits on the robot, only on its own budget (messages and seconds).
"""

import math
import random
import threading
import time
from collections.abc import Callable

import msgpack
import zenoh

from bcsr.agents import protocol

OVERSIZED_BYTES = 10 * 1024 * 1024
OVERSIZED_EVERY = 2500
"""One 10 MB payload in this many messages: a handful per run, each a real test of
the receivers' size limits without filling the machine's memory."""


def _mutations(rng: random.Random) -> list[Callable[[dict], object]]:
    def wrong_type(m: dict) -> dict:
        key = rng.choice(sorted(m))
        return {**m, key: rng.choice([None, "x", [1, 2], {"a": 1}, True, b"\x00"])}

    def non_finite(m: dict) -> dict:
        key = rng.choice(sorted(m))
        value = rng.choice([math.nan, math.inf, -math.inf])
        return {**m, key: [value] * 12 if isinstance(m[key], list) else value}

    def huge(m: dict) -> dict:
        key = rng.choice(sorted(m))
        return {**m, key: rng.choice([2**63 - 1, -(2**63), "y" * 100_000])}

    def version(m: dict) -> dict:
        return {**m, "v": rng.choice([0, 1, 2, 99, "3", None])}

    def sequence(m: dict) -> dict:
        numbers = {k: v for k, v in m.items() if k in ("seq", "state_seq")}
        if not numbers:
            return wrong_type(m)
        return {k: rng.choice([0, 2**62, 2**61, -1]) for k in numbers} | {
            k: v for k, v in m.items() if k not in numbers
        }

    return [wrong_type, non_finite, huge, version, sequence]


class BusFuzzer:
    """Publishes bounded fuzz on one robot's keys through ``session``."""

    def __init__(
        self,
        session: zenoh.Session,
        keys: protocol.Keys,
        subunits: int,
        listen_on: str | None = None,
        sequence_attacks: bool = True,
    ):
        """``listen_on``: what to learn from (default: every key of the robot; a
        role that may read less must say what it may read). ``sequence_attacks``:
        also send well-formed messages with stale and future sequence numbers."""
        self.sequence_attacks = sequence_attacks
        self.session = session
        self.keys = keys
        self.rng = random.Random(20261216)
        self.samples: dict[str, dict] = {}
        self._learnt = threading.Condition()
        self.sent = 0
        self.sent_by_key: dict[str, int] = {}
        self._subscriber = session.declare_subscriber(
            listen_on or f"{keys.prefix}/**", self._learn
        )
        self.targets = [
            keys.state,
            keys.event,
            keys.reset,
            keys.goal,
            keys.outcome,
            keys.tracker_poses,
            *(keys.command(i) for i in range(subunits)),
        ]

    def _learn(self, sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        if key not in self.samples:
            try:
                data = msgpack.unpackb(sample.payload.to_bytes(), raw=False)
            except Exception:  # anything unreadable is not a sample
                return
            if isinstance(data, dict):
                with self._learnt:
                    self.samples[key] = data
                    self._learnt.notify_all()

    def learn(self, key: str, timeout_s: float = 60.0) -> None:
        """Listen until a payload of ``key`` has been seen, then stop listening."""
        with self._learnt:
            if not self._learnt.wait_for(lambda: key in self.samples, timeout_s):
                raise TimeoutError(f"nothing heard on {key}")
        self._subscriber.undeclare()

    def payload(self) -> bytes:
        """One fuzz payload, for any key."""
        if self.sent % OVERSIZED_EVERY == OVERSIZED_EVERY - 1:
            return b"\x81" + bytes(OVERSIZED_BYTES)
        choice = self.rng.random()
        if choice < 0.2 or not self.samples:
            return bytes(
                self.rng.getrandbits(8) for _ in range(self.rng.randint(0, 64))
            )
        if choice < 0.3:
            return msgpack.packb(self.rng.choice([[], 1, "kind", {"v": 3}, None]))
        sample = self.rng.choice(list(self.samples.values()))
        mutations = _mutations(self.rng)
        if not self.sequence_attacks:
            mutations = mutations[:-1]  # the last one makes well-formed forgeries
        mutate = self.rng.choice(mutations)
        try:
            return msgpack.packb(mutate(dict(sample)), use_bin_type=True)
        except (OverflowError, TypeError, ValueError):
            return bytes(8)

    def run(self, messages: int = 10_000, seconds: float = 60.0) -> int:
        """Publish up to ``messages`` within ``seconds``; return how many went."""
        deadline = time.monotonic() + seconds
        while self.sent < messages and time.monotonic() < deadline:
            key = self.targets[self.sent % len(self.targets)]
            # Blocking, not zenoh's default of dropping under congestion: every
            # message sent reaches its subscribers, so each one can be accounted for.
            self.session.put(
                key, self.payload(), congestion_control=zenoh.CongestionControl.BLOCK
            )
            self.sent_by_key[key] = self.sent_by_key.get(key, 0) + 1
            self.sent += 1
        return self.sent
