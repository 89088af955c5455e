"""Policies for ``fohflc_gym/TwoLinkArm-v0``, interchangeable with stable-baselines3 models."""

from agents.base import ClassicalPolicy
from agents.pd import PD, PDParams

__all__ = ["ClassicalPolicy", "PD", "PDParams"]
