"""Agents: the interface, the thesis's base-trajectory planner, classic trackers."""

from trax_gym.agents.base import STOP, Agent, Prior, Status, laser_returns

__all__ = ["STOP", "Agent", "Prior", "Status", "laser_returns"]
