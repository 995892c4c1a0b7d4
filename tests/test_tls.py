"""TLS with mutual authentication on the bus: certificates, real processes, real zenoh.

``bcsr keys --tls`` makes a certificate authority and one certificate per role (its
common name the role's); every process then takes ``tls/`` endpoints. Multicast
scouting is off and every endpoint is on loopback (or, in the multi-host test, inside
private network namespaces). Readiness is awaited on liveliness tokens or messages.
"""

import ipaddress
import json
import os
import shutil
import stat
import subprocess
import sys
import threading
import time
import uuid
from pathlib import Path

import pytest
import zenoh
from cryptography import x509
from cryptography.x509.oid import NameOID

from bcsr.agents import access, protocol
from bcsr.agents.bus import BusOptions, make_config, open_session
from bcsr.launch.launcher import free_loopback_endpoint
from bcsr.launch.processes import ProcessGroup, agent_command, python_module
from tests.runtime_helpers import PATIENCE_S, Collector

ROLES_OF_THREE = {"world", "coordinator", "monitor", "env", "tracker", "router"} | {
    f"agent-{i}" for i in range(3)
}


SUBUNITS = 6
"""The smallest robot, with a target it reaches in under 2 s of its time (18 lockstep
ticks): each run here is a check of the links, not of the controller."""
WORLD_SCENARIO = ("--subunits", str(SUBUNITS), "--max-time", "30")
TASK_SCENARIO = (*WORLD_SCENARIO, "--target", "0.35,0")


def bcsr(*arguments: str, cwd=None) -> subprocess.CompletedProcess:
    """``bcsr ARGUMENTS`` as a user runs it."""
    return subprocess.run(
        [sys.executable, "-m", "bcsr.launch", *arguments],
        capture_output=True,
        text=True,
        timeout=60,
        cwd=cwd,
    )


def certificate(path) -> x509.Certificate:
    return x509.load_pem_x509_certificate(path.read_bytes())


def test_keys_tls_makes_an_authority_and_a_certificate_per_role(tmp_path):
    folder = tmp_path / "keys"
    made = bcsr(
        "keys",
        "--tls",
        "--subunits",
        "3",
        "--out",
        str(folder),
        "--host",
        "10.20.30.40",
        "--host",
        "world.lab.example",
    )
    assert made.returncode == 0, made.stderr
    authority = certificate(folder / "ca.pem")
    for name in ["ca.pem", "ca.key", "passwords.txt", "zenohd.json5"]:
        assert stat.S_IMODE(os.stat(folder / name).st_mode) == 0o600, name
    for role in ROLES_OF_THREE:
        for suffix in (".json", ".pem", ".key"):
            mode = stat.S_IMODE(os.stat(folder / f"{role}{suffix}").st_mode)
            assert mode == 0o600, (role, suffix)
        issued = certificate(folder / f"{role}.pem")
        issued.verify_directly_issued_by(authority)  # raises if not signed by it
        common_names = issued.subject.get_attributes_for_oid(NameOID.COMMON_NAME)
        assert [name.value for name in common_names] == [role]
        names = issued.extensions.get_extension_for_class(
            x509.SubjectAlternativeName
        ).value
        assert set(names.get_values_for_type(x509.DNSName)) == {
            "localhost",
            "world.lab.example",
        }
        assert set(names.get_values_for_type(x509.IPAddress)) == {
            ipaddress.ip_address(address)
            for address in ("127.0.0.1", "::1", "10.20.30.40")
        }
        credentials = access.load(folder / f"{role}.json")
        assert credentials.tls is not None
        assert credentials.tls.certificate == str(folder / f"{role}.pem")
        assert credentials.tls.private_key == str(folder / f"{role}.key")
        assert credentials.tls.root_ca_certificate == str(folder / "ca.pem")
        assert credentials.password not in repr(credentials)
    # The world's and the router's carry the dictionary and the rules; the rules
    # know each role by its password's user and its certificate's common name.
    for role in ("world", "router"):
        listening = access.load(folder / f"{role}.json")
        assert listening.dictionary_file == str(folder / "passwords.txt")
        assert listening.access_control is not None
        subjects = listening.access_control["subjects"]
        assert {"id": "agent-2", "usernames": ["agent-2"]} | {
            "cert_common_names": ["agent-2"]
        } in subjects
    assert access.load(folder / "agent-1.json").access_control is None


