"""The shipped policies: in the wheel, loaded offline, driving as benchmark agents."""

import os
import socket
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from trax_gym.benchmark.episodes import run_episode
from trax_gym.rl.agent import MODEL_FILE, POLICY_FILE, SHIPPED, read_policy_card, shipped_policy
from trax_gym.rl.numpy_policy import NUMPY_FILE

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def no_network(monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("a policy tried to reach the network")

    monkeypatch.setattr(socket.socket, "connect", refuse)
    monkeypatch.setattr(socket, "create_connection", refuse)


@pytest.mark.parametrize("name", SHIPPED)
def test_a_shipped_policy_loads_offline_and_drives_the_straight_corridor(name, no_network):
    card = read_policy_card(shipped_policy(name))
    algo = name.removesuffix("-loc")  # dagger-loc: DAgger on the map-localised pose
    assert card["algo"] == algo and card["observation"] == ("v2" if algo == "dagger" else "v1")
    assert card.get("localized", False) == name.endswith("-loc")
    assert card["command"].startswith("trax-gym train") and card["wall_seconds"] > 0
    record = run_episode("StraightCorridor", name, 0)
    assert record.outcome == "success", record.outcome


OFFLINE_EPISODE = """
import socket
def refuse(*a, **k):
    raise SystemExit("network access attempted")
socket.socket.connect = refuse
socket.create_connection = refuse
import trax_gym, trax_gym.resources as r
assert "_data" in str(r.data_dir("baselines")), r.data_dir("baselines")  # the wheel's copy
from trax_gym.benchmark.episodes import run_episode
print(run_episode("StraightCorridor", "{name}", 1).outcome)
"""


@pytest.mark.slow
def test_the_wheel_carries_the_policies_and_they_run_from_it_offline(tmp_path):
    """Build the wheel, unpack it away from the checkout, evaluate a policy with no network."""
    pip = [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q"]
    subprocess.run(
        [*pip, "-w", str(tmp_path), str(ROOT)],
        check=True,
        timeout=300,
    )
    (wheel,) = tmp_path.glob("trax_gym-*.whl")
    with zipfile.ZipFile(wheel) as zf:
        names = set(zf.namelist())
        for name in SHIPPED:
            for file in (MODEL_FILE, POLICY_FILE, NUMPY_FILE):
                assert f"trax_gym/_data/baselines/policies/{name}/{file}" in names
        zf.extractall(tmp_path / "site")
    env = {**os.environ, "PYTHONPATH": str(tmp_path / "site")}
    for name in SHIPPED:
        done = subprocess.run(
            [sys.executable, "-c", OFFLINE_EPISODE.replace("{name}", name)],
            cwd=tmp_path,
            env=env,
            capture_output=True,
            text=True,
            timeout=600,
        )
        assert done.returncode == 0, done.stderr[-3000:]
        assert done.stdout.strip().splitlines()[-1] == "success"
