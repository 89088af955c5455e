"""Policies for ``fohflc_gym/TwoLinkArm-v0``, interchangeable with stable-baselines3 models.

``FOHFLC``, ``IOHFLC`` and ``PID`` expose SB3's ``predict(observation, state, episode_start,
deterministic) -> (action, state)``; any evaluation code written for an SB3 model runs them.
``POLICIES`` maps every registered controller kind (`fohflc_gym.control`) to its policy
class, including kinds registered after import.
"""

from agents.base import ClassicalPolicy
from agents.classical import FOHFLC, IOHFLC, PID, PID_DEFAULT, SampledController, policy_class
from fohflc_gym.control import RegistryView

#: kind name -> policy class, live over the kind registry.
POLICIES = RegistryView(policy_class)

__all__ = ["ClassicalPolicy", "FOHFLC", "IOHFLC", "PID", "PID_DEFAULT", "POLICIES",
           "SampledController", "policy_class"]
