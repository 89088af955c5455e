"""The asinh observation map as an SB3 features extractor, so a saved policy is self-contained.

``AsinhObs`` computes ``asinh(obs / scale)`` inside the policy (why the map exists:
`agents.rl.vec_env.AsinhObservation`). With it a shipped zip evaluates correctly through
plain stable-baselines3 (``PPO.load(path)`` + ``evaluate_policy`` on ``TwoLinkArm-v0``): the
model sees the env's raw observations, like any SB3 policy.

The scale is a constructor argument (``features_extractor_kwargs={"scale": [...]}``) and a
*non-persistent* buffer, so the policy's ``state_dict`` keys are those of SB3's default
``FlattenExtractor`` policy (weights of earlier models copy over unchanged) and the numbers live
in the model's ``policy_kwargs`` and in its fohflc-gym record.

`asinh_policy_kwargs` gives the ``policy_kwargs`` that put the map into any SB3 policy::

    PPO("MlpPolicy", venv, policy_kwargs=asinh_policy_kwargs(net_arch=[64, 64]))
"""

from __future__ import annotations

from collections.abc import Sequence

import gymnasium as gym
import numpy as np
import torch as th
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor


class AsinhObs(BaseFeaturesExtractor):
    """Features ``asinh(obs / scale)`` of a flat Box observation (float32, like the policy).

    Parameters
    ----------
    observation_space : gymnasium.spaces.Box
        The env's observation space (shape ``(n,)``).
    scale : sequence of float
        ``n`` per-entry scales > 0 (`agents.rl.vec_env.asinh_scales`).

    Raises
    ------
    ValueError
        If ``scale`` is not ``n`` finite numbers > 0.
    """

    # a buffer registered in __init__ (Module.__getattr__ is typed Tensor | Module)
    scale: th.Tensor

    def __init__(self, observation_space: gym.spaces.Box, scale: Sequence[float]) -> None:
        n = int(np.prod(observation_space.shape))
        s = np.asarray(scale, dtype=np.float64).reshape(-1)
        if s.shape != (n,) or not np.all(np.isfinite(s) & (s > 0)):
            raise ValueError(f"AsinhObs needs {n} finite scales > 0, got {list(scale)!r}")
        super().__init__(observation_space, features_dim=n)
        self.scale_list = [float(v) for v in s]
        self.register_buffer("scale", th.as_tensor(s, dtype=th.float32), persistent=False)

    def forward(self, observations: th.Tensor) -> th.Tensor:
        """Map a batch of observations to its features.

        Parameters
        ----------
        observations : torch.Tensor, shape (N, n)
            Raw observations of the env.

        Returns
        -------
        torch.Tensor, shape (N, n)
            ``asinh(obs / scale)``.
        """
        return th.asinh(th.flatten(observations, start_dim=1) / self.scale)


def asinh_policy_kwargs(scale: dict[str, float] | None = None, **policy_kwargs) -> dict:
    """Return SB3 ``policy_kwargs`` with the asinh observation map as the features extractor.

    The network then sees ``asinh(obs / scale)`` of the env's raw observations, and a saved
    model is self-contained: ``fohflc evaluate``, ``load_learned`` and SB3's own
    ``evaluate_policy`` feed it raw observations, as for the shipped models.

    Parameters
    ----------
    scale : dict of str to float, optional
        One scale per observation group (``e`` [rad], ``de`` [rad/s], ``q``, ``dq``,
        ``q_ref``, ``dq_ref``, ``ddq_ref``, ``t``), all of them; default
        `agents.rl.vec_env.OBS_ASINH_SCALE` (errors 0.01 rad, rates 0.1 rad/s, the rest 1).
    **policy_kwargs
        Further SB3 policy arguments (``net_arch``, ``activation_fn``, ...).

    Returns
    -------
    dict
        ``policy_kwargs`` with ``features_extractor_class`` (`AsinhObs`) and
        ``features_extractor_kwargs`` (its per-entry scales) added.

    Raises
    ------
    ValueError
        If a group is missing or unknown, a scale is not finite and > 0, or a
        features extractor is given as well.
    """
    from agents.rl.vec_env import OBS_ASINH_SCALE, asinh_scales

    clash = {"features_extractor_class", "features_extractor_kwargs"} & set(policy_kwargs)
    if clash:
        raise ValueError(f"asinh_policy_kwargs sets the features extractor; do not pass "
                         f"{sorted(clash)}")
    groups = dict(OBS_ASINH_SCALE if scale is None else scale)
    return {**policy_kwargs, "features_extractor_class": AsinhObs,
            "features_extractor_kwargs": {"scale": asinh_scales(groups).tolist()}}
