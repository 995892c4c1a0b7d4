"""Who may do what on the bus: roles, their credentials, and zenoh's access control.

Security comes from zenoh itself: user/password authentication on every link, and
access control rules (default deny) enforced by the session that others connect to
(the world, or a router). This module only writes zenoh's configuration:

- ``generate`` makes one credential per role (``world``, ``coordinator``,
  ``agent-<i>``, and ``monitor`` for read-only observers such as ``bcsr launch``
  itself; ``env`` for the PettingZoo bus backend, which plays the coordinator and every
  agent; ``tracker`` for an external tracker; ``router`` for a zenoh router between
  them), each in a file of its own with 0600 permissions, and the listening session's
  password dictionary beside them; with ``tls``, also a certificate authority and one
  certificate per role (its common name the role's), for zenoh's TLS with mutual
  authentication, and then the access rules require both a role's password and its
  certificate;
- ``access_control`` writes the rules: ``agent-<i>`` may put only on
  ``agent/<i>/command`` and declare only its own liveliness token; the coordinator
  may put only on ``coordinator/*``; only the world may put ``world/*``; everyone may
  subscribe to what their role reads.

A process takes its role's file with ``--credentials FILE`` (``bus.make_config`` builds
the zenoh configuration from it), or a zenoh ``--config`` written by hand from the same
pieces (``docs/security.md``); ``zenohd.json5``, beside the role files, is the router's
for the ``zenohd`` binary. Passwords and keys are never logged or printed.

Certificates are made with the ``cryptography`` package (``pip install 'bcsr[tls]'``),
imported only to make them: an agent process only reads the files' paths.
"""

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from bcsr.agents.protocol import Keys

WORLD, COORDINATOR, MONITOR, ENV, TRACKER, ROUTER = (
    "world",
    "coordinator",
    "monitor",
    "env",
    "tracker",
    "router",
)
LISTENING_ROLES = (WORLD, ROUTER)
"""The roles whose credentials carry the password dictionary and the access rules: the
session the others connect to is the world's, or a router's."""
DICTIONARY_FILE = "passwords.txt"
"""The listening session's user:password dictionary, beside the role files."""
CA_CERTIFICATE_FILE = "ca.pem"
"""The certificate authority every role's certificate is checked against."""
CA_KEY_FILE = "ca.key"
"""The authority's private key, when ``generate`` made the authority itself."""
ZENOHD_CONFIG_FILE = "zenohd.json5"
"""A configuration for the ``zenohd`` router binary, the router role's."""
LOOPBACK_NAMES = ("localhost", "127.0.0.1", "::1")
"""Names every certificate carries, so that a session on this machine verifies."""
CERTIFICATE_DAYS = 365
"""How long a role's certificate is valid: a year, then ``bcsr keys`` again."""
AUTHORITY_DAYS = 3650
"""How long an authority ``generate`` makes is valid."""


def agent_role(subunit_id: int) -> str:
    """The role of subunit ``subunit_id``'s agent."""
    return f"agent-{subunit_id}"


def roles(subunits: int) -> list[str]:
    """Every role of a robot of ``subunits`` subunits."""
    return [WORLD, COORDINATOR, MONITOR, ENV, TRACKER, ROUTER] + [
        agent_role(i) for i in range(subunits)
    ]


