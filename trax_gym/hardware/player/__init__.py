"""The Player network protocol: the real chair as a :class:`~trax_gym.chair.Chair`, and the
simulator as a Player robot.

The thesis's chair runs a Player server on its PC/104 (``PLAYER_PROTOCOL.md``: TCP, XDR
messages, two generations — 2.0.x with floats, 3.x with doubles). The layers, bottom up:

- :mod:`~trax_gym.hardware.player.codec` — pure bytes ↔ frozen dataclasses with ``struct``:
  header, position2d state and commands, laser scan, the player:0 requests, SYNCH, the banner
  and :func:`detect_generation`, and :class:`MessageReader`, the stream framer both ends use.
  Anything malformed is a :class:`ProtocolError`. Tested byte for byte against Player's own
  packers.
- :mod:`~trax_gym.hardware.player.encoding` — :class:`CommandEncoding`, the documented setting of
  how (u1, u2) travel in CMD_CAR or CMD_VEL (the chair driver's own mapping is unknown); default
  :data:`RAW`.
- :mod:`~trax_gym.hardware.player.client` — :class:`PlayerChair`, the hardware backend: connect,
  subscribe, PULL with a replace rule, odometry mapped onto the scenario's frame, thread-safe
  commands and per-device receipt times for a safety layer, :class:`PlayerError` for every link
  failure. No pacing and no safety logic: those live above it.
- :mod:`~trax_gym.hardware.player.server` — :class:`PlayerServer`, a
  :class:`~trax_gym.chair.SimChair` served as position2d:0 + laser:0 by the real server's rules
  (lockstep or realtime clock), with fault injection; ``trax-gym player-server``
  (:mod:`~trax_gym.hardware.player.cli`).

    >>> from trax_gym.hardware.player import PlayerChair, PlayerServer
    >>> with PlayerServer("DoorToCorridor", port=0, generation=2) as server:
    ...     url = f"player://127.0.0.1:{server.port}"
    ...     with PlayerChair.from_url(url, "DoorToCorridor") as chair:
    ...         frame = chair.reset()
    ...         frame = chair.step(0.2, 0.0)
    >>> round(frame.time, 3)
    0.1

The chair still needs its own driver's command watchdog and a hardware emergency stop: nothing
on this side of the network can replace them.
"""

from trax_gym.hardware.player.client import BackendURL, PlayerChair, PlayerError, parse_backend_url
from trax_gym.hardware.player.codec import Generation, ProtocolError, detect_generation
from trax_gym.hardware.player.encoding import RAW, CommandEncoding
from trax_gym.hardware.player.server import PlayerServer, ServerFaults

__all__ = [
    "RAW",
    "BackendURL",
    "CommandEncoding",
    "Generation",
    "PlayerChair",
    "PlayerError",
    "PlayerServer",
    "ProtocolError",
    "ServerFaults",
    "detect_generation",
    "parse_backend_url",
]
