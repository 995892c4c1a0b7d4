"""Who may do what on the bus: roles, their credentials, and zenoh's access control.

Security comes from zenoh itself: user/password authentication on every link, and
access control rules (default deny) enforced by the session that others connect to
(the world, or a router). This module only writes zenoh's configuration:

- ``generate`` makes one credential per role (``world``, ``coordinator``,
  ``agent-<i>``, and ``monitor`` for read-only observers such as ``bcsr launch``
  itself; ``env`` for the PettingZoo bus backend, which plays the coordinator and every
  agent; ``tracker`` for an external tracker), each in a file of its own with 0600
  permissions, and the listening session's password dictionary beside them;
- ``access_control`` writes the rules: ``agent-<i>`` may put only on
  ``agent/<i>/command`` and declare only its own liveliness token; the coordinator
  may put only on ``coordinator/*``; only the world may put ``world/*``; everyone may
  subscribe to what their role reads.

A process takes its role's file with ``--credentials FILE`` (``bus.make_config`` builds
the zenoh configuration from it), or a zenoh ``--config`` written by hand from the same
pieces (``docs/security.md``). Passwords are never logged or printed.
"""

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from bcsr.agents.protocol import Keys

WORLD, COORDINATOR, MONITOR, ENV, TRACKER = (
    "world",
    "coordinator",
    "monitor",
    "env",
    "tracker",
)
DICTIONARY_FILE = "passwords.txt"
"""The listening session's user:password dictionary, beside the role files."""


def agent_role(subunit_id: int) -> str:
    """The role of subunit ``subunit_id``'s agent."""
    return f"agent-{subunit_id}"


def roles(subunits: int) -> list[str]:
    """Every role of a robot of ``subunits`` subunits."""
    return [WORLD, COORDINATOR, MONITOR, ENV, TRACKER] + [
        agent_role(i) for i in range(subunits)
    ]


@dataclass(frozen=True)
class Credentials:
    """One role's credentials, as its ``--credentials`` file holds them.

    The world's also name the password dictionary and carry the access rules it
    enforces as the session others connect to.
    """

    role: str
    user: str
    password: str
    dictionary_file: str | None = None
    access_control: dict[str, Any] | None = None

    def __repr__(self) -> str:  # never a password in a log or a traceback
        return f"Credentials(role={self.role!r}, user={self.user!r})"

    def usrpwd(self) -> dict[str, str]:
        """The zenoh ``transport/auth/usrpwd`` of this role."""
        entry = {"user": self.user, "password": self.password}
        if self.dictionary_file is not None:
            entry["dictionary_file"] = self.dictionary_file
        return entry


def load(path: str | os.PathLike[str]) -> Credentials:
    """A role's credentials file; ``ValueError`` (without its contents) if unusable."""
    try:
        data = json.loads(Path(path).read_text())
        credentials = Credentials(
            role=str(data["role"]),
            user=str(data["user"]),
            password=str(data["password"]),
            dictionary_file=data.get("dictionary_file"),
            access_control=data.get("access_control"),
        )
    except OSError as error:
        raise ValueError(f"cannot read credentials {path}: {error.strerror}") from None
    except (ValueError, KeyError, TypeError):
        raise ValueError(
            f"credentials {path} are not a bcsr credentials file (bcsr keys)"
        ) from None
    if (
        credentials.dictionary_file is not None
        and not Path(credentials.dictionary_file).is_absolute()
    ):
        folder = Path(path).resolve().parent
        credentials = Credentials(
            credentials.role,
            credentials.user,
            credentials.password,
            str(folder / credentials.dictionary_file),
            credentials.access_control,
        )
    return credentials


def _write_private(path: Path, text: str) -> None:
    """Write ``text`` to a file only its owner can read (0600), from the start."""
    flags = os.O_WRONLY | os.O_CREAT | os.O_TRUNC
    descriptor = os.open(path, flags, 0o600)
    with os.fdopen(descriptor, "w") as handle:
        handle.write(text)
    os.chmod(path, 0o600)  # an existing file keeps its mode through O_CREAT


def generate(
    robot: str, subunits: int, folder: str | os.PathLike[str]
) -> dict[str, Path]:
    """Make every role's credentials in ``folder``; return each role's file."""
    import secrets  # here, not at the top: it loads OpenSSL, 4 MB in every agent

    keys = Keys(robot)
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    os.chmod(folder, 0o700)
    passwords = {role: secrets.token_urlsafe(24) for role in roles(subunits)}
    _write_private(
        folder / DICTIONARY_FILE,
        "".join(f"{role}:{password}\n" for role, password in passwords.items()),
    )
    files = {}
    for role, password in passwords.items():
        entry: dict[str, Any] = {"role": role, "user": role, "password": password}
        if role == WORLD:
            entry["dictionary_file"] = DICTIONARY_FILE
            entry["access_control"] = access_control(keys, subunits)
        path = folder / f"{role}.json"
        _write_private(path, json.dumps(entry, indent=2) + "\n")
        files[role] = path
    return files


