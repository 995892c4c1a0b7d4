"""The env's versions: v1 is the env, v0 is retired and says why wherever it is used."""

import subprocess
import sys

import pettingzoo
import pytest
from pettingzoo.utils.deprecated_module import DeprecatedEnv

from bcsr.world import bcsr_v0, bcsr_v1
from bcsr.world.env import REGISTERED_ID, RETIRED_ID

RETIRED = r"bcsr_v0 is retired: use bcsr_v1.*calibrated model.*not comparable"

registry = pytest.mark.skipif(
    not hasattr(pettingzoo, "register"), reason="this PettingZoo has no registry"
)


def test_v1_is_the_env():
    env = bcsr_v1.parallel_env(max_cycles=3)
    assert env.metadata["name"] == bcsr_v1.__name__.rsplit(".", 1)[-1] == "bcsr_v1"
    env.reset(seed=0)
    assert len(env.agents) == 12
    env.close()


@registry
@pytest.mark.parametrize("env_id", [REGISTERED_ID, "bcsr/bcsr"])
def test_v1_is_registered_and_the_latest(env_id):
    assert REGISTERED_ID == "bcsr/bcsr-v1"
    env = pettingzoo.make("parallel", env_id, max_cycles=3)
    assert env.metadata["name"] == "bcsr_v1"
    assert env.max_cycles == 3
    env.close()
    aec = pettingzoo.make("aec", env_id, max_cycles=3)
    assert aec.metadata["name"] == "bcsr_v1"
    aec.close()


def test_v0_still_imports_and_exported_what_v1_exports():
    assert set(bcsr_v1.__all__) == bcsr_v0.RETIRED_NAMES


@pytest.mark.parametrize("name", bcsr_v1.__all__)
def test_every_name_of_v0_says_why_it_is_retired(name):
    with pytest.raises(DeprecatedEnv, match=RETIRED):
        getattr(bcsr_v0, name)


def test_importing_from_v0_says_why_it_is_retired():
    # The from-import's own "cannot import name" must not replace the reason.
    with pytest.raises(DeprecatedEnv, match=RETIRED):
        from bcsr.world.bcsr_v0 import parallel_env  # noqa: F401


def test_a_script_written_for_v0_fails_with_the_reason():
    result = subprocess.run(
        [
            sys.executable,
            "-c",
            "import bcsr.world.bcsr_v0 as m\nm.parallel_env(max_cycles=3)",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 1
    last_line = result.stderr.strip().splitlines()[-1]
    assert last_line.startswith("pettingzoo.utils.deprecated_module.DeprecatedEnv: ")
    assert "use bcsr_v1" in last_line and "calibrated model" in last_line


def test_other_names_of_v0_are_plain_missing_attributes():
    assert not hasattr(bcsr_v0, "manual_control")
    assert getattr(bcsr_v0, "no_such_name", None) is None


@registry
@pytest.mark.parametrize("env_type", ["parallel", "aec"])
def test_v0_registry_id_says_why_it_is_retired(env_type):
    assert RETIRED_ID == "bcsr/bcsr-v0"
    with pytest.raises(DeprecatedEnv, match=RETIRED):
        pettingzoo.make(env_type, RETIRED_ID)
    with pytest.raises(DeprecatedEnv, match=RETIRED):
        pettingzoo.make(env_type, "bcsr/bcsr_v0", max_cycles=3)
