"""``bcsr router``: a zenoh router for processes that cannot all reach the world.

Every process, the world included, connects to the router; the router is then the
one session that others connect to, so it holds what the world holds on its own: the
password dictionary and the access rules (the router role's credentials, from
``bcsr keys``), and with ``bcsr keys --tls`` credentials TLS with mutual
authentication. The world connected to it enforces nothing itself.

It is zenoh's own router (a zenoh-python session in router mode); where the
``zenohd`` binary is installed, ``zenohd -c zenohd.json5`` (written by ``bcsr keys``)
does the same. Nothing leaves 127.0.0.1 unless ``--listen`` says so.
"""

import argparse
import sys
import threading
from collections.abc import Sequence

import zenoh

from bcsr.agents import access
from bcsr.agents.bus import BusOptions, configure_logging, default_endpoint, make_config
from bcsr.agents.stopping import on_stop_signals


def build_parser() -> argparse.ArgumentParser:
    """The command-line parser of ``bcsr router``."""
    parser = argparse.ArgumentParser(
        prog="bcsr router",
        description="Run a zenoh router that the world, the coordinator and the "
        "agents all connect to (--connect ENDPOINT on each), for robots whose "
        "processes cannot reach each other directly. With the router role's "
        "credentials (bcsr keys: router.json) it checks every link's user and "
        "password and enforces the access rules; with bcsr keys --tls credentials it "
        "takes only TLS links with a certificate of the robot's authority. Prints "
        "where it listens, then runs until Ctrl-C or SIGTERM.",
    )
    parser.add_argument(
        "--listen",
        action="append",
        default=[],
        metavar="ENDPOINT",
        help="where to listen, e.g. tls/0.0.0.0:7447 (repeatable; default: "
        f"{default_endpoint(None)}, or its tls/ twin with TLS credentials)",
    )
    parser.add_argument(
        "--credentials",
        metavar="FILE",
        help="the router role's credentials from bcsr keys (router.json, with "
        "passwords.txt and, with --tls, router.pem, router.key and ca.pem beside "
        "it); without them the router lets anyone on it act as any role",
    )
    parser.add_argument(
        "--log-level", default="WARNING", choices=("DEBUG", "INFO", "WARNING", "ERROR")
    )
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``bcsr router`` with ``argv``; return the process exit status."""
    parser = build_parser()
    arguments = parser.parse_args(argv)
    configure_logging(arguments, "router")
    credentials = None
    if arguments.credentials is not None:
        try:
            credentials = access.load(arguments.credentials)
        except ValueError as error:
            parser.error(str(error))
        if credentials.dictionary_file is None or credentials.access_control is None:
            # Another role's file would leave every link unchecked and every key open.
            parser.error(
                f"--credentials {arguments.credentials} are {credentials.role}'s: "
                "the router takes router.json, which names the password dictionary "
                "and carries the access rules"
            )
    endpoints = tuple(arguments.listen) or (default_endpoint(credentials),)
    options = BusOptions(listen=endpoints, credentials_file=arguments.credentials)
    try:
        conf = make_config(options, serves=True, mode="router")
    except ValueError as error:
        parser.error(str(error))
    stop = threading.Event()
    on_stop_signals(stop.set)
    try:
        session = zenoh.open(conf)
    except zenoh.ZError as error:
        parser.error(f"cannot listen on {', '.join(endpoints)}: {error}")
    with session:
        if credentials is None:
            security = "insecure: no credentials, anyone on it can act as any role"
        else:
            security = "user/password, access rules" + (
                ", TLS with mutual authentication" if credentials.tls else ""
            )
        print(f"bcsr router: listening on {', '.join(endpoints)} ({security})")
        sys.stdout.flush()
        stop.wait()
    return 0


if __name__ == "__main__":
    sys.exit(main())
