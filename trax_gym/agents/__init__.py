"""Agents: the interface, classic trackers (one module each), MPPI, the shield and the registry
(:mod:`trax_gym.agents.registry`); the thesis's planner has its own package, `trax_gym.planner`."""

from trax_gym.agents.base import STOP, Agent, Prior, Status, laser_returns

__all__ = ["STOP", "Agent", "Prior", "Status", "laser_returns"]
