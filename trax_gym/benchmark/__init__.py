"""The benchmark: episodes of agents on scenarios, their records and summaries."""

from trax_gym.agents.registry import AGENTS, make_agent, register_agent
from trax_gym.benchmark.episodes import EpisodeRecord, episode_seed, run_episode

__all__ = ["AGENTS", "EpisodeRecord", "episode_seed", "make_agent", "register_agent", "run_episode"]
