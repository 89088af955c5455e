"""Gymnasium environments of fohflc-gym."""

from fohflc_gym.envs.gain_tuning import GainTuningEnv
from fohflc_gym.envs.two_link_arm import TwoLinkArmEnv
from fohflc_gym.envs.two_link_arm_vector import TwoLinkArmVectorEnv

__all__ = ["GainTuningEnv", "TwoLinkArmEnv", "TwoLinkArmVectorEnv"]
