"""Gymnasium environments of fohflc-gym."""

from fohflc_gym.envs.two_link_arm import TwoLinkArmEnv
from fohflc_gym.envs.two_link_arm_vector import TwoLinkArmVectorEnv

__all__ = ["TwoLinkArmEnv", "TwoLinkArmVectorEnv"]
