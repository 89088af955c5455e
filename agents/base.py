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
        """Return the torques for one observation or a batch, as an SB3 model does.

        Parameters
        ----------
        observation : array_like, shape (OBS_DIM,) or (N, OBS_DIM)
            One observation of the env, or a batch of them.
        state : object, optional
            Ignored (classical controllers keep their own state); returned as None.
        episode_start : array_like of bool, shape (N,), optional
            Rows that start an episode; they are reset before acting.
        deterministic : bool, default True
            Ignored: the controllers are deterministic.

        Returns
        -------
        action : ndarray, shape (2,) or (N, 2)
            Joint torques [N m], one row per observation row.
        state : None
            Always None (SB3's recurrent state).

        Raises
        ------
        ValueError
            If ``observation`` is not of shape (OBS_DIM,) or (N, OBS_DIM).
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
    """Check that consecutive observations of the continuing rows are one period apart.

    A sampled controller is discretised for one period, so the rows that go on (not
    ``fresh``) must see observation times ``control_dt`` apart.

    Parameters
    ----------
    t : ndarray, shape (N,)
        Observation times of this call [s].
    t_prev : ndarray, shape (N,) or None
        Observation times of the previous call [s]; None on the first call (nothing to check).
    fresh : ndarray of bool, shape (N,)
        Rows that start an episode here; they are not checked.
    control_dt : float
        The period the controller is discretised for [s].
    who : str
        The controller's name, for the error message.
    fix : str
        What the user should do instead, appended to the error message.

    Raises
    ------
    ValueError
        If a continuing row's gap differs from ``control_dt`` by more than
        ``1e-9 + 1e-6 * control_dt`` [s].
    """
    if t_prev is None:
        return
    cont = ~fresh
    gap = t[cont] - t_prev[cont]
    if np.any(np.abs(gap - control_dt) > 1e-9 + 1e-6 * control_dt):
        raise ValueError(f"{who} is discretised for control_dt = {control_dt} s but "
                         f"consecutive observations are {gap.max():.6g} s apart; {fix}")
