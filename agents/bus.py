"""Opening a zenoh session the same way in every bcsr process.

On one machine everything runs with no router and no configuration: the world listens
on a loopback endpoint and every other process connects to it as a zenoh client, with
multicast scouting off (nothing leaves 127.0.0.1). Across machines the same flags point
the processes at each other or at a zenoh router, or ``--config FILE.json5`` takes a
full zenoh configuration, as zenoh's own tools do. ``--credentials`` secures the links
(``bcsr.agents.access``): user/password, access rules where the process listens, and
with ``bcsr keys --tls`` credentials zenoh's TLS with mutual authentication.
"""

import argparse
import ipaddress
import json
import logging
import re
import threading
import time
from dataclasses import dataclass

import zenoh

from bcsr.agents import access

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"
"""Where the world listens and the others connect unless told otherwise."""

TLS_DEFAULT_ENDPOINT = "tls/127.0.0.1:7447"
"""The same, for processes with TLS credentials (``bcsr keys --tls``)."""

CONNECT_RETRY_S = (0.05, 1.0)
"""First and longest wait between connection attempts while the world is not up."""


ZENOH_PROTOCOLS = (
    "tcp",
    "udp",
    "tls",
    "quic",
    "ws",
    "unixsock-stream",
    "unixpipe",
    "serial",
    "vsock",
)
"""The link protocols of zenoh's endpoints (``<proto>/<address>``). Which of them this
zenoh build includes is zenoh's to say when it opens; a name outside these is a typo,
which zenoh would take and then retry forever."""

HOST_PORT_PROTOCOLS = ("tcp", "udp", "tls", "quic")
"""Protocols whose address is ``HOST:PORT`` (an IPv6 host in brackets)."""

_HOSTNAME = re.compile(r"[A-Za-z0-9_]([A-Za-z0-9_.-]{0,252})")
"""A host name as a resolver takes it: letters, digits, ``-``, ``_`` and dots."""


def endpoint_problem(endpoint: str) -> str | None:
    """Why ``endpoint`` is not a zenoh endpoint, or None if it is one.

    ``<proto>/<address>[?<metadata>][#<config>]``, with ``proto`` one of
    ``ZENOH_PROTOCOLS`` and, for tcp, udp, tls and quic, an address ``HOST:PORT``
    with a port 0..65535 (``tcp/0.0.0.0:7447``, ``tls/[::1]:7447``,
    ``tcp/robot.local:7447``). Only the form is checked: whether the host is reachable
    is for opening to find.
    """
    proto, slash, rest = endpoint.partition("/")
    address = rest.split("#", 1)[0].split("?", 1)[0]
    if not (proto and slash and address):
        return (
            f"{endpoint!r} is not a zenoh endpoint <protocol>/<address>, such as "
            "tcp/127.0.0.1:7447"
        )
    if proto not in ZENOH_PROTOCOLS:
        return (
            f"{endpoint!r}: unknown protocol {proto!r}; zenoh's are "
            f"{', '.join(ZENOH_PROTOCOLS)}"
        )
    if proto not in HOST_PORT_PROTOCOLS:
        return None
    host, colon, port = address.rpartition(":")
    if not (colon and host):
        return (
            f"{endpoint!r}: a {proto} address is HOST:PORT, such as "
            f"{proto}/127.0.0.1:7447"
        )
    if not (port.isascii() and port.isdigit() and int(port) <= 65535):
        return f"{endpoint!r}: the port must be a number 0..65535, got {port!r}"
    if host.startswith("[") and host.endswith("]"):
        try:
            ipaddress.IPv6Address(host[1:-1].split("%", 1)[0])
        except ValueError:
            return f"{endpoint!r}: {host} is not an IPv6 address"
        return None
    if ":" in host or "[" in host or "]" in host:
        return (
            f"{endpoint!r}: an IPv6 host goes in brackets, such as {proto}/[::1]:7447"
        )
    if host.replace(".", "").isdigit():
        try:
            ipaddress.IPv4Address(host)
        except ValueError:
            return f"{endpoint!r}: {host} is not an IPv4 address"
        return None
    if not _HOSTNAME.fullmatch(host):
        return f"{endpoint!r}: {host!r} is not a host name or address"
    return None


def endpoint(text: str) -> str:
    """An argparse type for a zenoh endpoint (``endpoint_problem``)."""
    problem = endpoint_problem(text)
    if problem is not None:
        raise argparse.ArgumentTypeError(problem)
    return text


