"""How the chair's control signals (u1, u2) travel in Player position2d commands: a setting.

How the Trax's own Player driver mapped u1/u2 onto position2d is not known (PLAYER_PROTOCOL.md
"position2d"), so the mapping is a documented, calibratable setting, the same on both ends
(:class:`~trax_gym.hardware.player.client.PlayerChair` encodes, the simulator's
:class:`~trax_gym.hardware.player.server.PlayerServer` decodes):

- mode ``car``: CMD_CAR with velocity = u1_scale · u1 + u1_offset, angle = u2_scale · u2 +
  u2_offset;
- mode ``vel``: CMD_VEL with vx = u1_scale · u1 + u1_offset, ω = u2_scale · u2 + u2_offset (vy 0,
  state 1).

The default, :data:`RAW`, is ``car`` with scale 1 and offset 0: the raw u1 and u2 in the CMD_CAR
fields ("raw"). A calibrated mapping (u1 → m/s, u2 → rad) is a YAML mapping of these fields::

    mode: car
    u1_scale: 1.9      # [m/s per unit u1]
    u1_offset: 0.0     # [m/s]
    u2_scale: 4.0      # [rad per unit u2]
    u2_offset: 0.0     # [rad]

Keep ``u1_offset`` at 0: a negative one (say, to mimic the speed model's dead zone below
u1 = 0.10) would send every u1 = 0 — every disarmed period — as reversing, and the hardware env
refuses such an encoding (:func:`trax_gym.hardware.env.check_encoding`).

The neutral command (:meth:`CommandEncoding.neutral`) is the wire's zero — zero speed, straight
ahead — whatever the offsets: a stop must never depend on a calibration.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from trax_gym.config import ConfigError, check, check_finite, from_mapping, load_yaml, to_mapping
from trax_gym.hardware.player.codec import (
    POSITION2D_CMD_CAR,
    POSITION2D_CMD_VEL,
    Generation,
    Position2dCmdCar,
    Position2dCmdVel,
    ProtocolError,
)


@dataclass(frozen=True)
class CommandEncoding:
    """The (u1, u2) ↔ position2d command mapping (see the module docstring)."""

    mode: Literal["car", "vel"] = "car"
    """``car``: CMD_CAR (velocity, angle); ``vel``: CMD_VEL (vx, ω)."""
    u1_scale: float = 1.0
    """Command units per unit u1 (m/s in a calibrated mapping; 1 raw)."""
    u1_offset: float = 0.0
    """Command at u1 = 0 (m/s in a calibrated mapping; 0 raw)."""
    u2_scale: float = 1.0
    """Command units per unit u2 (rad or rad/s in a calibrated mapping; 1 raw)."""
    u2_offset: float = 0.0
    """Command at u2 = 0 (rad or rad/s; 0 raw)."""

    def __post_init__(self) -> None:
        check(self.mode in ("car", "vel"), "mode", self.mode, "must be 'car' or 'vel'")
        for name in ("u1_scale", "u1_offset", "u2_scale", "u2_offset"):
            check_finite(name, getattr(self, name))
        for name in ("u1_scale", "u2_scale"):
            check(getattr(self, name) != 0, name, getattr(self, name), "must not be 0")

    @property
    def subtype(self) -> int:
        """The position2d CMD subtype this encoding sends."""
        return POSITION2D_CMD_CAR if self.mode == "car" else POSITION2D_CMD_VEL

    def fields(self, u1: float, u2: float) -> tuple[float, float]:
        """The two command fields (velocity or vx, angle or ω) for (u1, u2)."""
        return self.u1_scale * u1 + self.u1_offset, self.u2_scale * u2 + self.u2_offset

    def encode(self, u1: float, u2: float, gen: Generation) -> tuple[int, bytes]:
        """(CMD subtype, payload) for (u1, u2); ProtocolError for a non-finite result (nothing
        non-finite ever goes on the wire)."""
        a, b = self.fields(u1, u2)
        if not (math.isfinite(a) and math.isfinite(b)):
            raise ProtocolError(f"command ({u1!r}, {u2!r}) encodes to non-finite ({a}, {b})")
        return self._payload(a, b, gen)

    def neutral(self, gen: Generation) -> tuple[int, bytes]:
        """(CMD subtype, payload) of the neutral command: zero speed, straight, on the wire."""
        return self._payload(0.0, 0.0, gen)

    def _payload(self, a: float, b: float, gen: Generation) -> tuple[int, bytes]:
        if self.mode == "car":
            return POSITION2D_CMD_CAR, Position2dCmdCar(a, b).pack(gen)
        return POSITION2D_CMD_VEL, Position2dCmdVel((a, 0.0, b), 1).pack(gen)

    def decode(self, subtype: int, payload: bytes, gen: Generation) -> tuple[float, float]:
        """(u1, u2) from a position2d CMD; ProtocolError for the other mode's command or a
        malformed payload."""
        if subtype != self.subtype:
            got = {POSITION2D_CMD_CAR: "CMD_CAR", POSITION2D_CMD_VEL: "CMD_VEL"}.get(
                subtype, f"CMD subtype {subtype}"
            )
            want = "CMD_CAR" if self.mode == "car" else "CMD_VEL"
            raise ProtocolError(
                f"position2d: the command encoding (mode {self.mode!r}) expects {want}, got {got}"
            )
        if self.mode == "car":
            car = Position2dCmdCar.unpack(payload, gen)
            a, b = car.velocity, car.angle
        else:
            vel = Position2dCmdVel.unpack(payload, gen)
            a, b = vel.vel[0], vel.vel[2]
        return (a - self.u1_offset) / self.u1_scale, (b - self.u2_offset) / self.u2_scale

    # -- YAML -------------------------------------------------------------------------------------

    @classmethod
    def from_mapping(cls, data: Any, *, source: str | Path = "") -> CommandEncoding:
        """From a mapping of the fields; ConfigError naming the field for a bad one."""
        return from_mapping(cls, data, source=source)

    def to_mapping(self) -> dict[str, Any]:
        return to_mapping(self)

    @classmethod
    def from_yaml(cls, path: str | Path) -> CommandEncoding:
        return cls.from_mapping(load_yaml(path), source=str(path))


RAW = CommandEncoding()
"""The default: raw u1 and u2 in the CMD_CAR velocity and angle fields."""

__all__ = ["RAW", "CommandEncoding", "ConfigError"]
