"""Every way a user installs it: the built wheel in a fresh virtual environment, away from the
checkout, first with the core alone, then with the ``rl`` extra, then with ``render`` as well.
Each profile runs every command once for real (a tiny run, not ``--help``), and each command that
needs a missing extra says in one line which one to install (exit 2, no traceback).

One venv serves every profile: the core alone, then core + rl, core + render and core + formats
(each extra's own distributions uninstalled before the next is installed, so each is checked
without the others), then ``all`` (with ``cluster``: a benchmark on a local Ray). Slow: about
3 minutes, most of it pip copying torch from the local disk and numba compiling the kernels once.
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import venv
from pathlib import Path

import pytest
from conftest import default_sigint, stop_with_ctrl_c

import trax_gym

ROOT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.slow


class Install:
    """A virtual environment with the wheel installed, and a folder away from the checkout."""

    def __init__(self, base: Path):
        self.base = base
        self.venv = base / "venv"
        self.work = base / "work"
        self.work.mkdir()
        venv.EnvBuilder(with_pip=True).create(self.venv)
        self.bin = self.venv / "bin"
        subprocess.run(
            [
                sys.executable,
                "-m",
                "pip",
                "wheel",
                "--no-deps",
                "--no-build-isolation",
                "-q",
                "-w",
                str(base),
                str(ROOT),
            ],
            check=True,
            timeout=300,
        )
        (self.wheel,) = base.glob("trax_gym-*.whl")
        # a clean environment: nothing of the checkout's venv or source tree leaks in
        self.env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
        self.env["PATH"] = f"{self.bin}{os.pathsep}{self.env.get('PATH', '')}"

    def pip_install(self, extras: str = "") -> None:
        target = f"{self.wheel}[{extras}]" if extras else str(self.wheel)
        subprocess.run(
            [str(self.bin / "pip"), "install", "-q", "-c", str(ROOT / "constraints.txt"), target],
            check=True,
            timeout=900,
            env=self.env,
            cwd=self.work,
        )

    def pip_uninstall(self, *distributions: str) -> None:
        """Take an extra's main distributions away again (its small dependencies may stay)."""
        subprocess.run(
            [str(self.bin / "pip"), "uninstall", "-q", "-y", *distributions],
            check=True,
            timeout=300,
            env=self.env,
            cwd=self.work,
        )

    def run(self, *args: str, timeout: float = 300) -> subprocess.CompletedProcess[str]:
        return subprocess.run(
            [str(self.bin / "trax-gym"), *args],
            capture_output=True,
            text=True,
            timeout=timeout,
            env=self.env,
            cwd=self.work,
        )

    def ok(self, *args: str, timeout: float = 300) -> str:
        done = self.run(*args, timeout=timeout)
        assert done.returncode == 0, f"trax-gym {' '.join(args)}:\n{done.stdout}\n{done.stderr}"
        return done.stdout

    def refused(self, extra: str, *args: str) -> None:
        """The command exits 2 with one line naming the extra to install."""
        done = self.run(*args)
        lines = done.stderr.strip().splitlines()
        assert done.returncode == 2, f"trax-gym {' '.join(args)}:\n{done.stdout}\n{done.stderr}"
        assert len(lines) == 1 and "Traceback" not in done.stderr, done.stderr
        assert f"pip install 'trax-gym[{extra}]'" in lines[0], lines[0]

    def python(self, code: str) -> str:
        done = subprocess.run(
            [str(self.bin / "python"), "-c", code],
            capture_output=True,
            text=True,
            timeout=120,
            env=self.env,
            cwd=self.work,
        )
        assert done.returncode == 0, done.stderr
        return done.stdout


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _drive_against_server(inst: Install) -> None:
    """player-server and drive as two processes of the installed package, a few seconds."""
    server = subprocess.Popen(
        [
            str(inst.bin / "trax-gym"),
            "player-server",
            "--scenario",
            "StraightCorridor",
            "--port",
            str(_free_port()),
            "--clock",
            "lockstep",
        ],
        stdout=subprocess.PIPE,
        text=True,
        env=inst.env,
        cwd=inst.work,
        start_new_session=True,
        preexec_fn=default_sigint,
    )
    try:
        assert server.stdout is not None
        banner = server.stdout.readline()
        port = int(banner.split("127.0.0.1:")[1].split(",")[0])
        log = inst.work / "drive.jsonl"
        done = inst.run(
            "drive",
            "--backend",
            f"player://127.0.0.1:{port}",
            "--scenario",
            "StraightCorridor",
            "--log",
            str(log),
            "--overwrite",
            "--yes",
            "--max-seconds",
            "3",
            "--timeout",
            "30",
        )
        # 3 s is too short to reach the goal: exit 1 ("not reached"), the log written
        assert done.returncode == 1 and "time limit after 30 steps" in done.stdout, done
        assert log.stat().st_size > 1000
    finally:
        stop_with_ctrl_c(server)


