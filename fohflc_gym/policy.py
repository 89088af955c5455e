"""What a policy is: anything with stable-baselines3's ``predict`` (`Policy`).

The evaluator (`fohflc_gym.evaluate.evaluate`), `fohflc_gym.episode.rollout`, the residual
agents' base controllers and the RL comparison run any object with SB3's ``predict``: the
classical controllers of ``agents`` (`agents.base.ClassicalPolicy`), NMPC, exported C code
(`agents.exported.CPolicy`), a learned policy (`agents.rl.policies.LearnedPolicy`) and an SB3
model or policy itself. `Policy` names that interface, so they are typed as one::

    from fohflc_gym.policy import Policy

    def run(policy: Policy, obs):
        action, _ = policy.predict(obs, deterministic=True)

It is ``runtime_checkable``: ``isinstance(x, Policy)`` checks that ``x`` has a ``predict``
(not its signature). A policy may also have ``reset()`` (forget its state before an episode,
called by `fohflc_gym.episode.rollout` when present), ``control_dt`` and ``torque_limit``
(used by `fohflc_gym.evaluate.evaluate` as defaults); these are optional and not part of the
protocol.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np

__all__ = ["Policy"]


@runtime_checkable
class Policy(Protocol):
    """An object with stable-baselines3's ``predict`` (``BasePolicy`` and ``BaseAlgorithm``)."""

    def predict(self, observation: np.ndarray, state: Any = None,
                episode_start: np.ndarray | None = None,
                deterministic: bool = False) -> tuple[np.ndarray, Any]:
        """Return the action for ``observation`` and the next recurrent state.

        Parameters
        ----------
        observation : ndarray
            The env's observation, one row ``(OBS_DIM,)`` or a batch ``(N, OBS_DIM)``.
        state : Any, optional
            The recurrent state (None for the feed-forward and classical policies).
        episode_start : ndarray, optional
            ``(N,)`` bools, the rows that start an episode (a stateful policy resets them).
        deterministic : bool, default False
            The deterministic action rather than a sample.

        Returns
        -------
        tuple[np.ndarray, Any]
            ``(action, state)``: joint torques [N m] (or the network's action) of matching
            leading shape, and the next state.
        """
        ...
