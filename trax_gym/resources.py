"""Where the shipped data lives: ``maps/``, ``envs/``, ``baselines/``.

In a checkout (or an editable install) they are the folders at the top of the repository; a
built wheel carries them inside the package as ``trax_gym/_data/<name>`` (see pyproject.toml).
"""

from __future__ import annotations

from pathlib import Path

_PACKAGE = Path(__file__).resolve().parent


def data_dir(name: str) -> Path:
    """The folder of shipped data called ``name`` (``maps``, ``envs`` or ``baselines``)."""
    for candidate in (_PACKAGE / "_data" / name, _PACKAGE.parent / name):
        if candidate.is_dir():
            return candidate
    raise FileNotFoundError(f"shipped data folder '{name}' not found beside {_PACKAGE}")


def shipped_map(name: str) -> Path:
    """Path of a shipped map's YAML file by name (without ``.yaml``)."""
    path = data_dir("maps") / f"{name}.yaml"
    if not path.is_file():
        known = sorted(p.stem for p in data_dir("maps").glob("*.yaml"))
        raise FileNotFoundError(f"no shipped map '{name}'; shipped maps: {known}")
    return path
