"""The small base class every classical policy shares with stable-baselines3's interface."""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from fohflc_gym.engine import OBS_DIM


class ClassicalPolicy(ABC):
    """A controller usable wherever an SB3 model is: ``predict(obs) -> (action, state)``.

    Observations are the env's 15-entry vector (see ``TwoLinkArmEnv``), one row or a batch of
    rows; actions are joint torques [N m] of matching leading shape. Stateful controllers keep
    their state per batch row and reset rows where ``episode_start`` is true.
    """

    def reset(self) -> None:  # noqa: B027  (stateless policies need nothing here)
        """Forget any internal state (integrators, filter sections)."""

    @abstractmethod
    def _act(self, obs: np.ndarray) -> np.ndarray:
        """Torques (N, 2) for observations (N, OBS_DIM)."""

    def predict(self, observation, state=None, episode_start=None,
                deterministic: bool = True) -> tuple[np.ndarray, None]:
        """SB3-compatible prediction.

        Parameters
        ----------
        observation
            shape (OBS_DIM,) or (N, OBS_DIM)
        state
            ignored (classical controllers keep their own state); returned as None
        episode_start
            (N,) bools; rows that start an episode are reset first
        deterministic
            ignored, the controllers are deterministic

        Returns
        -------
        tuple[np.ndarray, None]
            (torques of shape (2,) or (N, 2), None)
        """
        obs = np.asarray(observation, dtype=np.float64)
        single = obs.ndim == 1
        batch = obs.reshape(1, -1) if single else obs
        if batch.ndim != 2 or batch.shape[1] != OBS_DIM:
            raise ValueError(f"observation must have shape ({OBS_DIM},) or (N, {OBS_DIM}), "
                             f"got {obs.shape}")
        if episode_start is not None and np.any(episode_start):
            self._reset_rows(np.asarray(episode_start, dtype=bool).reshape(-1))
        act = self._act(batch)
        return (act[0] if single else act), None

    def _reset_rows(self, rows: np.ndarray) -> None:
        self.reset()


def check_period(t: np.ndarray, t_prev: np.ndarray | None, fresh: np.ndarray,
                 control_dt: float, who: str, fix: str) -> None:
    """ValueError unless consecutive observation times of the rows that go on (not ``fresh``)
    are ``control_dt`` apart: a sampled controller is discretised for one period [s]."""
    if t_prev is None:
        return
    cont = ~fresh
    gap = t[cont] - t_prev[cont]
    if np.any(np.abs(gap - control_dt) > 1e-9 + 1e-6 * control_dt):
        raise ValueError(f"{who} is discretised for control_dt = {control_dt} s but "
                         f"consecutive observations are {gap.max():.6g} s apart; {fix}")
