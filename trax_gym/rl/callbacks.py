"""Training callbacks: a progress bar, atomic checkpoints, periodic evaluation, the curriculum."""

from __future__ import annotations

import os
from collections import deque
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import yaml
from stable_baselines3.common.callbacks import BaseCallback, CallbackList, EvalCallback

if TYPE_CHECKING:
    from trax_gym.rl.train import TrainConfig

KEEP_CHECKPOINTS = 2


class ProgressBar(BaseCallback):
    """A tqdm bar over the run's total steps (resumed runs start where they stopped)."""

    def __init__(self, total: int):
        super().__init__()
        self.total = total
        self.bar = None

    def _on_training_start(self) -> None:
        from tqdm import tqdm

        self.bar = tqdm(
            total=self.total, initial=self.num_timesteps, unit="step", dynamic_ncols=True
        )

    def _on_step(self) -> bool:
        assert self.bar is not None
        self.bar.update(self.num_timesteps - self.bar.n)
        buf = self.model.ep_info_buffer
        if buf and self.n_calls % 50 == 0:
            self.bar.set_postfix(
                ret=f"{np.mean([e['r'] for e in buf]):.2f}",
                success=f"{np.mean([bool(e.get('is_success')) for e in buf]):.2f}",
                refresh=False,
            )
        return True

    def _on_training_end(self) -> None:
        if self.bar is not None:
            self.bar.close()


