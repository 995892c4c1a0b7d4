"""The links to the units: one TCP server port per unit, one I/O thread for all.

Each unit connects as a client to its port (``10000 + id`` by default, as the lab's
host code). The bridge keeps one *slot* per unit holding the latest command (latest
wins: a newer one replaces one not yet sent) and sends it:

- at once when an agent's command arrives, unless the unit had a packet less than a
  command period ago (at most ``command_hz``, 20 Hz, per unit), and then as soon as
  the period is up; an unchanged one only if the last packet is 1.5 periods old, so
  that the unit hears from its agent at the agent's pace (10 Hz) without a repeat
  taking the slot the next change needs;
- again after ``resend_s`` (0.25 s) without any, so a unit whose agent is silent or
  failed still hears its standing command (off), as the lab resent its commands;
- never straight from forward to backward or back: one off packet goes between;
- without ever blocking: a unit that is not taking packets (stalled, or its WiFi gone
  quiet: its socket holds bytes unsent) has this one dropped and counted, so nothing
  stale queues up behind it, and the others are not held up.

Incoming bytes are framed with a length cap and parsed strictly (``packets``); a bad
packet is dropped and counted, a stream that cannot be framed drops the link. A link
is *up* while connected and a packet came within ``link_timeout_s``. With an
``address`` in the robot file, a connection from elsewhere is refused and counted.
"""

import collections
import fcntl
import logging
import selectors
import socket
import struct
import sys
import threading
import time
from dataclasses import dataclass, field

from bcsr.world.hardware import packets
from bcsr.world.hardware.config import RobotConfig

log = logging.getLogger("bcsr.bridge.units")

RECEIVE_BYTES = 4096

SIOCOUTQNSD = 0x894B
"""Linux's ioctl for the bytes a socket holds not yet sent (the peer's window shut)."""


def unsent_bytes(connection: socket.socket) -> int:
    """Bytes queued on ``connection`` that the peer has not had room for (Linux).

    A unit that stops reading (stalled, or its WiFi gone quiet) shuts its window;
    whatever the bridge queues then would reach it late and stale. Elsewhere than
    Linux this reads 0, and the kernel's buffer bounds the backlog instead.
    """
    if not sys.platform.startswith("linux"):
        return 0
    try:
        data = fcntl.ioctl(connection.fileno(), SIOCOUTQNSD, b"\0\0\0\0")
    except OSError:
        return 0
    return int(struct.unpack("i", data)[0])


@dataclass
class LinkCounters:
    """What went wrong on the links, counted (a unit's or all units' together)."""

    bad_packets: int = 0
    framing_drops: int = 0
    refused_connections: int = 0
    sends_dropped: int = 0
    packets_received: int = 0
    packets_sent: int = 0


@dataclass
class _Unit:
    port: int
    address: str | None
    listener: socket.socket
    connection: socket.socket | None = None
    framer: packets.Framer = field(default_factory=packets.Framer)
    last_packet_at: float = -1e18
    latest: packets.UnitReading | None = None
    wanted: tuple[int, int] | None = None  # (speed, mode): the slot
    sent: tuple[int, int] | None = None
    sent_at: float = -1e18
    fresh: bool = False  # an agent's command waits to go out, changed or not
    pending: bytes = b""  # the rest of a packet the socket took only part of
    counters: LinkCounters = field(default_factory=LinkCounters)
    sent_log: collections.deque = field(
        default_factory=lambda: collections.deque(maxlen=4096)
    )


