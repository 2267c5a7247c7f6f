"""The hardware adapter: the same step API on the real chair, over Player, behind a safety layer.

Layers, outside in (docs/hardware.md): agent → :class:`~trax_gym.envs.TraxEnv` → paced loop
(:mod:`trax_gym.hardware.loop`) → :class:`~trax_gym.hardware.safety.SafeChair` → Player client
→ Player server → chair.
"""