@dataclass(frozen=True)
class TlsFiles:
    """A role's TLS files: the authority to check others by, its certificate and key."""

    root_ca_certificate: str
    certificate: str
    private_key: str

    def unreadable(self) -> list[str]:
        """The files that are missing or that this process cannot read."""
        return [
            path
            for path in (self.root_ca_certificate, self.certificate, self.private_key)
            if not os.access(path, os.R_OK) or not Path(path).is_file()
        ]

    def zenoh(self, listens: bool) -> dict[str, Any]:
        """The zenoh ``transport/link/tls`` of a session that ``listens`` or not.

        ``enable_mtls`` on both sides: the listener then requires a certificate from
        whoever connects, and the connecting side presents its own only when it is
        set there too (zenoh 1.10 sends none without it, and the listener refuses).
        ``verify_name_on_connect``: the listener's certificate must name the host in
        the endpoint, so a certificate of this robot's copied elsewhere does not pass
        for its world.
        """
        settings: dict[str, Any] = {
            "root_ca_certificate": self.root_ca_certificate,
            "enable_mtls": True,
            "verify_name_on_connect": True,
            "connect_certificate": self.certificate,
            "connect_private_key": self.private_key,
        }
        if listens:
            settings["listen_certificate"] = self.certificate
            settings["listen_private_key"] = self.private_key
        return settings


@dataclass(frozen=True)
class Credentials:
    """One role's credentials, as its ``--credentials`` file holds them.

    The world's and the router's also name the password dictionary and carry the access
    rules they enforce when others connect to them. With ``tls``, the role's
    certificate and key, and the authority that signed every role's.
    """

    role: str
    user: str
    password: str
    dictionary_file: str | None = None
    access_control: dict[str, Any] | None = None
    tls: TlsFiles | None = None

    def __repr__(self) -> str:  # never a password in a log or a traceback
        return (
            f"Credentials(role={self.role!r}, user={self.user!r}, "
            f"tls={self.tls is not None})"
        )

    def usrpwd(self, listens: bool = True) -> dict[str, str]:
        """The zenoh ``transport/auth/usrpwd`` of this role.

        ``listens``: whether the session accepts links, and so checks passwords
        against the dictionary. One that only connects (a world connected to a
        router) proves its own password and checks no one's.
        """
        entry = {"user": self.user, "password": self.password}
        if listens and self.dictionary_file is not None:
            entry["dictionary_file"] = self.dictionary_file
        return entry


def _beside(folder: Path, name: str) -> str:
    """``name`` as written in a credentials file: relative to the file's folder."""
    return name if Path(name).is_absolute() else str(folder / name)


def load(path: str | os.PathLike[str]) -> Credentials:
    """A role's credentials file; ``ValueError`` (without its contents) if unusable.

    The files it names (the dictionary, the TLS files) are found beside it unless
    their paths are absolute, so a folder of credentials can be copied anywhere.
    """
    folder = Path(path).resolve().parent
    try:
        data = json.loads(Path(path).read_text())
        tls = data.get("tls")
        credentials = Credentials(
            role=str(data["role"]),
            user=str(data["user"]),
            password=str(data["password"]),
            dictionary_file=(
                None
                if data.get("dictionary_file") is None
                else _beside(folder, str(data["dictionary_file"]))
            ),
            access_control=data.get("access_control"),
            tls=(
                None
                if tls is None
                else TlsFiles(
                    _beside(folder, str(tls["root_ca_certificate"])),
                    _beside(folder, str(tls["certificate"])),
                    _beside(folder, str(tls["private_key"])),
                )
            ),
        )
    except OSError as error:
        raise ValueError(f"cannot read credentials {path}: {error.strerror}") from None
    except (ValueError, KeyError, TypeError):
        raise ValueError(
            f"credentials {path} are not a bcsr credentials file (bcsr keys)"
        ) from None
    return credentials


def _write_private(path: Path, text: str) -> None:
    """Write ``text`` to a file only its owner can read (0600), from the start."""
    flags = os.O_WRONLY | os.O_CREAT | os.O_TRUNC
    descriptor = os.open(path, flags, 0o600)
    with os.fdopen(descriptor, "w") as handle:
        handle.write(text)
    os.chmod(path, 0o600)  # an existing file keeps its mode through O_CREAT


@dataclass(frozen=True)
class TlsRequest:
    """What ``generate`` needs to make certificates.

    ``hosts``: the names and addresses (beyond ``LOOPBACK_NAMES``) under which others
    reach a listening session, the world's or a router's; an IP address becomes an IP
    SAN, anything else a DNS name. ``authority``: the lab's own certificate authority
    (its certificate and unencrypted key, PEM) to sign with; None to make one.
    """

    hosts: tuple[str, ...] = ()
    authority: tuple[Path, Path] | None = None