def test_keys_tls_signs_with_the_labs_own_authority(tmp_path):
    lab = tmp_path / "lab"
    assert bcsr("keys", "--tls", "--subunits", "1", "--out", str(lab)).returncode == 0
    signed = bcsr(
        "keys",
        "--tls",
        "--subunits",
        "2",
        "--out",
        str(tmp_path / "keys"),
        "--ca-cert",
        str(lab / "ca.pem"),
        "--ca-key",
        str(lab / "ca.key"),
    )
    assert signed.returncode == 0, signed.stderr
    assert (tmp_path / "keys" / "ca.pem").read_bytes() == (lab / "ca.pem").read_bytes()
    assert not (tmp_path / "keys" / "ca.key").exists()  # the lab keeps its key
    certificate(tmp_path / "keys" / "agent-1.pem").verify_directly_issued_by(
        certificate(lab / "ca.pem")
    )


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--tls", "--ca-cert", "ca.pem"], "--ca-cert and --ca-key go together"),
        (["--tls", "--ca-key", "ca.key"], "--ca-cert and --ca-key go together"),
        (["--tls", "--ca-cert", "nowhere.pem", "--ca-key", "nowhere.key"], "cannot"),
        (["--tls", "--host", "*.lab"], "neither an IP address nor a host name"),
        (["--tls", "--host", "10.0.0.1:7447"], "neither an IP address nor a host"),
        (["--host", "10.0.0.1"], "add --tls"),
    ],
)
def test_keys_tls_bad_input_exits_2_with_a_message(tmp_path, flags, message):
    result = bcsr("keys", "--out", str(tmp_path / "keys"), *flags, cwd=tmp_path)
    assert result.returncode == 2
    assert message in result.stderr
    assert "Traceback" not in result.stderr
    assert not (tmp_path / "keys").exists()  # nothing written


def test_an_unusable_authority_is_refused_by_name(tmp_path):
    made = tmp_path / "made"
    access.generate("robot", 1, made, access.TlsRequest())
    (tmp_path / "garbage.pem").write_text("not a certificate")
    cases = [
        ((tmp_path / "garbage.pem", made / "ca.key"), "not a PEM certificate"),
        ((made / "ca.pem", made / "world.key"), "is not the key of"),
        ((made / "world.pem", made / "world.key"), "not a certificate authority"),
    ]
    for (certificate_file, key_file), message in cases:
        with pytest.raises(ValueError, match=message) as raised:
            access.generate(
                "robot",
                1,
                tmp_path / "out",
                access.TlsRequest(authority=(certificate_file, key_file)),
            )
        assert (made / "world.key").read_text() not in str(raised.value)


