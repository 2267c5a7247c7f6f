"""``trax-gym drive``: run an agent on the chair through the hardware env, logging every frame.

    trax-gym drive --backend player://HOST:PORT --scenario NAME|FILE --log FILE
                   [--agent base-trajectory] [--arm-prompt | --yes] [--max-seconds S]
                   [--encoding FILE.yaml] [--overwrite]

Connects (the chair stays disarmed and at neutral), resets, warms the agent up on the first
observation (compiling its kernels before anything moves), asks the operator to arm (``--yes``
arms without asking), then drives until the goal, the agent stops, ``--max-seconds`` or a
safety stop. Prints the outcome and the loop's timing report. Whatever happens — the goal, a
safety stop, a lost link, Ctrl-C, SIGTERM — the close holds neutral until the chair's own data
show it standing, unsubscribes and closes the drive log, and the last line says the truth:
"neutral confirmed at t=…" or "neutral sent N times and NOT confirmed (…)"; the second makes
the exit status non-zero (5 where it would have been 0 or 1).
"""

from __future__ import annotations

import argparse
import contextlib
import math
import signal
import sys
import threading
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any


def add_drive_parser(subparsers) -> argparse.ArgumentParser:
    """Add ``drive`` to an argparse subparsers object; its handler is the ``handler`` default."""
    p = subparsers.add_parser(
        "drive",
        help="drive the chair (or player-server) with an agent, behind the safety layer",
        description=__doc__.split("\n\n")[0],
    )
    p.add_argument("--backend", required=True, help="player://HOST:PORT[?generation=2|3]")
    p.add_argument("--scenario", required=True, help="shipped scenario name or scenario YAML")
    p.add_argument("--agent", default="base-trajectory", help="agent name (default: %(default)s)")
    p.add_argument("--log", required=True, help="drive log to write (JSON Lines)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing drive log")
    arm = p.add_mutually_exclusive_group()
    arm.add_argument(
        "--arm-prompt",
        dest="yes",
        action="store_false",
        help="ask the operator before arming (the default)",
    )
    arm.add_argument("--yes", dest="yes", action="store_true", help="arm without asking")
    p.add_argument("--max-seconds", type=float, help="drive time limit [s] (default: scenario's)")
    p.add_argument("--encoding", help="command encoding YAML (default: raw u1/u2 in CMD_CAR)")
    p.add_argument("--timeout", type=float, default=2.0, help="Player link timeout [s]")
    p.add_argument("--seed", type=int, default=0, help="seed of the env's reset")
    p.set_defaults(handler=run_drive, yes=False)
    return p


@dataclass
class DriveResult:
    """What a drive did; ``exit_code`` 0 success, 1 not reached, 3 safety stop, 4 link error,
    5 neutral not confirmed at the end (after a success or a miss), 130 Ctrl-C. ``stop`` the
    close's :class:`~trax_gym.hardware.stop.StopReport`."""

    outcome: str
    exit_code: int
    steps: int = 0
    time: float = 0.0
    timing: dict[str, Any] = field(default_factory=dict)
    log: Path | None = None
    error: str = ""
    stop: Any = None


