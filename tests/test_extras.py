"""Extras: a feature whose extra is missing says in one line what to install (exit 2)."""

from __future__ import annotations

import importlib.util

import pytest

import trax_gym
from trax_gym import extras
from trax_gym.cli import main


@pytest.fixture
def without(monkeypatch):
    """Pretend some modules are not installed (as a core-only install has them)."""

    def hide(*names: str) -> None:
        real = importlib.util.find_spec

        def find_spec(name, *args, **kwargs):
            return None if name.split(".")[0] in names else real(name, *args, **kwargs)

        monkeypatch.setattr(importlib.util, "find_spec", find_spec)

    return hide


def test_require_names_the_extra_the_missing_module_and_the_install_command(without):
    extras.require("rl", "x")  # installed in the test environment: no error
    without("torch")
    with pytest.raises(extras.MissingExtra) as err:
        extras.require("rl", "the ppo agent")
    assert str(err.value) == (
        "the ppo agent needs the 'rl' extra (torch is not installed): pip install 'trax-gym[rl]'"
    )
    assert not extras.installed("rl") and extras.installed("render")
    without("ray")
    with pytest.raises(extras.MissingExtra, match=r"pip install 'trax-gym\[cluster\]'$"):
        extras.require("cluster", "--executor ray")


@pytest.mark.parametrize(
    "argv, extra, hidden",
    [
        (["train", "--scenario", "LTurn", "--steps", "64"], "rl", ("torch", "stable_baselines3")),
        (["benchmark", "--executor", "ray", "--scenario", "LTurn"], "cluster", ("ray",)),
        (["benchmark", "--executor", "ray", "--address", "h:6379"], "cluster", ("ray",)),
        (
            ["train", "--scenario", "LTurn", "--seeds", "0:2", "--executor", "ray"],
            "cluster",
            ("ray",),
        ),
    ],
)
def test_commands_refuse_in_one_line_without_their_extra(
    argv, extra, hidden, without, tmp_path, capsys
):
    without(*hidden)
    assert main([*argv, "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"pip install 'trax-gym[{extra}]'" in err[0], err
    assert not (tmp_path / "out").exists()  # refused before anything was written


def test_plots_refused_before_work_without_render(without, tmp_path, capsys):
    without("matplotlib")
    argv = ["calibrate", str(tmp_path), "--out", str(tmp_path / "c.yaml"), "--plots", "p"]
    assert main(argv) == 2
    assert "pip install 'trax-gym[render]'" in capsys.readouterr().err


def test_version_lists_the_package_its_dependencies_and_extras(without, capsys):
    without("matplotlib")
    assert main(["--version"]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"trax-gym {trax_gym.__version__} ")
    for dist in extras.CORE_DISTRIBUTIONS:
        assert f"  {dist} " in out
    assert "extra render       not installed (trax-gym[render])" in out
    assert set(extras.versions(optional=False)) >= {"trax_gym", "python", "numpy", "pymunk"}


def test_a_policy_folder_without_its_numpy_actor_needs_rl(without, tmp_path, capsys):
    import shutil

    from trax_gym.rl.agent import MODEL_FILE, POLICY_FILE, shipped_policy

    bare = tmp_path / "bare"
    bare.mkdir()
    for file in (MODEL_FILE, POLICY_FILE):
        shutil.copy(shipped_policy("ppo") / file, bare / file)
    without("torch", "stable_baselines3")
    argv = ["benchmark", "--agents", f"policy:{bare}", "--scenario", "LTurn", "--seeds", "1"]
    assert main([*argv, "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "pip install 'trax-gym[rl]'" in err[0], err
    assert not (tmp_path / "out").exists()