@dataclass(frozen=True)
class BusOptions:
    """Where a process finds the bus."""

    listen: tuple[str, ...] = ()
    connect: tuple[str, ...] = ()
    config_file: str | None = None
    robot: str = "robot"
    credentials_file: str | None = None
    """A role's credentials (``bcsr keys``): user/password on every link (TLS too, if
    they name certificates), and for a world or router that listens the password
    dictionary and access rules it enforces."""


ROBOT_HELP = "robot name: every key is under bcsr/<robot>/ (default: %(default)s)"


def add_bus_arguments(
    parser: argparse.ArgumentParser, robot_help: str = ROBOT_HELP
) -> None:
    """``--robot``, ``--listen``, ``--connect`` and ``--config``, for every process.

    ``robot_help``: what ``--robot`` means to this process (to the hardware bridge, the
    robot's file, which names it).
    """
    bus = parser.add_argument_group("bus (zenoh)")
    bus.add_argument("--robot", default="robot", help=robot_help)
    bus.add_argument(
        "--listen",
        action="append",
        type=endpoint,
        default=[],
        metavar="ENDPOINT",
        help="zenoh endpoint to listen on, e.g. tcp/0.0.0.0:7447 (repeatable)",
    )
    bus.add_argument(
        "--connect",
        action="append",
        type=endpoint,
        default=[],
        metavar="ENDPOINT",
        help="zenoh endpoint to connect to, e.g. tcp/192.168.1.5:7447 "
        f"(repeatable; default: {DEFAULT_ENDPOINT}, or {TLS_DEFAULT_ENDPOINT} with "
        "TLS credentials)",
    )
    bus.add_argument(
        "--config",
        metavar="FILE.json5",
        help="a zenoh configuration file; --listen/--connect, if given, replace "
        "its listen/connect endpoint lists",
    )
    bus.add_argument(
        "--credentials",
        metavar="FILE",
        help="this process's role credentials, from bcsr keys: zenoh user/password "
        "authentication (a world that listens also enforces the access rules); "
        "from bcsr keys --tls also TLS with mutual authentication, on tls/ endpoints "
        "only; added to --config if both are given",
    )


def add_process_arguments(
    parser: argparse.ArgumentParser, robot_help: str = ROBOT_HELP
) -> None:
    """``--log-level`` and the bus flags, for every bcsr process."""
    parser.add_argument(
        "--log-level", default="WARNING", choices=("DEBUG", "INFO", "WARNING", "ERROR")
    )
    add_bus_arguments(parser, robot_help)


def configure_logging(arguments: argparse.Namespace, who: str) -> None:
    """Log to standard error as ``who: LEVEL message``."""
    import logging

    logging.basicConfig(
        level=arguments.log_level, format=f"{who}: %(levelname)s %(message)s"
    )


def bus_options(arguments: argparse.Namespace) -> BusOptions:
    """The BusOptions from parsed ``add_bus_arguments`` flags."""
    return BusOptions(
        tuple(arguments.listen),
        tuple(arguments.connect),
        arguments.config,
        arguments.robot,
        getattr(arguments, "credentials", None),
    )


def default_endpoint(credentials: "access.Credentials | None") -> str:
    """Where to listen or connect when no endpoint is given: TLS with TLS credentials.

    The same loopback address and port either way: a TLS deployment need not name
    an endpoint on one machine any more than a plain one does.
    """
    return TLS_DEFAULT_ENDPOINT if credentials and credentials.tls else DEFAULT_ENDPOINT


def _mode(conf: zenoh.Config) -> str:
    return json.loads(conf.get_json("mode")) or "peer"  # zenoh's default mode


def _endpoints(conf: zenoh.Config, which: str) -> list[str]:
    """The ``listen`` or ``connect`` endpoints ``conf`` will use in its mode.

    zenoh lets a list be given per mode ({router: [...], peer: [...]}), as its own
    defaults are.
    """
    endpoints = json.loads(conf.get_json(f"{which}/endpoints"))
    if isinstance(endpoints, dict):
        endpoints = endpoints.get(_mode(conf))
    return [str(endpoint) for endpoint in endpoints or []]


def listens(conf: zenoh.Config) -> bool:
    """Whether a session opened with ``conf`` accepts links (a client never does)."""
    return _mode(conf) != "client" and bool(_endpoints(conf, "listen"))


