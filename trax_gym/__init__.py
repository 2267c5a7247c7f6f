"""trax-gym: a simulator and benchmark for the Permobil Trax UGV in narrow passages."""

__version__ = "0.2.0.dev0"

from trax_gym.envs.registry import register_envs as _register_envs

_register_envs()


def make_vec(name_or_file, n: int, **kwargs):
    """n simulated chairs on one scenario as one Gymnasium ``VectorEnv`` (SAME_STEP autoreset);
    see :func:`trax_gym.envs.vector.make_vec` (loaded on first use, like the envs)."""
    from trax_gym.envs.vector import make_vec as _make_vec

    return _make_vec(name_or_file, n, **kwargs)
