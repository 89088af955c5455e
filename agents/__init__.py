"""Policies for ``fohflc_gym/TwoLinkArm-v0``, interchangeable with stable-baselines3 models.

``FOHFLC``, ``IOHFLC`` and ``PID`` expose SB3's ``predict(observation, state, episode_start,
deterministic) -> (action, state)``; any evaluation code written for an SB3 model runs them.
"""

from agents.base import ClassicalPolicy
from agents.classical import FOHFLC, IOHFLC, PID, PID_DEFAULT, SampledController

POLICIES = {"fohflc": FOHFLC, "iohflc": IOHFLC, "pid": PID}

__all__ = ["ClassicalPolicy", "FOHFLC", "IOHFLC", "PID", "PID_DEFAULT", "POLICIES",
           "SampledController"]