class UnitLinks:
    """Every unit's TCP link, served by one thread; commands in slots, latest wins."""

    def __init__(self, config: RobotConfig) -> None:
        """Bind every unit's port on ``config.host`` (``OSError`` if one is taken)."""
        self.config = config
        self.period_s = 1.0 / config.rates.command_hz
        # An agent's unchanged command goes out only this long after the last packet:
        # agents answer every 0.1 s tick, so their repeats pace the unit, but a repeat
        # that comes early (frames bunched by a busy machine) is not worth the slot.
        self.repeat_gap_s = 1.5 * self.period_s
        self._lock = threading.Lock()
        self._selector = selectors.DefaultSelector()
        self._wake_read, self._wake_write = socket.socketpair()
        self._wake_read.setblocking(False)
        self._wake_write.setblocking(False)
        self._selector.register(self._wake_read, selectors.EVENT_READ, ("wake", -1))
        self._units: list[_Unit] = []
        try:
            for unit in sorted(config.units, key=lambda u: u.id):
                listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
                listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
                listener.bind((config.host, unit.port))
                listener.listen(4)
                listener.setblocking(False)
                self._selector.register(
                    listener, selectors.EVENT_READ, ("listen", unit.id)
                )
                self._units.append(_Unit(unit.port, unit.address, listener))
        except OSError:
            self._close_sockets()
            raise
        self._running = True
        self._thread = threading.Thread(
            target=self._serve, name="bcsr-unit-links", daemon=True
        )

    # ------------------------------------------------------------------ the tick's side
    def start(self) -> None:
        """Start serving the links."""
        self._thread.start()

    def command(self, unit_id: int, speed: int, mode: int, fresh: bool = False) -> None:
        """Put (speed, mode) in the unit's slot; the I/O thread sends it.

        ``fresh``: an agent's command, just arrived: it goes out now (within the rate
        cap) even if it repeats the last, so that the unit hears from its agent at the
        agent's own pace. Otherwise (the tick restating what stands) only a change is
        sent now.
        """
        with self._lock:
            unit = self._units[unit_id]
            if unit.wanted == (speed, mode) and not fresh:
                return
            unit.wanted, unit.fresh = (speed, mode), unit.fresh or fresh
        self._wake()

    def link_up(self, unit_id: int) -> bool:
        """Connected, and a packet came within the link timeout."""
        with self._lock:
            unit = self._units[unit_id]
            return unit.connection is not None and (
                time.monotonic() - unit.last_packet_at
                <= self.config.rates.link_timeout_s
            )

    def reading(self, unit_id: int) -> packets.UnitReading | None:
        """The unit's latest packet, if any."""
        with self._lock:
            return self._units[unit_id].latest

    def counters(self) -> LinkCounters:
        """Every link's counters, added up."""
        total = LinkCounters()
        with self._lock:
            for unit in self._units:
                for name in total.__dataclass_fields__:
                    setattr(
                        total,
                        name,
                        getattr(total, name) + getattr(unit.counters, name),
                    )
        return total

    def sent_log(self, unit_id: int) -> list[tuple[float, int, int]]:
        """(monotonic time, speed, mode) of the unit's last packets sent."""
        with self._lock:
            return list(self._units[unit_id].sent_log)

    def close(self) -> None:
        """Send all-off to every unit, repeatedly, then close every socket.

        Called in a ``finally``: whatever ended the bridge, every unit connected is
        told ``off`` ``all_off_repeats`` times, a command period apart.
        """
        off_command = (0, self.config.modes.off)
        with self._lock:
            # Should the I/O thread outlive its join on a starved machine, all it can
            # still send is off.
            for unit in self._units:
                unit.wanted = off_command
        self._running = False
        self._wake()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)
        off = packets.encode_command(*off_command)
        for repeat in range(self.config.rates.all_off_repeats):
            with self._lock:
                for unit in self._units:
                    if unit.connection is not None:
                        self._send_now(unit, off, off_command, behind_unread=True)
            if repeat + 1 < self.config.rates.all_off_repeats:
                time.sleep(self.period_s)
        self._close_sockets()

    # ------------------------------------------------------------------ the I/O thread
    def _wake(self) -> None:
        try:
            self._wake_write.send(b"w")
        except (BlockingIOError, OSError):
            pass  # a wake-up is already pending, or the links are closing

    def _serve(self) -> None:
        while self._running:
            timeout = self._send_due()
            for key, _ in self._selector.select(timeout):
                kind, unit_id = key.data
                if kind == "wake":
                    try:
                        while self._wake_read.recv(4096):
                            pass
                    except BlockingIOError:
                        pass
                elif kind == "listen":
                    self._accept(unit_id)
                else:
                    self._receive(unit_id)

    def _accept(self, unit_id: int) -> None:
        unit = self._units[unit_id]
        try:
            connection, (address, _) = unit.listener.accept()
        except OSError:
            return
        if unit.address is not None and address != unit.address:
            with self._lock:
                unit.counters.refused_connections += 1
            log.warning("unit %d: refused a connection from %s", unit_id, address)
            connection.close()
            return
        connection.setblocking(False)
        connection.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        with self._lock:
            if unit.connection is not None:  # the unit reconnected: the new one wins
                self._drop_locked(unit_id, "replaced by a new connection")
            unit.connection, unit.framer = connection, packets.Framer()
            unit.pending, unit.sent, unit.sent_at = b"", None, -1e18
        self._selector.register(connection, selectors.EVENT_READ, ("unit", unit_id))
        log.info("unit %d connected from %s", unit_id, address)

    def _receive(self, unit_id: int) -> None:
        unit = self._units[unit_id]
        connection = unit.connection
        if connection is None:
            return
        try:
            data = connection.recv(RECEIVE_BYTES)
        except BlockingIOError:
            return
        except OSError as error:
            data, reason = b"", str(error)
        else:
            reason = "closed by the unit"
        with self._lock:
            if not data:
                self._drop_locked(unit_id, reason)
                return
            try:
                frames = unit.framer.feed(data)
            except packets.FramingError as error:
                unit.counters.framing_drops += 1
                self._drop_locked(unit_id, str(error))
                return
            for frame in frames:
                try:
                    reading = packets.parse_reading(frame)
                except packets.PacketError as error:
                    unit.counters.bad_packets += 1
                    log.debug("unit %d: dropped a packet: %s", unit_id, error)
                    continue
                unit.latest = reading
                unit.last_packet_at = time.monotonic()
                unit.counters.packets_received += 1

    def _drop_locked(self, unit_id: int, reason: str) -> None:
        unit = self._units[unit_id]
        if unit.connection is None:
            return
        try:
            self._selector.unregister(unit.connection)
        except (KeyError, ValueError):
            pass
        unit.connection.close()
        unit.connection, unit.pending = None, b""
        unit.last_packet_at = -1e18
        log.warning("unit %d: link dropped (%s)", unit_id, reason)

    def _send_due(self) -> float:
        """Send what is due; return the seconds until something next is."""
        now = time.monotonic()
        next_due = self.config.rates.resend_s
        with self._lock:
            for unit in self._units:
                if unit.connection is None or unit.wanted is None:
                    continue
                changed = unit.wanted != unit.sent
                if (
                    unit.fresh
                    and not changed
                    and now - unit.sent_at < self.repeat_gap_s
                ):
                    # An agent's repeat so soon after the last packet would only take
                    # the slot a change may need next: the unit has heard it already.
                    unit.fresh = False
                urgent = changed or unit.fresh
                due = unit.sent_at + (
                    self.period_s if urgent else self.config.rates.resend_s
                )
                if now < due:
                    next_due = min(next_due, due - now)
                    continue
                wanted = unit.wanted
                reversing = self._reverses(unit.sent, wanted)
                if reversing:
                    wanted = (0, self.config.modes.off)  # the zero tick between
                sent = self._send_now(unit, packets.encode_command(*wanted), wanted)
                if sent and not reversing:
                    unit.fresh = False
        return max(0.0, next_due)

    def _reverses(self, sent: tuple[int, int] | None, wanted: tuple[int, int]) -> bool:
        modes = self.config.modes
        drives = {modes.forward, modes.backward}
        return (
            sent is not None
            and sent[1] in drives
            and wanted[1] in drives
            and sent[1] != wanted[1]
        )

    def _send_now(
        self,
        unit: _Unit,
        packet: bytes,
        command: tuple[int, int],
        behind_unread: bool = False,
    ) -> bool:
        """Send without blocking: a packet the socket will not take is dropped.

        ``behind_unread``: queue it even behind bytes the unit has not taken yet
        (all-off: it must arrive, after whatever is queued, and TCP keeps the order).
        Returns whether the packet went.
        """
        connection = unit.connection
        if connection is None:
            return False
        now = time.monotonic()
        if not behind_unread and unsent_bytes(connection) > 0:
            # Latest wins: queue nothing behind packets the unit has not taken; its
            # slot is sent once it reads again.
            return self._dropped(unit, now)
        try:
            if unit.pending:  # finish the packet the socket took part of, first
                unit.pending = unit.pending[connection.send(unit.pending) :]
                if unit.pending:
                    return self._dropped(unit, now)
            taken = connection.send(packet)
        except OSError:  # BlockingIOError among them: the socket took nothing
            return self._dropped(unit, now)
        unit.pending = packet[taken:]
        unit.sent, unit.sent_at = command, now
        unit.counters.packets_sent += 1
        unit.sent_log.append((now, command[0], command[1]))
        return True

    def _dropped(self, unit: _Unit, now: float) -> bool:
        """Count a packet the unit would not take; try again a period from now."""
        unit.counters.sends_dropped += 1
        unit.sent_at = now
        return False

    def _close_sockets(self) -> None:
        for unit in self._units:
            for sock in (unit.connection, unit.listener):
                if sock is not None:
                    try:
                        sock.close()
                    except OSError:
                        pass
            unit.connection = None
        self._wake_read.close()
        self._wake_write.close()
        self._selector.close()
