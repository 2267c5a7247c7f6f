"""Configuration at the edges: YAML files ↔ frozen dataclasses, with errors that say where.

Every data file of the project (vehicle profiles, map_server maps, paths, scenarios) is read by
:func:`load_yaml` and turned into typed, frozen dataclasses by :func:`from_mapping`, which rejects
unknown keys (with a "did you mean"), reports missing ones, converts lists to tuples and recurses
into nested dataclasses. Dataclasses validate themselves in ``__post_init__`` with :func:`check`;
the loader prefixes the field path and the file to whatever they raise, so the user reads e.g.::

    profiles/mine.yaml: field 'steering.slew_rate': must be > 0 (got -1.0)

Nothing here changes any state: a bad file raises before an object exists.

Input limits (see ``docs/input_limits.md``) are checked before any work is done: a YAML file
larger than :data:`MAX_YAML_BYTES` is refused unread, and YAML aliases (``*name``) are refused as
soon as the loader meets one, so an alias bomb ("billion laughs") costs nothing. The loader is
PyYAML's C loader where libyaml is available, with YAML 1.2 floats (``1e-9``, ``1.0e9``).
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import re
import types
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any, TypeVar

import yaml

T = TypeVar("T")

MAX_YAML_BYTES = 1024 * 1024
"""Largest YAML data file read [bytes]: 1 MiB holds a route of 10,000 checkpoints (~250 kB) four
times over and parses in about a second (benchmarks/hostile_input.py)."""


class ConfigError(ValueError):
    """Bad input: names the file (if any), the dotted field path and the offending value."""

    def __init__(self, problem: str, *, field: str = "", value: Any = None, source: str = ""):
        self.problem = problem
        self.field = field
        self.value = value
        self.source = str(source) if source else ""
        super().__init__(self._message())

    def _message(self) -> str:
        parts = []
        if self.source:
            parts.append(f"{self.source}:")
        if self.field:
            parts.append(f"field '{self.field}':")
        parts.append(self.problem)
        text = " ".join(parts)
        if self.value is not None:
            text += f" (got {self.value!r})"
        return text

    def located(self, *, source: str | Path = "", prefix: str = "") -> ConfigError:
        """The same error with a file and/or an outer field path added.

        An error that already names its file keeps it (and its field path): a fault inside a map,
        profile or route file is reported against that file, not the scenario that refers to it.
        """
        if self.source:
            return self
        field = ".".join(p for p in (prefix, self.field) if p)
        return ConfigError(self.problem, field=field, value=self.value, source=str(source))


def check(condition: bool, field: str, value: Any, problem: str) -> None:
    """Raise :class:`ConfigError` for ``field`` unless ``condition`` holds."""
    if not condition:
        raise ConfigError(problem, field=field, value=value)


def check_finite(field: str, value: float, *, positive: bool = False, nonneg: bool = False) -> None:
    """Common numeric checks for a scalar field."""
    check(
        isinstance(value, (int, float)) and not isinstance(value, bool),
        field,
        value,
        "must be a number",
    )
    check(math.isfinite(value), field, value, "must be finite")
    if positive:
        check(value > 0, field, value, "must be > 0")
    if nonneg:
        check(value >= 0, field, value, "must be >= 0")


_BaseLoader: Any = getattr(yaml, "CSafeLoader", yaml.SafeLoader)

_FLOAT_1_2 = re.compile(
    r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
    |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
    |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
    |[-+]?\.(?:inf|Inf|INF)
    |\.(?:nan|NaN|NAN))$""",
    re.X,
)
"""YAML 1.2 floats: PyYAML's YAML 1.1 rule needs a dot and a signed exponent, so it reads
``1e-9`` and ``1.0e9`` as strings."""