def test_core_and_core_with_each_extra_from_the_wheel(tmp_path):
    inst = Install(tmp_path)

    # -- the core alone ---------------------------------------------------------------------
    inst.pip_install()
    version = inst.ok("--version")
    assert (
        f"trax-gym {trax_gym.__version__} " in version
        and "torch              not installed" in version
    )
    assert "extra rl           not installed (trax-gym[rl])" in version
    # the shipped data is found inside the installed package, not in a checkout
    data = inst.python("from trax_gym.resources import data_dir; print(data_dir('maps'))")
    assert "site-packages" in data and "_data" in data, data
    assert "trax_gym/LTurn-v0" in inst.ok("scenarios")
    inst.ok("show", "LTurn", "--out", "lturn.png")
    assert (inst.work / "lturn.png").stat().st_size > 1000
    out = inst.ok(
        "benchmark", "--agents", "pure-pursuit", "--scenario", "StraightCorridor", "--seeds", "1"
    )
    assert "pure-pursuit" in out
    # the shipped policies drive by their numpy actors: no torch needed
    out = inst.ok("benchmark", "--agents", "ppo", "--scenario", "StraightCorridor", "--seeds", "1")
    assert "ppo" in out and "100" in out
    inst.refused("rl", "train", "--scenario", "StraightCorridor", "--steps", "64", "--out", "t")
    assert not (inst.work / "t").exists()  # refused before any folder is made
    inst.ok("calibration-drives", "--profile", "trax", "--out", "logs", "--only", "calibration")
    inst.ok("calibrate", "logs", "--profile", "trax", "--out", "calibrated.yaml")
    assert not list(inst.work.glob("*.png"))[1:]  # only lturn.png: no plot was asked for
    inst.refused("render", "calibrate", "logs", "--out", "c2.yaml", "--plots", "plots")
    _drive_against_server(inst)
    inst.refused("formats", "export", "drive.jsonl", "--to", "mcap", "--out", "d.mcap")
    inst.refused("cluster", "benchmark", "--executor", "ray", "--agents", "pure-pursuit",
                 "--scenario", "StraightCorridor", "--seeds", "1", "--out", "on-ray")  # fmt: skip
    assert not (inst.work / "on-ray").exists()

    # -- core + rl (no render, no formats) -------------------------------------------------
    inst.pip_install("rl")
    inst.ok(
        "train",
        "--scenario",
        "StraightCorridor",
        "--steps",
        "256",
        "--envs",
        "1",
        "--out",
        "run",
        "--no-progress",
    )
    assert (inst.work / "run" / "policy.yaml").is_file()
    assert (inst.work / "run" / "policy.npz").is_file()  # exported for installs without torch
    (inst.work / "run" / "policy.npz").unlink()  # a folder with model.zip only: torch drives it
    out = inst.ok("benchmark", "--agents", "policy:run", "--scenario", "LTurn", "--seeds", "1")
    assert "policy:run" in out
    inst.refused("render", "identify", "logs", "--out", "i.yaml", "--plots", "plots")
    inst.refused("formats", "export", "drive.jsonl", "--to", "mcap", "--out", "d.mcap")
    inst.pip_uninstall("torch", "stable-baselines3")
    inst.refused("rl", "benchmark", "--agents", "policy:run", "--scenario", "LTurn", "--seeds", "1")

    # -- core + render (no rl, no formats) ---------------------------------------------------
    inst.pip_install("render")
    assert "extra render       installed" in inst.ok("--version")
    inst.ok("calibrate", "logs", "--out", "c3.yaml", "--plots", "plots")
    assert (inst.work / "plots" / "twist.png").stat().st_size > 1000
    inst.refused("rl", "train", "--scenario", "StraightCorridor", "--steps", "64", "--out", "t")
    inst.pip_uninstall("matplotlib", "pygame", "moviepy")

    # -- core + formats (no rl, no render) ---------------------------------------------------
    inst.pip_install("formats")
    inst.ok("export", "drive.jsonl", "--to", "mcap", "--out", "d.mcap")
    assert (inst.work / "d.mcap").stat().st_size > 1000
    inst.refused("render", "calibrate", "logs", "--out", "c4.yaml", "--plots", "plots")

    # -- all ---------------------------------------------------------------------------------
    inst.pip_install("all")
    version = inst.ok("--version")
    assert all(
        f"extra {e:12s} installed" in version for e in ("rl", "render", "formats", "cluster")
    )
    # the episodes on a local Ray, its workers importing the installed package
    out = inst.ok("benchmark", "--executor", "ray", "--workers", "1", "--agents", "pure-pursuit",
                  "--scenario", "StraightCorridor", "--seeds", "1", "--out", "on-ray")  # fmt: skip
    assert "| pure-pursuit | StraightCorridor | 1 | 100% |" in out
