"""Every optimised path of the simulator and the env against the plain one.

The reference records (tests/data/equality, see tests/equality_harness.py) were made by the
plain simulator before issue 14's speed-ups: seeded episodes of every agent on the default suite.
"""

from __future__ import annotations

import os
import platform
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from equality_harness import STEPS, differences, load, record_episode


@pytest.fixture(scope="module")
def reference():
    return load()


def test_reference_covers_every_agent_on_the_default_suite(reference):
    from equality_harness import agents

    from trax_gym.benchmark.runner import suite

    assert set(reference) == {f"{s}|{a}" for s in suite("default") for a in agents()}
    # It holds contacts and every kind of ending, so those paths are compared too.
    outcomes = {r["outcome"] for r in reference.values()}
    assert {"capped", "collision", "stopped"} <= outcomes
    assert sum(len(r["contacts"]) for r in reference.values()) > 0


@pytest.mark.slow
def test_seeded_episodes_equal_the_plain_reference(reference):
    bad = {}
    for key, ref in reference.items():
        scenario, agent = key.split("|")
        d = differences(record_episode(scenario, agent, 0, STEPS), ref)
        if d:
            bad[key] = d
    assert not bad, bad


_RECORD = """
import sys, numpy as np
from equality_harness import STEPS, record_episode
r = record_episode(sys.argv[1], sys.argv[2], 0, STEPS)
np.savez(sys.argv[3], rows=r["rows"], outcome=r["outcome"])
"""


@pytest.mark.skipif(
    platform.machine().lower() not in ("x86_64", "amd64"), reason="OpenBLAS x86-64 core names"
)
@pytest.mark.parametrize(
    "scenario, agent",
    [("Ladder15", "mppi"), ("ChairsInCorridor", "mppi"), ("ChairsInCorridor", "ppo")],
)
def test_a_seeded_episode_is_the_same_whichever_blas_kernel_the_cpu_picks(
    tmp_path, scenario, agent
):
    """OpenBLAS picks its kernels by the CPU (AVX-512, AVX2, SSE), and their sums differ in the
    last bits: an agent whose arithmetic went through them drove another episode on another
    machine (MPPI's weighted mean through ``tensordot``: these two MPPI episodes drifted apart
    by 27 and 10 cm within 12 s on the oldest kernels). Forcing the oldest x86-64 kernels
    (Prescott) must give this CPU's episode bit for bit."""
    import trax_gym

    tests, root = Path(__file__).parent, Path(trax_gym.__file__).parent.parent
    rows = {}
    for core in ("", "Prescott"):
        env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_CORETYPE"}
        if core:
            env["OPENBLAS_CORETYPE"] = core
        path = [str(tests), str(root), env.get("PYTHONPATH")]  # this checkout's trax_gym
        env["PYTHONPATH"] = os.pathsep.join(filter(None, path))
        out = tmp_path / f"{core or 'native'}.npz"
        cmd = [sys.executable, "-c", _RECORD, scenario, agent, str(out)]
        subprocess.run(cmd, env=env, check=True, cwd=tmp_path, timeout=300)
        with np.load(out) as f:
            rows[core] = (f["rows"], str(f["outcome"]))
    (native, outcome), (oldest, outcome_oldest) = rows[""], rows["Prescott"]
    assert outcome == outcome_oldest
    np.testing.assert_array_equal(native, oldest)