class Checkpoint(BaseCallback):
    """Every ``every`` steps: ``checkpoints/step_<N>.zip`` (+ the replay buffer for SAC, + the
    curriculum level), each written to a temporary name and renamed, so an interrupted save never
    leaves a broken checkpoint; only the newest ``KEEP_CHECKPOINTS`` are kept."""

    def __init__(self, folder: Path, every: int, *, replay: bool, curriculum: bool):
        super().__init__()
        self.folder, self.every = folder, every
        self.replay, self.curriculum = replay, curriculum
        self._next = 0

    def _on_training_start(self) -> None:
        self.folder.mkdir(parents=True, exist_ok=True)
        self._next = (self.num_timesteps // self.every + 1) * self.every

    def _on_step(self) -> bool:
        if self.num_timesteps >= self._next:
            self.save()
            self._next += self.every
        return True

    def save(self) -> None:
        # The model's count, not the callback's copy: a Ctrl-C between the model's step and the
        # callback's update would name the checkpoint a step behind the model it holds.
        n = int(self.model.num_timesteps)
        base = self.folder / f"step_{n}"
        if self.replay:
            tmp = base.with_suffix(".tmp.pkl")
            self.model.save_replay_buffer(str(tmp))  # type: ignore[attr-defined]
            os.replace(tmp, base.with_suffix(".replay.pkl"))
        if self.curriculum:
            level = int(self.training_env.get_attr("level")[0])
            base.with_suffix(".state.yaml").write_text(yaml.safe_dump({"level": level}))
        tmp = base.with_suffix(".tmp.zip")
        self.model.save(str(tmp))
        os.replace(tmp, base.with_suffix(".zip"))  # the zip last: it marks a complete checkpoint
        self._prune()

    def _prune(self) -> None:
        from trax_gym.rl.train import _STEP

        found = sorted(
            (int(m.group(1)), p)
            for p in self.folder.glob("step_*.zip")
            if (m := _STEP.search(p.name))
        )
        for _, path in found[:-KEEP_CHECKPOINTS]:
            for suffix in (".zip", ".replay.pkl", ".state.yaml"):
                path.with_suffix(suffix).unlink(missing_ok=True)


class Curriculum(BaseCallback):
    """Open the next ladder level when the newest level's recent success rate is high."""

    def __init__(self, threshold: float, episodes: int):
        super().__init__()
        self.threshold, self.episodes = threshold, episodes
        self.recent: deque[bool] = deque(maxlen=episodes)
        self.level = 0

    def _on_training_start(self) -> None:
        # Read once: the envs change level only through raise_level below (no per-step IPC).
        self.level = max(int(v) for v in self.training_env.get_attr("level"))

    def _on_step(self) -> bool:
        name = f"Ladder{self.level:02d}"
        for done, info in zip(self.locals["dones"], self.locals["infos"]):
            if done and info.get("scenario") == name:
                self.recent.append(bool(info.get("is_success")))
        if len(self.recent) == self.episodes and np.mean(self.recent) >= self.threshold:
            self.level = max(self.training_env.env_method("raise_level"))
            self.recent.clear()
        self.logger.record("curriculum/level", self.level)
        return True


class SuccessCurve(BaseCallback):
    """The learning curve: every ``every`` steps, the deterministic policy drives each of
    ``scenarios`` once with a fixed seed — the same episodes each time, on the chair as the
    benchmark drives it (no randomisation) — and one row goes to ``path`` (steps, success,
    collision and timeout rates, mean return, wall seconds since training (re)started). An
    episode still driving after ``time_limit`` seconds of simulated time counts as a timeout
    (the scenario's own limit, if earlier, holds too): a policy that stands still would
    otherwise cost the whole limit, minutes of simulation per world."""

    FIELDS = ("steps", "success", "collision", "timeout", "mean_return", "wall_seconds")

    def __init__(
        self,
        scenarios: list[str],
        every: int,
        path: Path,
        settings: dict,
        *,
        time_limit: float = 90.0,
        seed: int = 0,
    ):
        super().__init__()
        self.scenarios, self.every, self.path = list(scenarios), every, path
        self.settings, self.seed, self.time_limit = settings, seed, time_limit
        from trax_gym.rl.envs import new_pool

        self.pool = new_pool()
        self._next = 0
        self._started = 0.0

    def _on_training_start(self) -> None:
        import time

        self._started = time.perf_counter()
        self.path.parent.mkdir(parents=True, exist_ok=True)
        if not self.path.is_file():
            self.path.write_text(",".join(self.FIELDS) + "\n", encoding="utf-8")
        self._next = (self.num_timesteps // self.every + 1) * self.every

    def _on_step(self) -> bool:
        if self.num_timesteps >= self._next:
            self.evaluate()
            self._next += self.every
        return True

    def evaluate(self) -> dict[str, float]:
        import time

        from trax_gym.rl.envs import give_env, take_env

        outcomes, returns = [], []
        for k, name in enumerate(self.scenarios):
            env = take_env(name, self.settings, self.pool)
            obs, _ = env.reset(seed=self.seed + k)
            total, done, info = 0.0, False, {}
            steps = round(self.time_limit / env.unwrapped.dt)  # type: ignore[attr-defined]
            while not done and steps > 0:
                action, _ = self.model.predict(obs, deterministic=True)
                obs, reward, terminated, truncated, info = env.step(action)
                total += float(reward)
                done = terminated or truncated
                steps -= 1
            give_env(name, self.settings, env, self.pool)
            outcomes.append(
                "success"
                if info.get("is_success")
                else "collision"
                if info.get("collision")
                else "timeout"
            )
            returns.append(total)
        n = max(len(outcomes), 1)
        row = {
            "steps": float(self.num_timesteps),
            "success": outcomes.count("success") / n,
            "collision": outcomes.count("collision") / n,
            "timeout": outcomes.count("timeout") / n,
            "mean_return": float(np.mean(returns)) if returns else 0.0,
            "wall_seconds": time.perf_counter() - self._started,
        }
        with self.path.open("a", encoding="utf-8") as fh:
            fh.write(
                ",".join(str(int(row[f])) if f == "steps" else f"{row[f]:.4g}" for f in self.FIELDS)
                + "\n"
            )
        for key in ("success", "collision", "timeout", "mean_return"):
            self.logger.record(f"curve/{key}", row[key])
        return row

    def _on_training_end(self) -> None:
        from trax_gym.rl.envs import drop_pool

        drop_pool(self.pool)


def training_callbacks(
    config: TrainConfig, run_dir: Path, eval_env, *, progress: bool
) -> tuple[CallbackList, Checkpoint]:
    """The callbacks of a run (see trax_gym.rl.train), and its checkpoint writer."""
    ladder = config.ladder
    checkpoint = Checkpoint(
        run_dir / "checkpoints",
        config.checkpoint_freq,
        replay=config.algo == "sac",
        curriculum=ladder,
    )
    cbs: list[BaseCallback] = [
        checkpoint,
        EvalCallback(
            eval_env,
            n_eval_episodes=config.eval_episodes,
            eval_freq=max(config.eval_freq // config.n_envs, 1),
            log_path=str(run_dir / "eval"),
            best_model_save_path=str(run_dir / "eval"),
            deterministic=True,
            verbose=0,
        ),
    ]
    if ladder:
        cbs.append(Curriculum(config.curriculum.threshold, config.curriculum.episodes))
    curve = config.curve()
    if curve:
        settings = {
            "action_low": tuple(config.action_low),
            "action_high": tuple(config.action_high),
            "observation": config.observation,
            "randomise": None,
        }
        path = run_dir / "eval" / "curve.csv"
        cbs.append(
            SuccessCurve(
                curve, config.curve_freq, path, settings, time_limit=config.curve_time_limit
            )
        )
    if progress:
        cbs.append(ProgressBar(config.total_timesteps))
    return CallbackList(cbs), checkpoint
