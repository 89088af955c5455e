"""The asinh observation map as an SB3 features extractor, so a saved policy is self-contained.

``AsinhObs`` computes ``asinh(obs / scale)`` inside the policy (why the map exists:
:class:`agents.rl.vec_env.AsinhObservation`). With it a shipped zip evaluates correctly through
plain stable-baselines3 (``PPO.load(path)`` + ``evaluate_policy`` on ``TwoLinkArm-v0``): the
model sees the env's raw observations, like any SB3 policy.

The scale is a constructor argument (``features_extractor_kwargs={"scale": [...]}``) and a
*non-persistent* buffer, so the policy's ``state_dict`` keys are those of SB3's default
``FlattenExtractor`` policy (weights of earlier models copy over unchanged) and the numbers live
in the model's ``policy_kwargs`` and in its fohflc-gym record.
"""

from __future__ import annotations

from collections.abc import Sequence

import gymnasium as gym
import numpy as np
import torch as th
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor


class AsinhObs(BaseFeaturesExtractor):
    """Features ``asinh(obs / scale)`` of a flat Box observation (float32, like the policy).

    :param observation_space: the env's observation space (shape ``(n,)``)
    :param scale: ``n`` per-entry scales > 0 (:func:`agents.rl.vec_env.asinh_scales`)
    """

    def __init__(self, observation_space: gym.spaces.Box, scale: Sequence[float]) -> None:
        n = int(np.prod(observation_space.shape))
        s = np.asarray(scale, dtype=np.float64).reshape(-1)
        if s.shape != (n,) or not np.all(np.isfinite(s) & (s > 0)):
            raise ValueError(f"AsinhObs needs {n} finite scales > 0, got {list(scale)!r}")
        super().__init__(observation_space, features_dim=n)
        self.scale_list = [float(v) for v in s]
        self.register_buffer("scale", th.as_tensor(s, dtype=th.float32), persistent=False)

    def forward(self, observations: th.Tensor) -> th.Tensor:
        return th.asinh(th.flatten(observations, start_dim=1) / self.scale)
