"""A fixed-rate loop on a monotonic clock: :class:`RateLoop`, and :class:`PacedChair` over it.

Deadlines are absolute (``start + k · period``), so sleeping late once never shifts the later
iterations (no drift). An iteration that arrives at its deadline late by more than
``late_tolerance`` has missed it: the loop skips to the next deadline still ahead, counting each
deadline it skipped, and never runs iterations back to back to catch up (no burst). An iteration
that arrives within the tolerance runs at once. The lateness of every iteration (wake-up time
minus its deadline, ≥ 0) is kept for the timing report: median, p95, max.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from trax_gym.chair.base import Chair, SensorFrame


class RateLoop:
    """Paces iterations every ``period`` seconds; ``clock`` and ``sleep`` are injectable.

    ``late_tolerance`` [s] (default a quarter period): how late an iteration may arrive and
    still run at its deadline instead of skipping to the next.

    >>> loop = RateLoop(0.1)
    >>> loop.start()
    >>> loop.wait()       # returns at start + 0.1 s
    """

    def __init__(
        self,
        period: float,
        clock: Callable[[], float] = time.monotonic,
        sleep: Callable[[float], object] = time.sleep,
        *,
        late_tolerance: float | None = None,
    ):
        if not (math.isfinite(period) and period > 0):
            raise ValueError(f"RateLoop period must be a positive number of seconds (got {period})")
        self.period = float(period)
        self.clock, self.sleep = clock, sleep
        self.late_tolerance = 0.25 * self.period if late_tolerance is None else late_tolerance
        if not self.late_tolerance >= 0:
            raise ValueError("late_tolerance must be >= 0")
        self._deadline: float | None = None
        self.lateness: list[float] = []
        self.missed = 0
        self.iterations = 0

    def start(self) -> None:
        """Base the deadlines on now: the next :meth:`wait` returns one period from now.

        Calling it again re-bases them (after a pause, e.g. an operator's prompt) and keeps the
        statistics; :meth:`reset_stats` clears those."""
        self._deadline = self.clock() + self.period

    def reset_stats(self) -> None:
        self.lateness.clear()
        self.missed = 0
        self.iterations = 0

    @property
    def next_deadline(self) -> float | None:
        return self._deadline

    def wait(self) -> float:
        """Sleep until the next deadline (or the next one ahead, if this one is missed); return
        the deadline the iteration runs for. Starts the loop if :meth:`start` was not called."""
        if self._deadline is None:
            self.start()
        assert self._deadline is not None
        deadline = self._deadline
        now = self.clock()
        if now > deadline + self.late_tolerance:
            skipped = math.floor((now - deadline) / self.period) + 1
            self.missed += skipped
            deadline += skipped * self.period
        remaining = deadline - now
        if remaining > 0:
            self.sleep(remaining)
        woke = self.clock()
        self.lateness.append(max(0.0, woke - deadline))
        self.iterations += 1
        self._deadline = deadline + self.period
        return deadline

    def summary(self) -> dict[str, Any]:
        """Timing report: iterations, missed deadlines, lateness median/p95/max [ms]."""
        late = np.asarray(self.lateness, dtype=float) * 1e3
        stats = (
            {
                "lateness_median_ms": float(np.median(late)),
                "lateness_p95_ms": float(np.percentile(late, 95)),
                "lateness_max_ms": float(late.max()),
            }
            if late.size
            else {"lateness_median_ms": 0.0, "lateness_p95_ms": 0.0, "lateness_max_ms": 0.0}
        )
        return {
            "period_s": self.period,
            "iterations": self.iterations,
            "missed_deadlines": self.missed,
            **stats,
        }

    def report(self) -> str:
        """The summary as one line of text."""
        s = self.summary()
        return (
            f"loop {1 / s['period_s']:g} Hz: {s['iterations']} iterations, "
            f"{s['missed_deadlines']} missed deadlines; lateness median "
            f"{s['lateness_median_ms']:.2f} ms, p95 {s['lateness_p95_ms']:.2f} ms, "
            f"max {s['lateness_max_ms']:.2f} ms"
        )


class PacedChair(Chair):
    """A chair whose frames come on a :class:`RateLoop`'s deadlines.

    :meth:`reset` starts the loop; :meth:`step` and :meth:`advance` first wait for the next
    deadline, then call the inner chair (``step`` applies the command only after the wait, so
    it goes out at the deadline, fresh for the safety layer's watchdog).
    """

    def __init__(self, chair: Chair, loop: RateLoop | None = None):
        self.chair = chair
        self.loop = loop or RateLoop(chair.control_period)

    @property
    def control_period(self) -> float:
        return self.chair.control_period

    def reset(self, *, seed: int | None = None, pose=None) -> SensorFrame:
        frame = self.chair.reset(seed=seed, pose=pose)
        self.loop.start()
        return frame

    def apply_controls(self, u1: float, u2: float) -> None:
        self.chair.apply_controls(u1, u2)

    def advance(self) -> SensorFrame:
        self.loop.wait()
        return self.chair.advance()

    def step(self, u1: float, u2: float) -> SensorFrame:
        self.loop.wait()
        self.chair.apply_controls(u1, u2)
        return self.chair.advance()

    def close(self) -> None:
        self.chair.close()