def make_config(
    options: BusOptions, serves: bool, mode: str | None = None
) -> zenoh.Config:
    """The zenoh configuration of a process.

    ``serves``: the world (or bridge), which others connect to. With no endpoints
    given it listens on ``DEFAULT_ENDPOINT`` as a peer (``TLS_DEFAULT_ENDPOINT`` with
    TLS credentials); every other process connects there as a client. A world told to
    ``--connect`` (to a router) listens only where ``--listen`` says, and so by
    default nowhere. ``mode``: another zenoh mode than those (``"router"``, for
    ``bcsr router``). A ``--config`` file is used as it is, except that ``--listen``
    or ``--connect`` endpoints, if given, replace its list of listen or connect
    endpoints (they are not added to it).

    With ``--credentials``, the role's user and password go on every link. Only a
    session that listens also takes the password dictionary and the access rules:
    they are for those who connect to it, and a world connected to a router must not
    hold the router's link to the world's rules. With TLS credentials, zenoh's TLS
    with mutual authentication on every link, which must then all be ``tls/``.
    ``ValueError`` for an unreadable file or a bad endpoint, with no secret in it.
    """
    credentials = (
        access.load(options.credentials_file)
        if options.credentials_file is not None
        else None
    )
    fallback = default_endpoint(credentials)
    if options.config_file is not None:
        try:
            conf = zenoh.Config.from_file(options.config_file)
        except Exception as error:  # zenoh raises ZError on bad files
            raise ValueError(
                f"cannot read zenoh config {options.config_file}: {error}"
            ) from error
    else:
        conf = zenoh.Config()
        conf.insert_json5("mode", json.dumps("peer" if serves else "client"))
        conf.insert_json5("scouting/multicast/enabled", "false")
        if serves and not options.listen and not options.connect:
            conf.insert_json5("listen/endpoints", json.dumps([fallback]))
        elif serves and not options.listen:
            # Not zenoh's peer default (tcp/[::]:0: every interface, a random port,
            # and no rules there, for a session that holds none).
            conf.insert_json5("listen/endpoints", "[]")
        if not serves and not options.connect:
            conf.insert_json5("connect/endpoints", json.dumps([fallback]))
    if mode is not None:
        conf.insert_json5("mode", json.dumps(mode))
    try:
        if options.listen:
            conf.insert_json5("listen/endpoints", json.dumps(list(options.listen)))
        if options.connect:
            conf.insert_json5("connect/endpoints", json.dumps(list(options.connect)))
    except Exception as error:
        raise ValueError(f"bad zenoh endpoint: {error}") from None
    for which, given in (("listen", options.listen), ("connect", options.connect)):
        # Given ones are the flags'; the others a --config file's (or our defaults).
        source = (
            f"argument --{which}"
            if given
            else f"--config {options.config_file}: {which} endpoint"
        )
        for address in _endpoints(conf, which):
            problem = endpoint_problem(address)
            if problem is not None:
                raise ValueError(f"{source}: {problem}")
    if credentials is not None:
        accepts = listens(conf)
        conf.insert_json5(
            "transport/auth/usrpwd", json.dumps(credentials.usrpwd(accepts))
        )
        if accepts and credentials.access_control is not None:
            conf.insert_json5("access_control", json.dumps(credentials.access_control))
        if credentials.tls is not None:
            _check_tls(conf, options.credentials_file, credentials.tls)
            conf.insert_json5(
                "transport/link/tls", json.dumps(credentials.tls.zenoh(accepts))
            )
    return conf


def _check_tls(conf: zenoh.Config, credentials_file, tls: "access.TlsFiles") -> None:
    """A clear ``ValueError`` before zenoh's own, for missing files or plain links.

    A plain link with TLS credentials would send the password unencrypted, and the
    rules (which match certificates too) would give it no rights anyway.
    """
    unreadable = tls.unreadable()
    if unreadable:
        raise ValueError(
            f"credentials {credentials_file}: TLS file "
            f"{', '.join(unreadable)} is missing or unreadable (bcsr keys --tls "
            "writes them beside the credentials)"
        )
    for endpoint in _endpoints(conf, "listen") + _endpoints(conf, "connect"):
        if endpoint.split("/", 1)[0] != "tls":
            raise ValueError(
                f"credentials {credentials_file} are for TLS (bcsr keys --tls): "
                f"endpoint {endpoint} must be tls/HOST:PORT"
            )


