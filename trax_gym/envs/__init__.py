"""Gymnasium environments: :class:`TraxEnv` and the registered scenario ids."""

from trax_gym.envs.registry import make_scenario, register_envs, shipped_scenarios
from trax_gym.envs.trax_env import TraxEnv, resolve_scenario

__all__ = ["TraxEnv", "make_scenario", "register_envs", "resolve_scenario", "shipped_scenarios"]
