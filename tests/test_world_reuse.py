"""A world built once and reset for every drive: each drive as on a new world, bit for bit.

pymunk keeps state in a space from one drive to the next (shape numbers, cached collision
pairs, recent contacts, joint impulses); :meth:`World.reset` brings the space back to a new
world's state (trax_gym.sim.world, ``World._renew``). These tests drive a chair into walls and
obstacles on a world that drove before and on a new one, and compare every pose and contact.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import room

from trax_gym.chair import SimChair
from trax_gym.maps import GridMap
from trax_gym.sim import Obstacle

CONTROLS = [(0.15, 0.0)] * 30 + [(0.15, 0.08)] * 40 + [(0.12, -0.1)] * 60 + [(0.15, 0.0)] * 70


def _hall() -> GridMap:
    """A room with an inner wall and a one-cell speck: corners and thin walls to hit."""
    g = room(160, 80, 0.05)
    occ = np.array(g.occupied)
    occ[20:60, 100:103] = True  # a wall 15 cm thick
    occ[55, 60] = True  # a speck
    return GridMap.from_occupancy(occ, 0.05)


OBSTACLES = (
    Obstacle(kind="box", x=3.2, y=2.6, length=0.4, width=0.6, movable=True, mass=10.0),
    Obstacle(kind="box", x=6.0, y=1.0, yaw=0.4, length=0.5, width=0.5),
    Obstacle(kind="circle", x=2.5, y=1.0, radius=0.25, movable=True),
)


def _drive(chair: SimChair, seed: int, pose, obstacles, controls=CONTROLS):
    chair.reset(seed=seed, pose=pose, obstacles=obstacles)
    poses, contacts = [], []
    for u1, u2 in controls:
        chair.step(u1, u2)
        truth = chair.truth()
        poses.append(np.concatenate((truth.pose, chair.world.obstacle_poses().ravel())))
        contacts.append([(c.time, c.x, c.y, c.other) for c in truth.contacts])
    return np.array(poses), contacts


def test_a_reset_world_drives_exactly_as_a_new_one(ideal):
    grid = _hall()
    pose = (1.0, 2.0, 0.3)
    new_poses, new_contacts = _drive(SimChair(grid, ideal), 3, pose, OBSTACLES)
    assert sum(map(len, new_contacts)) > 20  # walls and obstacles touched, pushed
    used = SimChair(grid, ideal)
    # Drives before, with other obstacles, contacts and movable bodies left moving.
    _drive(used, 1, (1.0, 2.0, 0.0), OBSTACLES[::-1])
    _drive(used, 2, (6.5, 3.0, -2.0), OBSTACLES[1:], CONTROLS[::-1])
    _drive(used, 5, (1.0, 2.0, 0.3), ())
    poses, contacts = _drive(used, 3, pose, OBSTACLES)
    np.testing.assert_array_equal(poses, new_poses)
    assert contacts == new_contacts


def _copy(grid: GridMap) -> GridMap:
    """The same map as another object: its own walls and idle worlds."""
    return GridMap(grid.cells, grid.resolution, grid.origin)


def test_a_closed_chairs_world_goes_to_the_next_chair_and_drives_as_new(ideal):
    grid = _hall()
    first = SimChair(grid, ideal)
    _drive(first, 1, (1.0, 2.0, 0.0), OBSTACLES)
    world = first.world
    first.close()
    second = SimChair(grid, ideal)
    assert second.world is world  # built once
    assert SimChair(grid, ideal).world is not world  # a chair at the same time: its own
    poses, contacts = _drive(second, 3, (1.0, 2.0, 0.3), OBSTACLES)
    new_poses, new_contacts = _drive(SimChair(_copy(grid), ideal), 3, (1.0, 2.0, 0.3), OBSTACLES)
    np.testing.assert_array_equal(poses, new_poses)
    assert contacts == new_contacts


def test_many_movable_obstacles_before_do_not_change_a_drive(ideal):
    """Five moving shapes grow a table of the space that cannot shrink: built anew then."""
    grid = _hall()
    crowd = tuple(
        Obstacle(kind="circle", x=2.0 + 0.8 * i, y=1.0 + 0.3 * (i % 2), radius=0.2, movable=True)
        for i in range(5)
    )
    pose = (1.0, 2.0, 0.3)
    new_poses, new_contacts = _drive(SimChair(grid, ideal), 3, pose, OBSTACLES)
    used = SimChair(grid, ideal)
    _drive(used, 1, (1.0, 2.6, 0.0), crowd)
    poses, contacts = _drive(used, 3, pose, OBSTACLES)
    np.testing.assert_array_equal(poses, new_poses)
    assert contacts == new_contacts


def test_the_benchmark_loop_builds_a_scenario_files_world_once(tmp_path):
    """run_episode makes an env of the file per episode (make_scenario) and closes it."""
    from trax_gym.envs import make_scenario
    from trax_gym.envs.registry import shipped_scenarios

    src = shipped_scenarios()["StraightCorridor"]
    path = tmp_path / "s.yaml"
    path.write_text(src.read_text().replace("map: ", f"map: {src.parent.as_posix()}/", 1))
    first = make_scenario(path)
    first.reset(seed=0)
    world = first.unwrapped.chair.world  # type: ignore[attr-defined]
    assert first.spec is not None and first.spec.kwargs["scenario"] == str(path)
    first.close()
    again = make_scenario(path)
    again.reset(seed=1)
    assert again.unwrapped.chair.world is world  # type: ignore[attr-defined]
    again.close()


def test_a_chair_dropped_without_close_gives_its_world_back(ideal):
    import gc

    grid = _hall()
    chair = SimChair(grid, ideal)
    world = chair.world
    del chair
    gc.collect()
    assert SimChair(grid, ideal).world is world
    closed = SimChair(grid, ideal)
    closed.close()
    closed.close()  # twice is once
    with pytest.raises(RuntimeError, match="after close"):
        closed.reset(seed=0)