def open_session(
    options: BusOptions,
    serves: bool = False,
    give_up_after_s: float | None = None,
    on_retry=None,
) -> zenoh.Session:
    """Open a session, retrying until whoever we connect to is up.

    Processes may start in any order: an agent started before the world keeps trying,
    with a growing wait, until the world listens (or ``give_up_after_s`` passes).
    """
    conf = make_config(options, serves)
    if serves and not options.connect:
        # Only listening: retrying cannot help (the port is taken, or not ours).
        try:
            return zenoh.open(conf)
        except zenoh.ZError as error:
            raise ConnectionError(f"cannot listen: {error}") from None
    wait_s, longest_s = CONNECT_RETRY_S
    started = time.monotonic()
    attempt = 0
    while True:
        try:
            return zenoh.open(conf)
        except zenoh.ZError as error:
            attempt += 1
            if (
                give_up_after_s is not None
                and time.monotonic() - started > give_up_after_s
            ):
                raise ConnectionError(f"no zenoh peer reachable: {error}") from None
            if on_retry is not None:
                on_retry(attempt, str(error))
            time.sleep(wait_s)
            wait_s = min(longest_s, wait_s * 1.5)
            conf = make_config(options, serves)  # a Config is consumed by open


def waiting_notice(log: "logging.Logger", options: BusOptions):
    """An ``on_retry`` for ``open_session`` that says what the process waits for.

    At the default log level, at the first failed attempt and every tenth after: a
    process started before its world must not look hung.
    """
    try:
        credentials = (
            access.load(options.credentials_file)
            if options.credentials_file is not None
            else None
        )
    except ValueError:
        credentials = None  # make_config says what is wrong with the file
    where = ", ".join(options.connect) or default_endpoint(credentials)

    def notice(attempt: int, error: str) -> None:
        if attempt == 1 or attempt % 10 == 0:
            log.warning(
                "waiting for the world at %s (attempt %d): %s", where, attempt, error
            )

    return notice


def guarded(callback, on_error):
    """``callback`` for a zenoh subscriber, with any exception passed to ``on_error``.

    An exception escaping a callback would be printed by zenoh and the sample lost
    without a count; this keeps a bug in handling one message from going unnoticed.
    """

    def handler(sample: "zenoh.Sample") -> None:
        try:
            callback(sample)
        except Exception as error:
            on_error(error)

    return handler


class Inbox:
    """Samples from a zenoh callback, handed to the control loop.

    For samples that the loop must handle itself (the simulation changes on one
    thread only): the callback only appends the raw payload; the loop decodes.
    ``keep_latest`` keeps only the newest sample (like zenoh's RingChannel of size 1)
    and lets the loop wait for one with a timeout, which zenoh's channels do not offer.
    """

    def __init__(
        self, keep_latest: bool, condition: "threading.Condition | None" = None
    ):
        """An empty inbox.

        ``condition``: share one with other inboxes, so a loop waiting on any of them
        wakes when any receives.
        """
        import collections

        self._condition = condition or threading.Condition()
        self._items: collections.deque = collections.deque(
            maxlen=1 if keep_latest else None
        )

    def callback(self, sample: "zenoh.Sample") -> None:
        """The zenoh callback: store (key, payload bytes, kind) and wake the loop."""
        item = (str(sample.key_expr), sample.payload.to_bytes(), sample.kind)
        with self._condition:
            self._items.append(item)
            self._condition.notify_all()

    def get(self, timeout_s: float | None) -> tuple[str, bytes, object] | None:
        """The oldest item (or the newest, with ``keep_latest``).

        Waits up to ``timeout_s`` for one (forever if None); None if there is none.
        """
        with self._condition:
            if not self._items and timeout_s is not None and timeout_s > 0:
                self._condition.wait(timeout_s)
            elif not self._items and timeout_s is None:
                while not self._items:
                    self._condition.wait()
            return self._items.popleft() if self._items else None

    def wait(self, timeout_s: float) -> None:
        """Wait until something arrives (in any inbox sharing the condition)."""
        with self._condition:
            if not self._items and timeout_s > 0:
                self._condition.wait(timeout_s)

    def wake(self) -> None:
        """Wake a loop waiting in ``get`` (to let it see it should stop)."""
        with self._condition:
            self._condition.notify_all()

    def pending(self) -> bool:
        """Whether anything is waiting."""
        with self._condition:
            return bool(self._items)

    def drain(self) -> list[tuple[str, bytes, object]]:
        """Every item waiting now."""
        with self._condition:
            items = list(self._items)
            self._items.clear()
            return items
