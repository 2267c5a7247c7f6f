"""The benchmark's metrics: one pure function each, with its formula.

Per episode: :func:`path_length`, :func:`rms`, :func:`max_abs`, :func:`u2_smoothness`,
:func:`optimal_time`, :func:`barn_score`. Over episodes: :func:`iqm` and
:func:`bootstrap_ci`; between two runs' paired episodes: :func:`paired_bootstrap_ci`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

REFERENCE_SPEED = 0.30
"""The chair's steady speed at u1 = 0.15, the thesis's indoor speed (§4.3) [m/s]: the default
of :func:`optimal_time` alone. The benchmark takes OT at :func:`reference_speed` instead (as
BARN takes it at its robot's top speed), so that faster agents score higher."""


def path_length(trace) -> float:
    """Σ_k ‖p_{k+1} − p_k‖ [m] of a trace [n, 2]."""
    p = np.asarray(trace, dtype=float).reshape(-1, 2)
    return float(np.hypot(*np.diff(p, axis=0).T).sum()) if len(p) > 1 else 0.0


def rms(values) -> float:
    """√(mean(v²)); 0 for no values (e.g. the RMS cross-track error Δl [m])."""
    v = np.asarray(values, dtype=float)
    return float(np.sqrt(np.mean(v**2))) if v.size else 0.0


def max_abs(values) -> float:
    """max |v|; 0 for no values (e.g. the largest cross-track error [m])."""
    v = np.asarray(values, dtype=float)
    return float(np.abs(v).max()) if v.size else 0.0


def u2_smoothness(u2, dt: float) -> float:
    """RMS rate of the steering signal, √(mean((Δu2/dt)²)) [1/s]; 0 when it never changes.

    Lower is smoother: the thesis changes u2 only every so often because the wheels lag (§5.3).
    """
    u = np.asarray(u2, dtype=float)
    return rms(np.diff(u) / dt) if u.size > 1 else 0.0


def optimal_time(length: float, speed: float = REFERENCE_SPEED) -> float:
    """OT = path length / reference speed [s]."""
    return length / speed


def reference_speed(profile, u1_max: float) -> float:
    """The benchmark's reference speed of OT [m/s]: the steady speed (4.2) of ``profile`` at
    the largest u1 the action bounds allow, ``u1_max`` (the top speed an agent may command;
    2.78 m/s for the trax profile, whose speed saturates at u1 = 0.29)."""
    return float(profile.speed.steady_speed(float(u1_max)))


def barn_score(success: bool, actual_time: float, opt_time: float) -> float:
    """The BARN challenge's score: success · OT / clip(AT, 2·OT, 8·OT), in [0, 0.5].

    AT is the time the agent took, OT the optimal time: finishing in 2·OT or less scores 0.5,
    in 8·OT or more 0.125, failing 0.
    """
    if not success:
        return 0.0
    return opt_time / float(np.clip(actual_time, 2.0 * opt_time, 8.0 * opt_time))


def iqm(values: Sequence[float] | np.ndarray, axis: int = -1) -> float | np.ndarray:
    """Interquartile mean: the mean of the values between the 25th and 75th percentile
    (inclusive, by rank: the middle half after dropping the lowest and highest quarters).

    Along ``axis`` of an array (one IQM per row of a 2-D array with ``axis=1``); NaN for none.
    """
    v = np.sort(np.asarray(values, dtype=float), axis=axis)
    size = v.shape[axis] if v.ndim else 0
    if size == 0:
        return float("nan") if v.ndim <= 1 else np.full(np.delete(v.shape, axis), np.nan)
    cut = int(np.floor(0.25 * size))
    middle = np.take(v, np.arange(cut, size - cut), axis=axis) if size - 2 * cut > 0 else v
    out = middle.mean(axis=axis)
    return float(out) if np.ndim(out) == 0 else out


def bootstrap_ci(
    values: Sequence[float] | np.ndarray,
    statistic: Callable[..., Any] = iqm,
    *,
    n: int = 2000,
    level: float = 0.95,
    seed: int = 0,
) -> tuple[float, float]:
    """Percentile bootstrap confidence interval of ``statistic`` over ``values``: resample with
    replacement ``n`` times, take the (1 − level)/2 and (1 + level)/2 quantiles. Seeded.

    ``statistic(samples, axis=1)`` gets all ``n`` resamples at once, one per row (as
    :func:`iqm` and ``np.mean`` take them)."""
    v = np.asarray(values, dtype=float)
    if v.size == 0:
        return float("nan"), float("nan")
    rng = np.random.default_rng(seed)
    stats = np.asarray(statistic(v[rng.integers(0, v.size, (n, v.size))], axis=1))
    lo, hi = np.quantile(stats, [(1 - level) / 2, (1 + level) / 2])
    return float(lo), float(hi)


def paired_bootstrap_ci(
    a: Sequence[float] | np.ndarray,
    b: Sequence[float] | np.ndarray,
    statistic: Callable[..., Any] = iqm,
    *,
    n: int = 2000,
    level: float = 0.95,
    seed: int = 0,
) -> tuple[float, float]:
    """Percentile bootstrap interval of statistic(b) − statistic(a) over paired values: the
    pairs (a_i, b_i) — one episode's identity in two runs — are resampled together ``n`` times,
    so what the two runs share (the scenario, the seed's obstacles) cancels. Seeded; NaN for
    no pairs. ``statistic(samples, axis=1)`` as for :func:`bootstrap_ci`."""
    x, y = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if x.shape != y.shape:
        raise ValueError(f"paired values must have one shape, got {x.shape} and {y.shape}")
    if x.size == 0:
        return float("nan"), float("nan")
    rng = np.random.default_rng(seed)
    pick = rng.integers(0, x.size, (n, x.size))
    diffs = np.asarray(statistic(y[pick], axis=1)) - np.asarray(statistic(x[pick], axis=1))
    lo, hi = np.quantile(diffs, [(1 - level) / 2, (1 + level) / 2])
    return float(lo), float(hi)