class DataLoader(_BaseLoader):  # type: ignore[misc,valid-type]
    """Safe YAML loading of data files: YAML 1.2 floats, and no aliases (a repeated node)."""

    def construct_object(self, node: Any, deep: bool = False) -> Any:
        if node in self.constructed_objects:
            mark = node.start_mark
            raise yaml.constructor.ConstructorError(
                None, None, "aliases (*name) and merge keys (<<) are not allowed", mark
            )
        return super().construct_object(node, deep=deep)


# Resolvers are looked up per first character; the float rule goes first for every digit.
DataLoader.yaml_implicit_resolvers = {
    k: list(v) for k, v in _BaseLoader.yaml_implicit_resolvers.items()
}
for _first in "-+.0123456789":
    DataLoader.yaml_implicit_resolvers.setdefault(_first, []).insert(
        0, ("tag:yaml.org,2002:float", _FLOAT_1_2)
    )


def parse_yaml(text: str, source: str | Path = "") -> Any:
    """Parse YAML text with :class:`DataLoader`; bad syntax or an alias gives a ConfigError."""
    try:
        return yaml.load(text, Loader=DataLoader)  # a SafeLoader: no arbitrary objects
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = " ".join(str(exc.problem or exc.context).split())
        raise ConfigError(f"not valid YAML{where}: {problem}", source=str(source)) from None
    except (yaml.YAMLError, ValueError, TypeError, OverflowError) as exc:
        # e.g. a reader error, or a timestamp such as 2001-02-30 that the constructor rejects
        problem = " ".join(str(exc).split())
        raise ConfigError(f"not valid YAML: {problem}", source=str(source)) from None
    except RecursionError:
        raise ConfigError("not valid YAML: nested too deeply", source=str(source)) from None