def test_agents_never_load_cryptography():
    """An agent only hands zenoh the files: cryptography is for bcsr keys alone."""
    probe = subprocess.run(
        [
            sys.executable,
            "-c",
            "import sys, bcsr.agents.access, bcsr.agents.bus\n"
            "import bcsr.agents.agent_process\n"
            "assert 'cryptography' not in sys.modules",
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert probe.returncode == 0, probe.stderr


def free_tls_endpoint(host: str = "127.0.0.1") -> str:
    """``tls/HOST:PORT`` with a port nothing on loopback listens on now."""
    port = free_loopback_endpoint().rsplit(":", 1)[1]
    return f"tls/{host}:{port}"


class Robot:
    """One robot's credentials (``bcsr keys --tls``) and the processes run with them.

    ``prefix``: what each process's argv starts with (``ip netns exec NS``, to run
    it in a network namespace of its own).
    """

    def __init__(self, folder: Path, *hosts: str) -> None:
        self.name = "tls" + uuid.uuid4().hex[:10]
        self.keys = protocol.Keys(self.name)
        self.folder = folder / "keys"
        host_flags = [flag for host in hosts for flag in ("--host", host)]
        made = bcsr(
            "keys",
            "--tls",
            "--robot",
            self.name,
            "--subunits",
            str(SUBUNITS),
            "--out",
            str(self.folder),
            *host_flags,
        )
        assert made.returncode == 0, made.stderr
        self.processes = ProcessGroup(folder / "logs")

    def credentials(self, role: str) -> str:
        return str(self.folder / f"{role}.json")

    def start_world(self, *bus: str, prefix: tuple[str, ...] = ()) -> None:
        self.processes.start(
            "world",
            [
                *prefix,
                *python_module(
                    "bcsr.world.runtime.world_process",
                    *WORLD_SCENARIO,
                    "--clock",
                    "lockstep",
                    "--join-timeout",
                    str(PATIENCE_S),
                    "--robot",
                    self.name,
                    "--credentials",
                    self.credentials(access.WORLD),
                    *bus,
                ),
            ],
        )

    def start_coordinator(self, endpoint: str, prefix: tuple[str, ...] = ()) -> None:
        self.processes.start(
            "coordinator",
            [
                *prefix,
                *python_module(
                    "bcsr.world.coordinator.process",
                    *TASK_SCENARIO,
                    "--robot",
                    self.name,
                    "--connect",
                    endpoint,
                    "--credentials",
                    self.credentials(access.COORDINATOR),
                ),
            ],
        )

    def start_agents(self, endpoint: str, prefix: tuple[str, ...] = ()) -> None:
        for subunit in range(SUBUNITS):
            role = access.agent_role(subunit)
            self.processes.start(
                role,
                [
                    *prefix,
                    *agent_command(
                        subunit,
                        self.name,
                        endpoint,
                        "--credentials",
                        self.credentials(role),
                    ),
                ],
            )

    def monitor(self, endpoint: str, listener: str = "world") -> zenoh.Session:
        """The test's own session, as the monitor role, once ``listener`` (the
        process listening on ``endpoint``: the world, or the router) is up."""
        process = self.processes.children[listener]

        def still_starting(attempt: int, error: str) -> None:
            assert process.running(), self.log(listener)

        return open_session(
            BusOptions(
                connect=(endpoint,),
                robot=self.name,
                credentials_file=self.credentials(access.MONITOR),
            ),
            give_up_after_s=PATIENCE_S,
            on_retry=still_starting,
        )

    def outcome(self, outcomes: Collector) -> dict:
        """The run's summary, once the coordinator reports it and the world ends."""
        summary = outcomes.wait_for(lambda message: True, "the run's outcome").summary
        world = self.processes.children["world"].popen
        assert world is not None
        assert world.wait(timeout=PATIENCE_S) == 0, self.log("world")
        return summary

    def log(self, name: str) -> str:
        path = self.processes.children[name].log_path
        return path.read_text()[-3000:] if path is not None else ""


def zenoh_client(endpoint: str, robot: Robot, role: str, certificate: bool):
    """A hand-made client with ``role``'s user and password, and its certificate
    only if ``certificate``: what an intruder holding a stolen password can build."""
    credentials = access.load(robot.credentials(role))
    assert credentials.tls is not None
    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
    conf.insert_json5("transport/auth/usrpwd", json.dumps(credentials.usrpwd(False)))
    tls = {"root_ca_certificate": credentials.tls.root_ca_certificate}
    if certificate:
        tls = credentials.tls.zenoh(listens=False)
    conf.insert_json5("transport/link/tls", json.dumps(tls))
    return zenoh.open(conf)


@pytest.fixture
def robot(tmp_path):
    made = Robot(tmp_path)
    yield made
    made.processes.stop_all()


def test_only_a_listening_session_takes_the_dictionary_and_the_rules(robot):
    world = robot.credentials(access.WORLD)
    listening = make_config(
        BusOptions(listen=(free_tls_endpoint(),), credentials_file=world), serves=True
    )
    assert json.loads(listening.get_json("access_control/enabled")) is True
    assert json.loads(listening.get_json("transport/auth/usrpwd/dictionary_file"))
    tls = json.loads(listening.get_json("transport/link/tls"))
    assert tls["enable_mtls"] is True and tls["listen_certificate"].endswith(
        "world.pem"
    )
    # Connected to a router, the world holds no rules, checks no passwords and
    # listens nowhere (not on zenoh's peer default, every interface).
    connected = make_config(
        BusOptions(connect=(free_tls_endpoint(),), credentials_file=world), serves=True
    )
    assert json.loads(connected.get_json("access_control/enabled")) is False
    assert (
        json.loads(connected.get_json("transport/auth/usrpwd/dictionary_file")) is None
    )
    assert json.loads(connected.get_json("listen/endpoints")) == []
    tls = json.loads(connected.get_json("transport/link/tls"))
    assert tls["listen_certificate"] is None
    assert tls["connect_certificate"].endswith("world.pem")
    # No endpoint given: loopback, over TLS.
    agent = make_config(
        BusOptions(credentials_file=robot.credentials("agent-0")), serves=False
    )
    assert json.loads(agent.get_json("connect/endpoints")) == ["tls/127.0.0.1:7447"]


def test_tls_credentials_refuse_missing_files_and_plain_endpoints(robot, tmp_path):
    copy = tmp_path / "copy"
    shutil.copytree(robot.folder, copy)
    (copy / "agent-0.key").unlink()
    password = access.load(copy / "agent-0.json").password
    for credentials, endpoint, message in [
        (copy / "agent-0.json", free_tls_endpoint(), "agent-0.key is missing"),
        (robot.credentials("agent-1"), "tcp/127.0.0.1:9", "must be tls/HOST:PORT"),
    ]:
        result = subprocess.run(
            agent_command(0, robot.name, endpoint, "--credentials", str(credentials)),
            capture_output=True,
            text=True,
            timeout=PATIENCE_S,
        )
        assert result.returncode == 2
        assert message in result.stderr
        assert "Traceback" not in result.stderr and password not in result.stderr


def test_a_lockstep_run_over_tls_reaches_the_target(robot):
    endpoint = free_tls_endpoint()
    robot.start_world("--listen", endpoint)
    with robot.monitor(endpoint) as session:
        outcomes = Collector(session, robot.keys.outcome, protocol.decode_outcome)
        # The right password without a certificate: mTLS refuses the link itself.
        with pytest.raises(zenoh.ZError):
            zenoh_client(endpoint, robot, "agent-3", certificate=False)
        # Plain TCP to the TLS port: no zenoh session at all.
        with pytest.raises(zenoh.ZError):
            zenoh_client(
                endpoint.replace("tls/", "tcp/"), robot, "agent-3", certificate=False
            )
        # The same password with its certificate gets in (so the two above were
        # refused for what they lacked).
        zenoh_client(endpoint, robot, "agent-3", certificate=True).close()
        robot.start_coordinator(endpoint)
        robot.start_agents(endpoint)
        summary = robot.outcome(outcomes)
    assert summary["reached"] is True, summary
    assert summary["failed"] == [], summary


def assert_agent_3_cannot_command_subunit_5(
    robot: Robot, endpoint: str, monitor: zenoh.Session
) -> None:
    """Agent 3's full credentials (password and certificate) at the router: its own
    commands pass, subunit 5's are dropped by the router's rules.

    Each round puts subunit 5's command before subunit 3's on the same link, so
    once one of 3's has reached the monitor, any of 5's let through would have too.
    Rounds repeat until one gets through: a session just opened learns of the
    monitor's subscriber a moment later, and sends nothing before.
    """
    received: list[protocol.CommandMessage] = []
    arrived = threading.Event()

    def on_command(sample: zenoh.Sample) -> None:
        message = protocol.decode_command(sample.payload.to_bytes(), SUBUNITS).message
        if message is not None:
            received.append(message)
            arrived.set()

    subscriber = monitor.declare_subscriber(robot.keys.all_commands, on_command)
    deadline = time.monotonic() + PATIENCE_S
    with zenoh_client(endpoint, robot, "agent-3", certificate=True) as intruder:
        sequence = 0
        while not arrived.is_set() and time.monotonic() < deadline:
            for subunit in (5, 3):
                command = protocol.CommandMessage(subunit, sequence, 0, 1, False)
                intruder.put(robot.keys.command(subunit), protocol.encode(command))
            sequence += 1
            arrived.wait(0.05)
    subscriber.undeclare()
    assert received, "agent 3's own commands never reached the monitor"
    assert {command.subunit_id for command in received} == {3}


def test_through_bcsr_router_over_tls(robot):
    endpoint = free_tls_endpoint()
    robot.processes.start(
        "router",
        python_module(
            "bcsr.launch",
            "router",
            "--credentials",
            robot.credentials(access.ROUTER),
            "--listen",
            endpoint,
        ),
    )
    with robot.monitor(endpoint, "router") as session:
        outcomes = Collector(session, robot.keys.outcome, protocol.decode_outcome)
        # Everyone connects to the router; the world listens nowhere.
        robot.start_world("--connect", endpoint)
        robot.start_coordinator(endpoint)
        robot.start_agents(endpoint)
        summary = robot.outcome(outcomes)
        assert summary["reached"] is True, summary
        assert summary["failed"] == [], summary
        assert_agent_3_cannot_command_subunit_5(robot, endpoint, session)
        with pytest.raises(zenoh.ZError):
            zenoh_client(endpoint, robot, "agent-3", certificate=False)
    assert "bcsr router: listening on " + endpoint in robot.log("router")
    router = robot.processes.children["router"].popen
    assert router is not None
    router.terminate()  # as Ctrl-C or a service manager ends it
    assert router.wait(timeout=PATIENCE_S) == 0


def test_zenohd_json5_configures_a_secure_router(robot, monkeypatch):
    """The file for zenohd (not installable here), loaded as zenohd loads it and
    opened as a router with zenoh's own library: passwords, mTLS and the rules."""
    text = (robot.folder / access.ZENOHD_CONFIG_FILE).read_text()
    assert '"tls/0.0.0.0:7447"' in text and "// A placeholder" in text
    monkeypatch.chdir(robot.folder)  # its paths are relative, as zenohd reads them
    conf = zenoh.Config.from_file(access.ZENOHD_CONFIG_FILE)
    assert json.loads(conf.get_json("mode")) == "router"
    assert json.loads(conf.get_json("scouting/multicast/enabled")) is False
    endpoint = free_tls_endpoint()
    conf.insert_json5("listen/endpoints", json.dumps([endpoint]))
    with zenoh.open(conf):
        monitor = open_session(
            BusOptions(
                connect=(endpoint,),
                robot=robot.name,
                credentials_file=robot.credentials(access.MONITOR),
            ),
            give_up_after_s=PATIENCE_S,
        )
        with monitor:
            assert_agent_3_cannot_command_subunit_5(robot, endpoint, monitor)
            with pytest.raises(zenoh.ZError):
                zenoh_client(endpoint, robot, "agent-3", certificate=False)


IP = shutil.which("ip") or "/usr/sbin/ip"


def ip(*arguments: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [IP, *arguments], capture_output=True, text=True, timeout=PATIENCE_S
    )


class Hosts:
    """Three machines for the world, the coordinator and the agents.

    As root: three network namespaces, the world's joined to each of the others (and
    to this test's own namespace, for its monitor) by a veth pair on a /30 of
    10.0.0.0/8, chosen from the pid so parallel runs do not clash. Elsewhere (not
    root, or ``ip netns add`` refused): the world alone on loopback address
    127.0.0.2, which the certificates must name just as they would a host's.
    """

    def __init__(self) -> None:
        pid = os.getpid()
        self.tag = f"{pid}-{uuid.uuid4().hex[:4]}"
        self.namespaces: list[str] = []
        self.isolated = False
        base = f"10.{100 + pid % 100}.{(pid // 100) % 256}"
        self.world_by = {
            "coordinator": f"{base}.1",
            "agents": f"{base}.5",
            "test": f"{base}.9",
        }
        self.prefix: dict[str, tuple[str, ...]] = {
            "world": (),
            "coordinator": (),
            "agents": (),
        }
        if os.geteuid() == 0 and self._isolate(base, pid):
            self.isolated = True
        else:
            self.world_by = dict.fromkeys(self.world_by, "127.0.0.2")

    def _isolate(self, base: str, pid: int) -> bool:
        names = {who: f"bcsr-{self.tag}-{who}" for who in self.prefix}
        for name in names.values():
            if ip("netns", "add", name).returncode != 0:
                return False
            self.namespaces.append(name)
            ip("-n", name, "link", "set", "lo", "up")
        world = names["world"]
        # veth names: at most 15 characters.
        links = [
            ("coordinator", f"v{pid}c", f"{base}.1", f"{base}.2"),
            ("agents", f"v{pid}a", f"{base}.5", f"{base}.6"),
            ("test", f"v{pid}t", f"{base}.9", f"{base}.10"),
        ]
        for who, link, world_address, other_address in links:
            steps = [
                ("link", "add", f"{link}w", "type", "veth", "peer", "name", link),
                ("link", "set", f"{link}w", "netns", world),
                ("-n", world, "addr", "add", f"{world_address}/30", "dev", f"{link}w"),
                ("-n", world, "link", "set", f"{link}w", "up"),
            ]
            where: tuple[str, ...] = ()
            if who != "test":  # the test's end stays here, in its own namespace
                steps.append(("link", "set", link, "netns", names[who]))
                where = ("-n", names[who])
            steps += [
                (*where, "addr", "add", f"{other_address}/30", "dev", link),
                (*where, "link", "set", link, "up"),
            ]
            for step in steps:
                done = ip(*step)
                assert done.returncode == 0, (step, done.stderr)
        self.prefix = {who: (IP, "netns", "exec", name) for who, name in names.items()}
        return True

    def remove(self) -> None:
        # Deleting the world's namespace deletes its veth pairs, the test's end too.
        for name in self.namespaces:
            ip("netns", "del", name)


@pytest.fixture
def hosts():
    made = Hosts()
    yield made
    made.remove()


def test_world_coordinator_and_agents_on_three_hosts_over_tls(tmp_path, hosts):
    robot = Robot(tmp_path, *sorted(set(hosts.world_by.values())))
    port = free_loopback_endpoint().rsplit(":", 1)[1]
    endpoints = {
        who: f"tls/{address}:{port}" for who, address in hosts.world_by.items()
    }
    try:
        listen = [
            flag
            for endpoint in sorted(set(endpoints.values()))
            for flag in ("--listen", endpoint)
        ]
        robot.start_world(*listen, prefix=hosts.prefix["world"])
        with robot.monitor(endpoints["test"]) as session:
            outcomes = Collector(session, robot.keys.outcome, protocol.decode_outcome)
            robot.start_coordinator(
                endpoints["coordinator"], prefix=hosts.prefix["coordinator"]
            )
            robot.start_agents(endpoints["agents"], prefix=hosts.prefix["agents"])
            summary = robot.outcome(outcomes)
    finally:
        robot.processes.stop_all()
    assert summary["reached"] is True, summary
    assert summary["failed"] == [], summary