def generate(
    robot: str,
    subunits: int,
    folder: str | os.PathLike[str],
    tls: TlsRequest | None = None,
) -> dict[str, Path]:
    """Make every role's credentials in ``folder``; return each role's file.

    With ``tls``, also the certificates (``make_certificates``). ``ValueError`` for a
    bad host name or an unusable authority, before anything is written.
    """
    import secrets  # here, not at the top: it loads OpenSSL, 4 MB in every agent

    keys = Keys(robot)
    folder = Path(folder)
    hosts = check_hosts(tls.hosts) if tls is not None else ()
    authority = (
        read_authority(*tls.authority)
        if tls is not None and tls.authority is not None
        else None
    )
    folder.mkdir(parents=True, exist_ok=True)
    os.chmod(folder, 0o700)
    passwords = {role: secrets.token_urlsafe(24) for role in roles(subunits)}
    _write_private(
        folder / DICTIONARY_FILE,
        "".join(f"{role}:{password}\n" for role, password in passwords.items()),
    )
    certificates = (
        make_certificates(folder, list(passwords), hosts, authority)
        if tls is not None
        else {}
    )
    rules = access_control(keys, subunits, with_certificates=tls is not None)
    files = {}
    for role, password in passwords.items():
        entry: dict[str, Any] = {"role": role, "user": role, "password": password}
        if role in LISTENING_ROLES:
            entry["dictionary_file"] = DICTIONARY_FILE
            entry["access_control"] = rules
        if role in certificates:
            entry["tls"] = certificates[role]
        path = folder / f"{role}.json"
        _write_private(path, json.dumps(entry, indent=2) + "\n")
        files[role] = path
    _write_private(
        folder / ZENOHD_CONFIG_FILE,
        zenohd_config(robot, passwords[ROUTER], rules, certificates.get(ROUTER)),
    )
    return files


def check_hosts(hosts: tuple[str, ...]) -> tuple[str, ...]:
    """``hosts`` as certificate names, each an IP address or a DNS name.

    ``ValueError`` naming the first that is neither (a wildcard, a URL, a port).
    """
    import ipaddress
    import re

    label = re.compile(r"^[A-Za-z0-9]([A-Za-z0-9-]{0,61}[A-Za-z0-9])?$")
    for host in hosts:
        try:
            ipaddress.ip_address(host)
            continue
        except ValueError:
            pass
        labels = host.removesuffix(".").split(".")
        if len(host) > 253 or not all(label.match(part) for part in labels):
            raise ValueError(
                f"--host {host!r} is neither an IP address nor a host name "
                "(letters, digits, '-' and '.'; no port, no wildcard)"
            )
    return tuple(dict.fromkeys(hosts))  # once each, in the order given


def _load_cryptography():
    """The ``cryptography`` modules, or a ``ValueError`` that says how to get them."""
    try:
        from cryptography import x509
        from cryptography.hazmat.primitives import hashes, serialization
        from cryptography.hazmat.primitives.asymmetric import ec
    except ImportError:
        raise ValueError(
            "making certificates needs the cryptography package: "
            "pip install 'bcsr[tls]'"
        ) from None
    return x509, hashes, serialization, ec


