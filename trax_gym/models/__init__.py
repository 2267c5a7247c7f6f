"""The chair's models, each one vectorised implementation cited by its thesis equation.

Every model is a compiled scalar core (``numba.njit``) wrapped as a NumPy ufunc or gufunc, so it
broadcasts over any leading batch axes: the simulator steps a batch of one from compiled code,
the planner rolls thousands of candidates through the very same function.

- :mod:`.speed` — speed model, eqs. (4.1)–(4.2)
- :mod:`.steering` — steering model, eqs. (4.4)–(4.6), and its inverse
- :mod:`.kinematics` — tricycle step (2.15)–(2.16) and odometry (2.1)–(2.9), one exact-arc update
- :mod:`.controller` — the unknown Permobil controller between (u1, u2) and the wheels
"""

from trax_gym.models.kinematics import (
    arc_step,
    odometry_step,
    tricycle_step,
    wheel_travel,
)
from trax_gym.models.speed import SpeedModel
from trax_gym.models.steering import SteeringModel, TansigSide

__all__ = [
    "SpeedModel",
    "SteeringModel",
    "TansigSide",
    "arc_step",
    "odometry_step",
    "tricycle_step",
    "wheel_travel",
]
