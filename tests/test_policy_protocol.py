"""`fohflc_gym.policy.Policy`: every kind of policy the project runs satisfies the protocol.

``isinstance`` against a ``runtime_checkable`` protocol checks that ``predict`` exists; that the
signatures match SB3's is checked statically (``mypy fohflc_gym agents tuners``: the evaluator,
``rollout`` and the RL comparison take a ``Policy`` and are given all of these).
"""

from __future__ import annotations

import numpy as np
import pytest

from agents import POLICIES
from fohflc_gym.engine import OBS_DIM
from fohflc_gym.policy import Policy


@pytest.mark.parametrize("kind", sorted(POLICIES))
def test_classical_policies_are_policies(kind):
    pol = POLICIES[kind](control_dt=1e-3)
    assert isinstance(pol, Policy)
    action, state = pol.predict(np.zeros(OBS_DIM))
    assert action.shape == (2,) and state is None


def test_nmpc_is_a_policy():
    pytest.importorskip("casadi")
    from agents.nmpc import NMPC

    assert isinstance(NMPC(1e-3, horizon=5), Policy)


def test_sb3_models_and_learned_policies_are_policies():
    pytest.importorskip("stable_baselines3")
    import gymnasium as gym
    from stable_baselines3 import PPO

    import fohflc_gym  # noqa: F401
    from agents.rl.policies import load_learned

    env = gym.make("fohflc_gym/TwoLinkArm-v0")
    try:
        model = PPO("MlpPolicy", env, n_steps=8, batch_size=8, device="cpu", seed=0)
        assert isinstance(model, Policy)  # BaseAlgorithm.predict
        assert isinstance(model.policy, Policy)  # BasePolicy.predict
    finally:
        env.close()
    assert isinstance(load_learned("sac"), Policy)


def test_objects_without_predict_are_not_policies():
    assert not isinstance(object(), Policy)
    assert not isinstance(np.zeros(3), Policy)
