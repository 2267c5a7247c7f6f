"""The hardware side: backends that drive the real chair with the simulator's step API.

Layers, outside in (docs/hardware.md): agent → :class:`~trax_gym.envs.TraxEnv` → paced loop
(:mod:`trax_gym.hardware.loop`) → :class:`~trax_gym.hardware.safety.SafeChair` → Player client
(:mod:`trax_gym.hardware.player`) → Player server → chair.
"""