def read_authority(certificate_file: Path, key_file: Path) -> tuple[Any, Any]:
    """The lab's certificate authority: its certificate and private key (PEM).

    ``ValueError`` naming the file if either is unreadable, is not PEM, the key is
    encrypted, the certificate is not an authority's, or the two do not match. The key's
    contents are never in the message.
    """
    x509, _, serialization, _ = _load_cryptography()
    texts = {}
    for what, path in (("--ca-cert", certificate_file), ("--ca-key", key_file)):
        try:
            texts[what] = Path(path).read_bytes()
        except OSError as error:
            raise ValueError(
                f"{what} {path}: cannot read it: {error.strerror}"
            ) from None
    try:
        certificate = x509.load_pem_x509_certificate(texts["--ca-cert"])
    except ValueError:
        raise ValueError(
            f"--ca-cert {certificate_file}: not a PEM certificate"
        ) from None
    try:
        key = serialization.load_pem_private_key(texts["--ca-key"], password=None)
    except TypeError:
        raise ValueError(
            f"--ca-key {key_file}: the key is encrypted; give an unencrypted copy "
            "(openssl pkey -in KEY -out PLAIN.key), made on this trusted machine"
        ) from None
    except Exception:
        # cryptography raises ValueError, or UnsupportedAlgorithm, for what it
        # cannot read; no message of ours may carry the key's bytes.
        raise ValueError(f"--ca-key {key_file}: not a PEM private key") from None
    try:
        is_authority = certificate.extensions.get_extension_for_class(
            x509.BasicConstraints
        ).value.ca
    except x509.ExtensionNotFound:
        is_authority = False
    if not is_authority:  # zenoh's TLS would refuse every role's certificate
        raise ValueError(
            f"--ca-cert {certificate_file}: not a certificate authority's "
            "(its basic constraints do not say CA)"
        )
    public = serialization.PublicFormat.SubjectPublicKeyInfo
    encoding = serialization.Encoding.PEM
    if key.public_key().public_bytes(
        encoding, public
    ) != certificate.public_key().public_bytes(encoding, public):
        raise ValueError(
            f"--ca-key {key_file} is not the key of --ca-cert {certificate_file}"
        )
    return certificate, key


