"""The benchmark: episodes of agents on scenarios, their records and summaries."""

from trax_gym.benchmark.episodes import (
    AGENTS,
    EpisodeRecord,
    episode_seed,
    make_agent,
    register_agent,
    run_episode,
)

__all__ = ["AGENTS", "EpisodeRecord", "episode_seed", "make_agent", "register_agent", "run_episode"]