def _rule(
    rule_id: str, messages: list[str], key_exprs: list[str], flows: list[str]
) -> dict[str, Any]:
    return {
        "id": rule_id,
        "permission": "allow",
        "flows": flows,
        "messages": messages,
        "key_exprs": key_exprs,
    }


def _reads(rule_id: str, key_exprs: list[str]) -> list[dict[str, Any]]:
    """Subscribing to ``key_exprs``, and the samples that reach the subscriber."""
    return [
        _rule(f"{rule_id}: subscribe", ["declare_subscriber"], key_exprs, ["ingress"]),
        _rule(f"{rule_id}: receive", ["put"], key_exprs, ["egress"]),
    ]


def _watches(rule_id: str, key_exprs: list[str]) -> list[dict[str, Any]]:
    """Watching liveliness tokens under ``key_exprs`` (subscriber and queries)."""
    return [
        _rule(
            f"{rule_id}: watch",
            ["declare_liveliness_subscriber", "liveliness_query"],
            key_exprs,
            ["ingress"],
        ),
        _rule(f"{rule_id}: see", ["liveliness_token", "reply"], key_exprs, ["egress"]),
    ]


def _writes(
    rule_id: str, key_exprs: list[str], readers: list[str] | None = None
) -> list[dict[str, Any]]:
    """Putting on ``key_exprs``, and learning of their subscribers.

    Without the second, a zenoh publisher sends nothing: it writes only where it
    knows someone listens. ``readers``: the subscriptions to learn of, where they are
    wider than ``key_exprs`` (the world subscribes to every agent's commands at once).
    """
    return [
        _rule(f"{rule_id}: put", ["put"], key_exprs, ["ingress"]),
        _rule(
            f"{rule_id}: find readers",
            ["declare_subscriber"],
            readers or key_exprs,
            ["egress"],
        ),
    ]


def _announces(rule_id: str, key_exprs: list[str]) -> list[dict[str, Any]]:
    return [_rule(f"{rule_id}: token", ["liveliness_token"], key_exprs, ["ingress"])]


def access_control(keys: Keys, subunits: int) -> dict[str, Any]:
    """The zenoh ``access_control`` of a robot: default deny, each role its rights."""
    p = keys.prefix
    world_reads = [
        keys.all_commands,
        f"{p}/coordinator/**",
        keys.reset,
        keys.tracker_poses,
    ]
    grants: dict[str, list[dict[str, Any]]] = {
        WORLD: _writes(WORLD, [f"{p}/world/**"])
        + _announces(WORLD, [keys.alive_world])
        + _reads(WORLD, world_reads)
        + _watches(WORLD, [f"{p}/alive/**"]),
        COORDINATOR: _writes(COORDINATOR, [f"{p}/coordinator/**"])
        + _announces(COORDINATOR, [keys.alive_coordinator])
        + _reads(COORDINATOR, [keys.state])
        + _watches(COORDINATOR, [keys.alive_world]),
        MONITOR: _reads(MONITOR, [f"{p}/**"]) + _watches(MONITOR, [f"{p}/alive/**"]),
        ENV: _writes(ENV, [f"{p}/coordinator/**", keys.all_commands, keys.reset])
        + _announces(ENV, [keys.alive_coordinator, keys.alive_agents])
        + _reads(ENV, [keys.state, keys.event])
        + _watches(ENV, [f"{p}/alive/**"]),
        TRACKER: _writes(TRACKER, [keys.tracker_poses]),
    }
    for i in range(subunits):
        role = agent_role(i)
        grants[role] = (
            _writes(role, [keys.command(i)], readers=[keys.all_commands])
            + _announces(role, [keys.alive_agent(i)])
            + _reads(role, [keys.state])
            + _watches(role, [keys.alive_agent(i), keys.alive_world])
        )
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": [rule for rules in grants.values() for rule in rules],
        "subjects": [{"id": role, "usernames": [role]} for role in grants],
        "policies": [
            {
                "id": f"{role} policy",
                "rules": [rule["id"] for rule in rules],
                "subjects": [role],
            }
            for role, rules in grants.items()
        ],
    }
