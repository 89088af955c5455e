"""Run a policy through an arm env and record the whole episode (for reports and plots)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from fohflc_gym import metrics
from fohflc_gym.policy import Policy


@dataclass
class Episode:
    """Recorded episode at the env's control rate; arrays have one row per sample.

    Attributes
    ----------
    t : ndarray
        Sample times [s], shape (T,).
    q : ndarray
        Joint angles [rad], (T, 2).
    q_ref : ndarray
        Reference angles [rad], (T, 2).
    e : ndarray
        Tracking errors [rad], (T, 2).
    tau : ndarray
        Torque applied over the step that starts at each sample [N m], (T, 2).
    ret : float
        Undiscounted return (= -COF).
    diverged : bool
        Whether the episode ended early because the arm diverged.
    info : dict
        The env's final ``info``.
    """

    t: np.ndarray
    q: np.ndarray
    q_ref: np.ndarray
    e: np.ndarray
    tau: np.ndarray
    ret: float
    diverged: bool
    info: dict = field(default_factory=dict)

    def metrics(self, weights=(1.0, 1.0)) -> dict:
        """Compute the indices of eqs. 11-13 and the torque figures from the recorded samples.

        ``iae`` and ``cof`` are the env's own (exact on the ``sim_dt`` grid); the others are
        computed from the samples at the control rate.

        Parameters
        ----------
        weights : tuple of float, default (1.0, 1.0)
            Weights of the links' indices (`fohflc_gym.metrics.summary`).

        Returns
        -------
        dict
            `fohflc_gym.metrics.summary` of the samples, with the env's ``iae`` [rad s] and
            ``cof``, and ``diverged`` and ``return``.
        """
        out = metrics.summary(self.t, self.e, self.tau, weights)
        out["iae"] = [float(v) for v in self.info["iae"]]
        out["cof"] = float(self.info["cof"])
        out["diverged"] = bool(self.diverged)
        out["return"] = float(self.ret)
        return out

    @classmethod
    def from_result(cls, result, scenario) -> Episode:
        """Make an episode view of an `fohflc_gym.evaluate.EvalResult` with series.

        Parameters
        ----------
        result : EvalResult
            A result evaluated with ``return_series=True``.
        scenario : str or Scenario
            The scenario it ran (for the reference).

        Returns
        -------
        Episode
            The finite samples of the series, the reference and the result's IAE and COF.

        Raises
        ------
        ValueError
            If ``result`` has no time series.
        """
        from fohflc_gym.scenarios import get_scenario

        if result.e is None:
            raise ValueError("result has no time series: evaluate with return_series=True")
        ok = np.all(np.isfinite(result.e), axis=1)
        t, e, tau = result.t[ok], result.e[ok], result.tau[ok]
        q_ref = get_scenario(scenario).trajectory(t)[0]
        info = {"iae": result.iae, "cof": result.cof}
        return cls(t=t, q=q_ref - e, q_ref=q_ref, e=e, tau=tau, ret=-result.cof,
                   diverged=result.diverged, info=info)

    def to_dict(self) -> dict:
        """Return the time series as lists.

        Returns
        -------
        dict
            ``{"t", "q", "q_ref", "e", "tau"}``.
        """
        return {"t": self.t.tolist(), "q": self.q.tolist(), "q_ref": self.q_ref.tolist(),
                "e": self.e.tolist(), "tau": self.tau.tolist()}


def rollout(policy: Policy, env, seed: int | None = None, options: dict | None = None) -> Episode:
    """Play one episode of ``policy`` (anything with SB3's ``predict``) in ``env``.

    Parameters
    ----------
    policy : Policy
        The policy; its ``reset`` is called after the env's, if it has one.
    env : gymnasium.Env
        An arm env (``TwoLinkArm-v0`` or a wrapper of it).
    seed : int, optional
        The env's reset seed.
    options : dict, optional
        The env's reset options.

    Returns
    -------
    Episode
        Every sample of the episode, the deterministic action applied at each.
    """
    obs, info = env.reset(seed=seed, options=options)
    if hasattr(policy, "reset"):
        policy.reset()
    rows, taus = [obs], []
    ret, done, terminated = 0.0, False, False
    while not done:
        action, _ = policy.predict(obs, deterministic=True)
        obs, reward, terminated, truncated, info = env.step(action)
        taus.append(np.asarray(info["torque"], dtype=np.float64))
        rows.append(obs)
        ret += float(reward)
        done = terminated or truncated
    o = np.asarray(rows, dtype=np.float64)
    tau = np.vstack([taus, taus[-1:]])
    return Episode(t=o[:, 14], q=o[:, 4:6], q_ref=o[:, 8:10], e=o[:, 0:2], tau=tau, ret=ret,
                   diverged=bool(terminated), info=info)