def make_certificates(
    folder: Path,
    role_names: list[str],
    hosts: tuple[str, ...] = (),
    authority: tuple[Any, Any] | None = None,
) -> dict[str, dict[str, str]]:
    """Write the certificates in ``folder``; return each role's ``tls`` entry.

    ``ca.pem`` (and ``ca.key``, if the authority is made here), and per role
    ``<role>.pem`` and ``<role>.key``. Each certificate's common name is its role's
    (the access rules match on it) and its SANs are ``LOOPBACK_NAMES`` and ``hosts``.
    Keys are P-256 (ECDSA), which zenoh's TLS (rustls) takes; every file is 0600.
    """
    import datetime
    import ipaddress

    x509, hashes, serialization, ec = _load_cryptography()
    from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

    now = datetime.datetime.now(datetime.UTC)
    # A few minutes back: a machine whose clock is slightly behind still accepts it.
    not_before = now - datetime.timedelta(minutes=5)

    def pem_key(key: Any) -> str:
        return key.private_bytes(
            serialization.Encoding.PEM,
            serialization.PrivateFormat.PKCS8,
            serialization.NoEncryption(),
        ).decode()

    def pem_certificate(certificate: Any) -> bytes:
        return certificate.public_bytes(serialization.Encoding.PEM)

    def usage(**allowed: bool) -> Any:
        flags = dict.fromkeys(
            (
                "digital_signature",
                "content_commitment",
                "key_encipherment",
                "data_encipherment",
                "key_agreement",
                "key_cert_sign",
                "crl_sign",
                "encipher_only",
                "decipher_only",
            ),
            False,
        )
        return x509.KeyUsage(**(flags | allowed))

    if authority is None:
        ca_key = ec.generate_private_key(ec.SECP256R1())
        ca_name = x509.Name(
            [x509.NameAttribute(NameOID.COMMON_NAME, "bcsr certificate authority")]
        )
        ca_certificate = (
            x509.CertificateBuilder()
            .subject_name(ca_name)
            .issuer_name(ca_name)
            .public_key(ca_key.public_key())
            .serial_number(x509.random_serial_number())
            .not_valid_before(not_before)
            .not_valid_after(now + datetime.timedelta(days=AUTHORITY_DAYS))
            .add_extension(x509.BasicConstraints(ca=True, path_length=0), True)
            .add_extension(
                usage(digital_signature=True, key_cert_sign=True, crl_sign=True), True
            )
            .add_extension(
                x509.SubjectKeyIdentifier.from_public_key(ca_key.public_key()), False
            )
            .sign(ca_key, hashes.SHA256())
        )
        _write_private(folder / CA_KEY_FILE, pem_key(ca_key))
    else:
        ca_certificate, ca_key = authority
        # A key left by an earlier run (--force) would not match the lab's ca.pem.
        (folder / CA_KEY_FILE).unlink(missing_ok=True)
    (folder / CA_CERTIFICATE_FILE).write_bytes(pem_certificate(ca_certificate))
    os.chmod(folder / CA_CERTIFICATE_FILE, 0o600)
    names: list[Any] = []
    for host in (*LOOPBACK_NAMES, *hosts):
        try:
            names.append(x509.IPAddress(ipaddress.ip_address(host)))
        except ValueError:
            names.append(x509.DNSName(host))
    entries = {}
    for role in role_names:
        key = ec.generate_private_key(ec.SECP256R1())
        certificate = (
            x509.CertificateBuilder()
            .subject_name(x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, role)]))
            .issuer_name(ca_certificate.subject)
            .public_key(key.public_key())
            .serial_number(x509.random_serial_number())
            .not_valid_before(not_before)
            .not_valid_after(now + datetime.timedelta(days=CERTIFICATE_DAYS))
            .add_extension(x509.BasicConstraints(ca=False, path_length=None), True)
            .add_extension(usage(digital_signature=True), True)
            # Both: every role connects (client), and the world or router listens.
            .add_extension(
                x509.ExtendedKeyUsage(
                    [ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH]
                ),
                False,
            )
            .add_extension(x509.SubjectAlternativeName(names), False)
            .add_extension(
                x509.SubjectKeyIdentifier.from_public_key(key.public_key()), False
            )
            .add_extension(
                x509.AuthorityKeyIdentifier.from_issuer_public_key(ca_key.public_key()),
                False,
            )
            .sign(ca_key, hashes.SHA256())
        )
        _write_private(folder / f"{role}.key", pem_key(key))
        (folder / f"{role}.pem").write_bytes(pem_certificate(certificate))
        os.chmod(folder / f"{role}.pem", 0o600)
        entries[role] = {
            "root_ca_certificate": CA_CERTIFICATE_FILE,
            "certificate": f"{role}.pem",
            "private_key": f"{role}.key",
        }
    return entries


def zenohd_config(
    robot: str,
    router_password: str,
    rules: dict[str, Any],
    tls: dict[str, str] | None,
) -> str:
    """The text of ``zenohd.json5``: the router role's configuration for ``zenohd``.

    Its paths are relative, as zenoh reads them: from the folder zenohd is started in.
    """
    config: dict[str, Any] = {
        "mode": "router",
        "listen": {"endpoints": [f"{'tls' if tls else 'tcp'}/0.0.0.0:7447"]},
        "scouting": {"multicast": {"enabled": False}},
        "transport": {
            "auth": {
                "usrpwd": {
                    "user": ROUTER,
                    "password": router_password,
                    "dictionary_file": DICTIONARY_FILE,
                }
            }
        },
        "access_control": rules,
    }
    if tls:
        config["transport"]["link"] = {
            "tls": TlsFiles(
                tls["root_ca_certificate"], tls["certificate"], tls["private_key"]
            ).zenoh(listens=True)
        }
    text = json.dumps(config, indent=2)
    placeholder = (
        "  // A placeholder: every interface, port 7447. Put this machine's own\n"
        "  // address here (its certificate names it: bcsr keys --host) to listen on\n"
        "  // one network only.\n"
    )
    text = text.replace('  "listen": {', placeholder + '  "listen": {', 1)
    warning = (
        ""
        if tls
        else "// Without bcsr keys --tls: plain TCP, every password crosses the\n"
        "// network unencrypted. Use it only on a network you trust.\n"
    )
    return (
        f"// zenohd's configuration for robot {robot!r}, written by bcsr keys: the\n"
        "// router role's password, dictionary, access rules"
        f"{' and TLS (mTLS)' if tls else ''}.\n"
        "// Start it in this folder, whose files it names by relative paths:\n"
        "//   zenohd -c zenohd.json5\n"
        "// It holds the router's password: keep it readable by its owner alone.\n"
        + warning
        + text
        + "\n"
    )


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