def drive(
    backend: str,
    scenario: str,
    log: str | Path,
    *,
    agent: str = "base-trajectory",
    yes: bool = False,
    max_seconds: float | None = None,
    overwrite: bool = False,
    seed: int = 0,
    ask: Callable[[str], str] = input,
    say: Callable[[str], object] = print,
    **env_kwargs: Any,
) -> DriveResult:
    """Run ``agent`` on the chair at ``backend`` (see the module docstring); ``env_kwargs`` go
    to :func:`~trax_gym.hardware.env.make_hardware_env` (encoding, limits, chair, clock...)."""
    from trax_gym.agents import Prior, Status
    from trax_gym.agents.registry import make_agent
    from trax_gym.hardware.env import make_hardware_env
    from trax_gym.hardware.safety import SafetyStop

    env = make_hardware_env(
        scenario,
        backend,
        log=log,
        overwrite_log=overwrite,
        meta={"agent": agent, "seed": seed},
        **env_kwargs,
    )
    result = DriveResult("not armed", 1, log=Path(log))
    info: dict[str, Any] = {}
    try:
        limit = env.scenario.time_limit if max_seconds is None else max_seconds
        obs, info = env.reset(seed=seed)
        pilot = make_agent(agent, Prior.from_scenario(env.scenario))
        pilot.reset()
        pilot.predict(obs)  # warm-up: compile the agent's kernels while nothing moves
        pilot.reset()
        if not yes:
            pose = obs["pose"]
            prompt = (
                f"{env.scenario.name} on {backend}: odometry pose x={pose[0]:.2f} y={pose[1]:.2f}"
                f" θ={pose[2]:+.2f}, nearest laser return {float(obs['laser'].min()):.2f} m.\n"
                "Hardware e-stop within reach and the way clear? Arm and drive with "
                f"{agent!r} [y/N] "
            )
            try:
                answer = ask(prompt)
            except EOFError:
                answer = ""
            if answer.strip().lower() not in ("y", "yes"):
                say("trax-gym drive: not armed; nothing moved")
                raise _NotArmed
        env.arm()
        say(f"trax-gym drive: armed; driving {env.scenario.name} with {agent!r} (Ctrl-C stops)")
        result.outcome = "time limit"
        while True:
            action, _ = pilot.predict(obs)
            if pilot.status is Status.STOPPED:
                result.outcome = "stopped: the agent found no way ahead"
                break
            obs, _, terminated, truncated, info = env.step(action)
            result.steps += 1
            if info["is_success"]:
                result.outcome, result.exit_code = "success", 0
                break
            if pilot.status is Status.FINISHED:
                result.outcome = "finished off the goal"
                break
            if terminated or truncated:
                result.outcome = "terminated"
                break
            if info["time"] >= limit - 1e-9:
                break
    except _NotArmed:
        pass
    except KeyboardInterrupt:
        result.outcome, result.exit_code, result.error = "interrupted (Ctrl-C)", 130, "Ctrl-C"
    except SafetyStop as exc:
        result.outcome, result.exit_code, result.error = "safety stop", 3, str(exc)
    except ConnectionError as exc:  # PlayerError
        result.outcome, result.exit_code, result.error = "link error", 4, str(exc)
    finally:
        with _sigint_deferred():
            env.close()  # neutral, unsubscribe, log closed
        result.time = float(info.get("time", 0.0))
        result.timing = env.timing()
        result.stop = env.stop_report
        if result.stop is not None and not result.stop.confirmed and result.exit_code in (0, 1):
            result.exit_code = 5
    say(
        f"trax-gym drive: {result.outcome} after {result.steps} steps, {result.time:.1f} s"
        + (f": {result.error}" if result.error and result.error != "Ctrl-C" else "")
    )
    say(f"  {env.loop.report()}")
    stop = result.stop.describe() if result.stop is not None else "no stop report"
    say(f"  drive log: {log}; {stop}; safety {env.safety.state}")
    return result


class _NotArmed(Exception):
    """The operator did not arm: no drive, but the same close and report."""


@contextlib.contextmanager
def _sigint_deferred() -> Iterator[None]:
    """Hold a Ctrl-C until the block (the shutdown) is done; main thread only."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[int] = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: caught.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
    if caught:
        raise KeyboardInterrupt


def run_drive(args: argparse.Namespace) -> int:
    """The ``drive`` command's handler: exit status as in :class:`DriveResult`."""
    limit = args.max_seconds
    if limit is not None and not (math.isfinite(limit) and limit > 0):
        raise ValueError(f"--max-seconds must be > 0 (got {limit})")
    kwargs: dict[str, Any] = {"timeout": args.timeout}
    if args.encoding:
        from trax_gym.hardware.player.encoding import CommandEncoding

        kwargs["encoding"] = CommandEncoding.from_yaml(args.encoding)
    if not args.yes and not sys.stdin.isatty():
        raise ValueError("stdin is not a terminal: pass --yes to arm without asking")

    def terminate(signum, frame):
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, terminate)  # a kill stops the chair like Ctrl-C
    try:
        result = drive(
            args.backend,
            args.scenario,
            args.log,
            agent=args.agent,
            yes=args.yes,
            max_seconds=args.max_seconds,
            overwrite=args.overwrite,
            seed=args.seed,
            **kwargs,
        )
    except KeyboardInterrupt:
        return 130
    except ConnectionError as exc:  # before the drive began: nothing was armed
        print(f"trax-gym drive: error: {exc}", file=sys.stderr)
        return 4
    finally:
        signal.signal(signal.SIGTERM, previous)
    return result.exit_code
