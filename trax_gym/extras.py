"""The optional extras, what each enables, and the versions a record is written with.

The core install (``pip install trax-gym``) simulates, benchmarks the scripted agents, calibrates
and identifies, serves the simulator over Player and drives the real chair. Everything else is an
extra, and a feature that needs a missing one raises :class:`MissingExtra`, which the command line
prints as one line with the install command (exit 2), never as a traceback::

    >>> from trax_gym.extras import EXTRAS
    >>> sorted(EXTRAS)
    ['cluster', 'formats', 'render', 'rl']
"""

from __future__ import annotations

import importlib.metadata
import importlib.util
import platform
from dataclasses import dataclass


@dataclass(frozen=True)
class Extra:
    """One optional extra of the package."""

    name: str
    modules: tuple[str, ...]
    """Import names that must be importable for the extra to count as installed."""
    enables: str
    """What it adds, in a few words (the README's table says the same)."""


EXTRAS: dict[str, Extra] = {
    e.name: e
    for e in (
        Extra(
            "rl",
            ("torch", "stable_baselines3"),
            "trax-gym train, the shipped ppo/sac agents, policy:DIR agents",
        ),
        Extra(
            "formats",
            ("mcap", "mcap_protobuf", "foxglove_schemas_protobuf", "rosbags"),
            "trax-gym export --to mcap (Foxglove), trax-gym import of ROS 1 / ROS 2 bags",
        ),
        Extra(
            "render",
            ("matplotlib",),
            "plots (calibration fits, ladder plot), the pygame window, video recording",
        ),
        Extra(
            "cluster",
            ("ray",),
            "--executor ray: benchmark episodes and training runs on a local or remote Ray cluster",
        ),
    )
}

CORE_DISTRIBUTIONS = ("numpy", "gymnasium", "pymunk", "numba", "scipy", "pyyaml", "pillow")
"""Distributions whose versions every record carries, beside the package's own."""
OPTIONAL_DISTRIBUTIONS = (
    "torch",
    "stable-baselines3",
    "matplotlib",
    "pygame",
    "mcap",
    "rosbags",
    "ray",
)


class MissingExtra(ImportError):
    """A feature was asked for whose extra is not installed; the message says how to get it."""

    def __init__(self, extra: str, feature: str, missing: str):
        self.extra = extra
        self.feature = feature
        self.missing = missing
        super().__init__(
            f"{feature} needs the {extra!r} extra ({missing} is not installed): "
            f"pip install 'trax-gym[{extra}]'"
        )


def missing_module(extra: str) -> str | None:
    """The first module of ``extra`` that is not installed, or None when all are (found, not
    imported: asking costs nothing even for torch)."""
    for module in EXTRAS[extra].modules:
        if importlib.util.find_spec(module) is None:
            return module
    return None


def require(extra: str, feature: str) -> None:
    """Raise :class:`MissingExtra` for ``feature`` unless ``extra`` is installed."""
    module = missing_module(extra)
    if module is not None:
        raise MissingExtra(extra, feature, module)


def installed(extra: str) -> bool:
    """Whether every module of ``extra`` is installed."""
    return missing_module(extra) is None


def _version(distribution: str) -> str | None:
    try:
        return importlib.metadata.version(distribution)
    except importlib.metadata.PackageNotFoundError:
        return None


def versions(optional: bool = True) -> dict[str, str]:
    """The package's version, Python's and the key dependencies' (from the installed metadata,
    without importing them), for every record and run card the tools write. Optional ones that
    are absent are left out."""
    from trax_gym import __version__

    found = {"trax_gym": __version__, "python": platform.python_version()}
    for dist in CORE_DISTRIBUTIONS + (OPTIONAL_DISTRIBUTIONS if optional else ()):
        v = _version(dist)
        if v is not None:
            found[dist] = v
    return found


def version_report() -> str:
    """What ``trax-gym --version`` prints: the package, then each dependency and extra."""
    found = versions()
    lines = [f"trax-gym {found['trax_gym']} (Python {found['python']}, {platform.platform()})"]
    for dist in CORE_DISTRIBUTIONS:
        lines.append(f"  {dist:18s} {found.get(dist, 'MISSING (broken install)')}")
    for dist in OPTIONAL_DISTRIBUTIONS:
        lines.append(f"  {dist:18s} {found.get(dist, 'not installed')}")
    for extra in EXTRAS.values():
        state = "installed" if installed(extra.name) else f"not installed (trax-gym[{extra.name}])"
        lines.append(f"  extra {extra.name:12s} {state}: {extra.enables}")
    return "\n".join(lines)
