"""The simulated world: pymunk bodies and walls, the laser, the encoders."""

from trax_gym.sim.laser import Laser
from trax_gym.sim.world import Contact, Obstacle, World, merge_rectangles, take_world

__all__ = ["Contact", "Laser", "Obstacle", "World", "merge_rectangles", "take_world"]
