"""Pictures from the environments: rgb_array, human (headless SDL), RecordVideo, the CLI."""

import gymnasium as gym
import numpy as np
import pytest
from PIL import Image

import trax_gym  # noqa: F401
from trax_gym.cli import main


def test_rgb_array_frame_shows_the_scene():
    env = gym.make("trax_gym/ChairsInCorridor-v0", render_mode="rgb_array")
    env.reset(seed=0)
    for _ in range(10):
        env.step(np.array([0.15, 0.0], np.float32))
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert max(frame.shape[:2]) == 900
    assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 10  # walls, floor, path, chair, rays
    # the chair is drawn where it truly is
    renderer = env.unwrapped._renderer
    x, y, th = env.unwrapped.chair.truth().pose
    centre = np.array([x + 0.3 * np.cos(th), y + 0.3 * np.sin(th)])  # 0.3 m ahead of the axle
    col, row = renderer.to_pixels(centre).astype(int)
    from trax_gym.render import FOOTPRINT_RGB

    assert tuple(frame[row, col]) == FOOTPRINT_RGB


def test_human_mode_runs_headless(monkeypatch):
    pytest.importorskip("pygame")
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    env = gym.make("trax_gym/LTurn-v0", render_mode="human")
    env.reset(seed=0)
    for _ in range(3):
        env.step(np.array([0.15, 0.0], np.float32))
    env.close()


def test_record_video_writes_a_file(tmp_path):
    pytest.importorskip("moviepy")
    env = gym.make("trax_gym/StraightCorridor-v0", render_mode="rgb_array")
    env = gym.wrappers.RecordVideo(
        env, str(tmp_path / "videos"), episode_trigger=lambda e: True, disable_logger=True
    )
    env.reset(seed=0)
    for _ in range(15):
        env.step(np.array([0.15, 0.0], np.float32))
    env.close()
    videos = list((tmp_path / "videos").glob("*.mp4"))
    assert videos and videos[0].stat().st_size > 1000


def test_show_command_writes_a_png(tmp_path, capsys):
    out = tmp_path / "door.png"
    assert main(["show", "CorridorToDoor", "--out", str(out)]) == 0
    assert "wrote" in capsys.readouterr().out
    with Image.open(out) as img:
        pixels = np.asarray(img.convert("RGB"))
    assert len(np.unique(pixels.reshape(-1, 3), axis=0)) > 5


def test_show_command_names_a_bad_scenario(capsys):
    assert main(["show", "NoSuchPlace"]) == 2
    assert "unknown scenario 'NoSuchPlace'" in capsys.readouterr().err
