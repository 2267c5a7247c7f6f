"""The agents by name: every controller the benchmark, the hardware drive and the tests can make.

A name is a registered agent (the thesis's planner ``base-trajectory``, the trackers
``pure-pursuit``, ``stanley``, ``dwa``, the MPPI peer ``mppi``, the shipped policies ``ppo`` and
``sac``) or ``policy:DIR`` for a policy folder, optionally followed by wrappers: ``+shield`` (the
agent behind the shield, :mod:`trax_gym.agents.shield`) and ``+loc`` (the agent driving on the
map-localised pose, :mod:`trax_gym.agents.localized`), outermost last: in ``ppo+shield+loc`` the
shield checks the localised pose too. Each agent's module knows nothing of the
registry: the defaults are registered here, lazily, on the first look-up, so importing the
registry costs nothing and no agent module imports the benchmark.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from trax_gym.agents.base import Agent, Prior

AGENTS: dict[str, Callable[[Prior], Agent]] = {}
"""The registered agents: name → factory of a fresh agent for a prior."""

SHIELDED = "+shield"
"""Suffix of an agent name that runs the agent behind the shield (:mod:`trax_gym.agents.shield`),
e.g. ``ppo+shield``."""

LOCALIZED = "+loc"
"""Suffix of an agent name that runs the agent on the map-localised pose
(:mod:`trax_gym.agents.localized`), e.g. ``base-trajectory+loc``."""

WRAPPERS = (SHIELDED, LOCALIZED)
"""The suffixes that wrap an agent, any number of them in any order."""


def base_name(name: str) -> str:
    """``name`` without its wrapper suffixes: ``ppo+shield+loc`` → ``ppo``."""
    while name.endswith(WRAPPERS):
        name = name.removesuffix(SHIELDED).removesuffix(LOCALIZED)
    return name


def register_agent(name: str, factory: Callable[[Prior], Agent]) -> None:
    """Make an agent available under ``name``."""
    AGENTS[name] = factory


def check_agent(name: str) -> None:
    """Raise ValueError (or FileNotFoundError, or MissingExtra) unless :func:`make_agent` can
    make ``name``: a registered agent or ``policy:DIR`` with a policy folder (its card read, the
    model not loaded), either optionally with ``+shield`` and ``+loc``. Cheap: the benchmark
    checks every name before any episode starts."""
    register_defaults()
    base = base_name(name)
    if base.startswith("policy:"):
        from trax_gym.extras import require
        from trax_gym.rl.agent import read_policy_card
        from trax_gym.rl.numpy_policy import NUMPY_FILE

        folder = base.removeprefix("policy:")
        read_policy_card(folder)
        if not (Path(folder) / NUMPY_FILE).is_file():
            require("rl", f"agent {base} (its folder has no {NUMPY_FILE})")
    elif base not in AGENTS:
        raise ValueError(
            f"unknown agent {name!r}; known agents: {sorted(AGENTS)} or policy:DIR, each "
            f"optionally with {' and '.join(WRAPPERS)}"
        )


def make_agent(name: str, prior: Prior) -> Agent:
    """A fresh agent by name; unknown names list the known ones."""
    check_agent(name)
    if name.endswith(SHIELDED):
        from trax_gym.agents.shield import Shield

        return Shield(make_agent(name.removesuffix(SHIELDED), prior), prior)
    if name.endswith(LOCALIZED):
        from trax_gym.agents.localized import Localized
        from trax_gym.agents.shield import Shield
        from trax_gym.rl.agent import PolicyAgent

        inner = make_agent(name.removesuffix(LOCALIZED), prior)
        agent: Agent | None = inner
        while agent is not None:  # the pose they are given is localised already
            if isinstance(agent, Shield):
                agent.localizer = None
            if isinstance(agent, PolicyAgent):  # one that learned on the localised pose
                agent.localized = None
            agent = getattr(agent, "inner", None)
        return Localized(inner, prior)
    if name.startswith("policy:"):
        from trax_gym.rl.agent import PolicyAgent

        return PolicyAgent(prior, name.removeprefix("policy:"), name)
    return AGENTS[name](prior)


def register_defaults() -> None:
    """Register the shipped agents (once): the planner and MPPI with their parameters from
    ``baselines/``, the three trackers, and the shipped policies that have a model file."""
    if "base-trajectory" in AGENTS:
        return
    from trax_gym.agents.dwa import DynamicWindow
    from trax_gym.agents.mppi import Mppi, MppiParams
    from trax_gym.agents.pure_pursuit import RegulatedPurePursuit
    from trax_gym.agents.stanley import Stanley
    from trax_gym.planner import BaseTrajectoryPlanner, PlannerParams
    from trax_gym.resources import data_dir
    from trax_gym.rl.agent import shipped_policies

    params = PlannerParams.from_yaml(data_dir("baselines") / "base_trajectory.yaml")
    register_agent("base-trajectory", lambda prior: BaseTrajectoryPlanner(prior, params))
    register_agent("pure-pursuit", RegulatedPurePursuit)
    register_agent("stanley", Stanley)
    register_agent("dwa", DynamicWindow)
    mppi = MppiParams.from_yaml(data_dir("baselines") / "mppi.yaml")
    register_agent("mppi", lambda prior: Mppi(prior, mppi))
    for name, factory in shipped_policies().items():
        register_agent(name, factory)