def read_text(path: str | Path, *, limit: int = MAX_YAML_BYTES, what: str = "file") -> str:
    """A UTF-8 text file, refused if missing, larger than ``limit`` bytes or not UTF-8."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{what} not found", source=str(path))
    size = path.stat().st_size
    if size > limit:
        raise ConfigError(
            f"file is {size} bytes, over the limit of {limit} bytes for a {what}",
            source=str(path),
        )
    try:
        return path.read_bytes().decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(
            f"not UTF-8 text (byte 0x{exc.object[exc.start]:02x} at offset {exc.start})",
            source=str(path),
        ) from None


def load_yaml(path: str | Path) -> dict[str, Any]:
    """Read a YAML mapping; a missing, oversized or non-UTF-8 file, bad syntax, an alias or a
    non-mapping gives a ConfigError naming the file."""
    data = parse_yaml(read_text(path), source=path)
    if not isinstance(data, dict):
        raise ConfigError("top level must be a mapping of keys to values", source=str(path))
    return data


class _DataDumper(yaml.SafeDumper):
    """Safe YAML writing without anchors and aliases (which :class:`DataLoader` refuses)."""

    def ignore_aliases(self, data: Any) -> bool:
        return True


def save_yaml(data: Mapping[str, Any], path: str | Path, *, header: str = "") -> None:
    """Write a mapping as YAML (keys in the dataclass's field order), repeated values spelled
    out rather than aliased."""
    text = yaml.dump(dict(data), Dumper=_DataDumper, sort_keys=False, default_flow_style=None)
    if header:
        text = "".join(f"# {line}\n" for line in header.splitlines()) + text
    Path(path).write_text(text, encoding="utf-8")


def reject_unknown(keys: typing.Iterable[str], known: typing.Collection[str], where: str) -> None:
    """Raise for the first key not in ``known``, with the closest known key as a suggestion."""
    for key in keys:
        if key not in known:
            close = difflib.get_close_matches(str(key), list(known), n=1)
            hint = f"; did you mean '{close[0]}'?" if close else f"; known keys: {sorted(known)}"
            field = f"{where}.{key}" if where else str(key)
            raise ConfigError(f"unknown key{hint}", field=field)


def from_mapping(cls: type[T], data: Any, *, source: str | Path = "", where: str = "") -> T:
    """Build dataclass ``cls`` from a mapping, recursing into nested dataclass fields.

    Unknown keys are rejected, missing keys without a default are reported, lists become tuples
    where the field is a tuple, ints become floats where the field is a float. Errors raised by the
    dataclasses' own validation are re-raised with the field path and ``source`` added.
    """
    try:
        return _build(cls, data, where)
    except ConfigError as exc:
        raise exc.located(source=source) from None


def _build(cls: Any, data: Any, where: str) -> Any:
    if not isinstance(data, Mapping):
        raise ConfigError("must be a mapping", field=where, value=data)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    reject_unknown(data.keys(), fields.keys(), where)
    hints = typing.get_type_hints(cls)
    kwargs = {}
    for name, f in fields.items():
        path = f"{where}.{name}" if where else name
        if name not in data:
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                raise ConfigError("missing required key", field=path)
            continue
        kwargs[name] = _convert(hints[name], data[name], path)
    try:
        return cls(**kwargs)
    except ConfigError as exc:
        raise exc.located(prefix=where) from None


def _convert(tp: Any, value: Any, path: str) -> Any:
    origin = typing.get_origin(tp)
    if dataclasses.is_dataclass(tp):
        return _build(tp, value, path)
    if origin in (typing.Union, types.UnionType):
        args = typing.get_args(tp)
        if value is None and type(None) in args:
            return None
        for arg in args:
            if arg is type(None):
                continue
            try:
                return _convert(arg, value, path)
            except ConfigError:
                continue
        raise ConfigError(f"does not match {tp}", field=path, value=value)
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise ConfigError("must be a list", field=path, value=value)
        args = typing.get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(args[0], v, f"{path}[{i}]") for i, v in enumerate(value))
        if len(args) != len(value):
            raise ConfigError(f"must have {len(args)} entries", field=path, value=value)
        return tuple(_convert(a, v, f"{path}[{i}]") for i, (a, v) in enumerate(zip(args, value)))
    if origin is typing.Literal:
        if value not in typing.get_args(tp):
            raise ConfigError(
                f"must be one of {list(typing.get_args(tp))}", field=path, value=value
            )
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError("must be a number", field=path, value=value)
        return float(value)
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError("must be an integer", field=path, value=value)
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError("must be true or false", field=path, value=value)
        return value
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError("must be a string", field=path, value=value)
        return value
    return value


def omitted(f: dataclasses.Field, obj: Any) -> bool:
    """Whether field ``f`` of ``obj`` is left out of its written form and its identity: a field
    marked ``omit_when_default`` in its metadata that holds its default (a field added later, so
    that files and scenario identities from before it stay as they were)."""
    return bool(f.metadata.get("omit_when_default")) and getattr(obj, f.name) == f.default


def to_mapping(obj: Any, *, complete: bool = False) -> Any:
    """A dataclass (tree) as plain YAML-ready data: tuples become lists, floats stay floats.
    Fields :func:`omitted` at their default are left out unless ``complete`` (as
    :func:`merge` needs them, to accept an override of one)."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {
            f.name: to_mapping(getattr(obj, f.name), complete=complete)
            for f in dataclasses.fields(obj)
            if f.init and (complete or not omitted(f, obj))
        }
    if isinstance(obj, (tuple, list)):
        return [to_mapping(v, complete=complete) for v in obj]
    return obj


def merge(base: Mapping[str, Any], override: Mapping[str, Any], where: str = "") -> dict[str, Any]:
    """Deep-merge ``override`` into ``base``; keys of ``override`` must exist in ``base``."""
    reject_unknown(override.keys(), base.keys(), where)
    out = dict(base)
    for key, value in override.items():
        path = f"{where}.{key}" if where else key
        if isinstance(value, Mapping) and isinstance(base[key], Mapping):
            out[key] = merge(base[key], value, path)
        else:
            out[key] = value
    return out
