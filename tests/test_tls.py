"""TLS with mutual authentication on the bus: certificates, real processes, real zenoh.

``bcsr keys --tls`` makes a certificate authority and one certificate per role (its
common name the role's); every process then takes ``tls/`` endpoints. Multicast
scouting is off and every endpoint is on loopback (or, in the multi-host test, inside
private network namespaces). Readiness is awaited on liveliness tokens or messages.
"""

import ipaddress
import os
import stat
import subprocess
import sys

import pytest
from cryptography import x509
from cryptography.x509.oid import NameOID

from bcsr.agents import access

ROLES_OF_THREE = {"world", "coordinator", "monitor", "env", "tracker", "router"} | {
    f"agent-{i}" for i in range(3)
}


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
