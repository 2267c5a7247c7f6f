"""One evaluation loop for every agent: run an episode, return its record.

Seeds derive from (scenario identity, agent, episode index) only, so a result never depends on
the order or the number of worker processes, nor on how the scenario's file was named: the
identity is its name and a hash of its content (:mod:`trax_gym.benchmark.identity`).
"""

from __future__ import annotations

import hashlib
import time
from dataclasses import asdict, dataclass

import gymnasium as gym
import numpy as np

from trax_gym.agents import Prior, Status

# The registry lives in trax_gym.agents.registry; its names stay importable from here for the
# runner, which takes them from this module.
from trax_gym.agents.registry import AGENTS, SHIELDED, check_agent, make_agent, register_agent
from trax_gym.agents.registry import register_defaults as _register_defaults
from trax_gym.benchmark import metrics

__all__ = [
    "AGENTS",
    "SHIELDED",
    "EpisodeRecord",
    "_register_defaults",
    "check_agent",
    "episode_seed",
    "make_agent",
    "register_agent",
    "run_episode",
]


def episode_seed(scenario: str, agent: str, index: int) -> int:
    """The seed of episode ``index`` of ``agent`` on the scenario of identity ``scenario``
    (stable across runs and checkouts)."""
    digest = hashlib.sha256(f"{scenario}|{agent}|{index}".encode()).digest()
    return int.from_bytes(digest[:8], "little") >> 1


@dataclass(frozen=True)
class EpisodeRecord:
    """What happened in one episode (ground truth from the env's info)."""

    scenario: str
    """The scenario's name."""
    scenario_id: str
    """Its identity: name and content hash (:func:`trax_gym.benchmark.identity.scenario_id`)."""
    agent: str
    index: int
    seed: int
    outcome: str
    """'success', 'collision', 'stopped' (called for help), 'timeout' or 'finished-off-goal'
    (the agent believed it arrived; the truth disagrees)."""
    time: float
    """Simulated time at the end [s]."""
    steps: int
    path_length: float
    """Distance driven, true [m]."""
    max_cross_track: float
    """Largest |Δl| to the global path, true [m]."""
    rms_cross_track: float
    min_clearance: float
    """Least clearance of the footprint to the map's walls [m]."""
    compute_ms_median: float
    """Agent compute time per step, median [ms]."""
    compute_ms_p95: float
    u2_smoothness: float
    """RMS rate of u2 [1/s] (metrics.u2_smoothness)."""
    optimal_time: float
    """OT: the global path's length at the reference speed [s] (metrics.optimal_time)."""
    reference_speed: float
    """The reference speed of OT [m/s] (metrics.reference_speed unless the run set one)."""
    barn_score: float
    """success · OT / clip(AT, 2 OT, 8 OT) (metrics.barn_score)."""
    trace: list
    """True positions [[x, y], ...] every step."""
    headings: list
    """True headings θ [rad] at the points of ``trace`` (the chair's footprint in a replay)."""
    obstacles: list
    """The unmapped obstacles at reset, fixed and drawn, as :class:`Obstacle` fields [m, rad]."""
    agent_stats: dict
    """What the agent counted this episode, e.g. a shield's control periods passed, replaced
    and stopped (empty for agents that count nothing)."""

    def to_dict(self) -> dict:
        return asdict(self)


def run_episode(
    scenario: str, agent_name: str, index: int, reference_speed: float | None = None
) -> EpisodeRecord:
    """Run one episode of ``agent_name`` on ``scenario``: a registered name or a scenario file.

    OT is taken at ``reference_speed`` [m/s]; None: the top speed the env's action bounds allow
    for the scenario's profile (:func:`metrics.reference_speed`)."""
    from trax_gym.benchmark.identity import scenario_id

    if scenario.endswith((".yaml", ".yml")):
        from trax_gym.envs import make_scenario

        env = make_scenario(scenario)
    else:
        env = gym.make(f"trax_gym/{scenario}-v0")
    scenario_data = getattr(env.unwrapped, "scenario")  # noqa: B009 - a TraxEnv's, untyped here
    identity = scenario_id(scenario_data)
    seed = episode_seed(identity, agent_name, index)
    obs, info = env.reset(seed=seed)
    if reference_speed is None:
        u1_max = env.action_space.high[0]  # type: ignore[attr-defined]  # a Box
        reference_speed = metrics.reference_speed(scenario_data.profile, u1_max)
    world = getattr(getattr(env.unwrapped, "chair", None), "world", None)
    obstacles = [asdict(ob) for ob in (world.obstacles if world is not None else ())]
    agent = make_agent(agent_name, Prior.from_scenario(scenario_data))
    agent.reset()
    trace = [info["true_pose"][:2].tolist()]
    headings = [float(info["true_pose"][2])]
    cross, clearance, compute, u2s = [], [info["clearance"]], [], []
    steps, outcome = 0, "timeout"
    while True:
        start = time.perf_counter()
        action, _ = agent.predict(obs)
        compute.append(time.perf_counter() - start)
        if agent.status is Status.STOPPED:
            outcome = "stopped"
            break
        obs, _, terminated, truncated, info = env.step(action)
        u2s.append(float(action[1]))
        steps += 1
        trace.append(info["true_pose"][:2].tolist())
        headings.append(float(info["true_pose"][2]))
        cross.append(abs(info["cross_track"]))
        clearance.append(info["clearance"])
        if info["is_success"]:
            outcome = "success"
            break
        if info["collision"]:
            outcome = "collision"
            break
        if agent.status is Status.FINISHED:
            outcome = "finished-off-goal"
            break
        if truncated or terminated:
            break
    env.close()
    pts = np.array(trace)
    ms = np.array(compute) * 1e3
    ot = metrics.optimal_time(scenario_data.path.length, reference_speed)
    return EpisodeRecord(
        scenario=scenario_data.name,
        scenario_id=identity,
        agent=agent_name,
        index=index,
        seed=seed,
        outcome=outcome,
        time=float(info["time"]),
        steps=steps,
        path_length=metrics.path_length(pts),
        max_cross_track=metrics.max_abs(cross),
        rms_cross_track=metrics.rms(cross),
        min_clearance=float(min(clearance)),
        compute_ms_median=float(np.median(ms)),
        compute_ms_p95=float(np.percentile(ms, 95)),
        u2_smoothness=metrics.u2_smoothness(u2s, 1.0 / scenario_data.profile.rates.control_hz),
        optimal_time=ot,
        reference_speed=float(reference_speed),
        barn_score=metrics.barn_score(outcome == "success", float(info["time"]), ot),
        trace=pts.round(4).tolist(),
        headings=np.round(headings, 4).tolist(),
        obstacles=obstacles,
        agent_stats=agent.stats() if hasattr(agent, "stats") else {},
    )