def _asks(
    rule_id: str, key_exprs: list[str], answerers: list[str]
) -> list[dict[str, Any]]:
    """Querying ``key_exprs``, and receiving the replies.

    Also learning of the queryables, which are declared on the wider ``answerers``.
    """
    return [
        _rule(
            f"{rule_id}: find answerers", ["declare_queryable"], answerers, ["egress"]
        ),
        _rule(f"{rule_id}: ask", ["query"], key_exprs, ["ingress"]),
        _rule(f"{rule_id}: answers", ["reply"], key_exprs, ["egress"]),
    ]


def _answers(rule_id: str, key_exprs: list[str]) -> list[dict[str, Any]]:
    """Answering queries on ``key_exprs`` (for a world connected to a router)."""
    return [
        _rule(f"{rule_id}: answer", ["declare_queryable"], key_exprs, ["ingress"]),
        _rule(f"{rule_id}: be asked", ["query"], key_exprs, ["egress"]),
        _rule(f"{rule_id}: reply", ["reply"], key_exprs, ["ingress"]),
    ]


def _announces(rule_id: str, key_exprs: list[str]) -> list[dict[str, Any]]:
    return [_rule(f"{rule_id}: token", ["liveliness_token"], key_exprs, ["ingress"])]


def access_control(
    keys: Keys, subunits: int, with_certificates: bool = False
) -> dict[str, Any]:
    """The zenoh ``access_control`` of a robot: default deny, each role its rights.

    ``with_certificates``: a role is known by its user name and, on a TLS link, also
    by its certificate's common name (zenoh matches a subject only when both match):
    a stolen password is then no use without the role's key, nor the key without it.
    A plain TCP link has no certificate and so gets no rights at all.
    """
    p = keys.prefix
    world_reads = [
        keys.all_commands,
        f"{p}/coordinator/**",
        keys.reset,
        keys.tracker_poses,
        keys.resume,
    ]
    grants: dict[str, list[dict[str, Any]]] = {
        WORLD: _writes(WORLD, [f"{p}/world/**"])
        + _announces(WORLD, [keys.alive_world])
        + _reads(WORLD, world_reads)
        + _watches(WORLD, [f"{p}/alive/**"])
        + _answers(WORLD, [keys.all_claims]),
        COORDINATOR: _writes(COORDINATOR, [f"{p}/coordinator/**"])
        + _announces(COORDINATOR, [keys.alive_coordinator])
        + _reads(COORDINATOR, [keys.state])
        + _watches(COORDINATOR, [keys.alive_world]),
        # Observers, and bcsr launch, which also tells a lockstep world it holds for
        # faults that they have landed (a resume is all it can say).
        MONITOR: _reads(MONITOR, [f"{p}/**"])
        + _watches(MONITOR, [f"{p}/alive/**"])
        + _writes(MONITOR, [keys.resume]),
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
            + _asks(role, [keys.claim(i)], answerers=[keys.all_claims])
        )
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": [rule for rules in grants.values() for rule in rules],
        "subjects": [
            {"id": role, "usernames": [role]}
            | ({"cert_common_names": [role]} if with_certificates else {})
            for role in grants
        ],
        "policies": [
            {
                "id": f"{role} policy",
                "rules": [rule["id"] for rule in rules],
                "subjects": [role],
            }
            for role, rules in grants.items()
        ],
    }
