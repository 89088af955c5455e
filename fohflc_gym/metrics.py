"""Performance indices (paper eqs. 11-13) and the divergence penalty.

All integrals use the trapezoidal rule on the samples given, which is the rule the simulator
applies on its ``sim_dt`` grid. Errors are ``e = theta_ref - theta`` [rad], shape (T, 2).
"""

from __future__ import annotations

import numpy as np

# COF given to a run that diverged at time t_div: DIVERGENCE_PENALTY * (2 - t_div / duration).
# It lies in [P, 2P], above any finite run (|theta| <= 100 rad bounds a 4 s COF by 800), and a
# run that survives longer scores better, so tuners still get a gradient out of unstable regions.
DIVERGENCE_PENALTY = 1.0e4


def _series(name: str, e, t) -> tuple[np.ndarray, np.ndarray]:
    e = np.asarray(e, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64)
    if e.ndim != 2 or e.shape[0] != t.shape[0] or t.ndim != 1:
        raise ValueError(f"{name} must have shape (T, n_links) matching t of shape (T,), "
                         f"got {e.shape} and {t.shape}")
    if t.size > 1 and np.any(np.diff(t) <= 0):
        raise ValueError("t must be strictly increasing")
    return e, t


def _trapz(y: np.ndarray, t: np.ndarray) -> np.ndarray:
    if t.size < 2:
        return np.zeros(y.shape[1:])
    dt = np.diff(t)[:, None]
    return np.sum(0.5 * dt * (y[1:] + y[:-1]), axis=0)


def iae(t, e) -> np.ndarray:
    """Compute the integral of absolute error per link, eqs. 11-12.

    Parameters
    ----------
    t : array_like, shape (T,)
        Sample times [s], strictly increasing.
    e : array_like, shape (T, n_links)
        Joint errors ``theta_ref - theta`` [rad].

    Returns
    -------
    ndarray, shape (n_links,)
        The index per link [rad s].

    Raises
    ------
    ValueError
        If the shapes do not match or ``t`` is not strictly increasing.
    """
    e, t = _series("e", e, t)
    return _trapz(np.abs(e), t)


def ise(t, e) -> np.ndarray:
    """Compute the integral of squared error per link.

    Parameters
    ----------
    t : array_like, shape (T,)
        Sample times [s], strictly increasing.
    e : array_like, shape (T, n_links)
        Joint errors ``theta_ref - theta`` [rad].

    Returns
    -------
    ndarray, shape (n_links,)
        The index per link [rad^2 s].

    Raises
    ------
    ValueError
        If the shapes do not match or ``t`` is not strictly increasing.
    """
    e, t = _series("e", e, t)
    return _trapz(e * e, t)


def itae(t, e) -> np.ndarray:
    """Compute the integral of time-weighted absolute error per link.

    Parameters
    ----------
    t : array_like, shape (T,)
        Sample times [s], strictly increasing.
    e : array_like, shape (T, n_links)
        Joint errors ``theta_ref - theta`` [rad].

    Returns
    -------
    ndarray, shape (n_links,)
        The index per link [rad s^2].

    Raises
    ------
    ValueError
        If the shapes do not match or ``t`` is not strictly increasing.
    """
    e, t = _series("e", e, t)
    return _trapz(np.abs(e) * t[:, None], t)


def cof(iae_per_link, weights=(1.0, 1.0)) -> float:
    """Compute the weighted objective COF = w1 IAE1 + w2 IAE2 (eq. 13).

    Parameters
    ----------
    iae_per_link : array_like, shape (..., n_links)
        IAE per link [rad s].
    weights : array_like, shape (n_links,)
        Link weights (dimensionless).

    Returns
    -------
    float or ndarray
        COF [rad s], one per leading index of ``iae_per_link``.

    Raises
    ------
    ValueError
        If ``weights`` does not have one entry per link.
    """
    w = np.asarray(weights, dtype=np.float64)
    v = np.asarray(iae_per_link, dtype=np.float64)
    if w.shape != v.shape[-1:]:
        raise ValueError(f"weights must have shape {v.shape[-1:]}, got {w.shape}")
    return np.sum(v * w, axis=-1)


def peak_torque(tau) -> np.ndarray:
    """Compute the peak absolute torque per link.

    Parameters
    ----------
    tau : array_like, shape (T, n_links)
        Joint torques [N m].

    Returns
    -------
    ndarray, shape (n_links,)
        Peak ``|tau|`` [N m].
    """
    return np.max(np.abs(np.asarray(tau, dtype=np.float64)), axis=0)


def rms_torque(t, tau) -> np.ndarray:
    """Compute the root-mean-square torque per link over the run (time-weighted).

    Parameters
    ----------
    t : array_like, shape (T,)
        Sample times [s], strictly increasing.
    tau : array_like, shape (T, n_links)
        Joint torques [N m].

    Returns
    -------
    ndarray, shape (n_links,)
        RMS torque [N m] (the plain sample RMS for a single sample).

    Raises
    ------
    ValueError
        If the shapes do not match or ``t`` is not strictly increasing.
    """
    tau, t = _series("tau", tau, t)
    span = t[-1] - t[0]
    if span <= 0:
        return np.sqrt(np.mean(tau * tau, axis=0))
    return np.sqrt(_trapz(tau * tau, t) / span)


def peak_error(e) -> np.ndarray:
    """Compute the peak absolute error per link.

    Parameters
    ----------
    e : array_like, shape (T, n_links)
        Joint errors [rad].

    Returns
    -------
    ndarray, shape (n_links,)
        Peak ``|e|`` [rad].
    """
    return np.max(np.abs(np.asarray(e, dtype=np.float64)), axis=0)


def divergence_penalty(t_div, duration: float, penalty: float = DIVERGENCE_PENALTY):
    """Compute the COF given to a run that diverged.

    Parameters
    ----------
    t_div : float or array_like
        Time of divergence [s].
    duration : float
        Length of the run [s].
    penalty : float
        ``P``: the COF is ``P * (2 - t_div / duration)``, in [P, 2P].

    Returns
    -------
    float or ndarray
        The COF, same shape as ``t_div``.
    """
    return penalty * (2.0 - np.asarray(t_div, dtype=np.float64) / duration)


def summary(t, e, tau, weights=(1.0, 1.0)) -> dict:
    """Compute all indices of one run as a JSON-ready dict.

    Parameters
    ----------
    t : array_like, shape (T,)
        Sample times [s], strictly increasing.
    e : array_like, shape (T, n_links)
        Joint errors [rad].
    tau : array_like, shape (T, n_links)
        Joint torques [N m].
    weights : array_like, shape (n_links,)
        Link weights of the COF.

    Returns
    -------
    dict
        ``iae``, ``ise``, ``itae``, ``cof``, ``peak_torque``, ``rms_torque`` and
        ``peak_error`` (lists per link, ``cof`` a float), units as in the functions above.
    """
    v = iae(t, e)
    return {
        "iae": v.tolist(), "ise": ise(t, e).tolist(), "itae": itae(t, e).tolist(),
        "cof": float(cof(v, weights)), "peak_torque": peak_torque(tau).tolist(),
        "rms_torque": rms_torque(t, tau).tolist(), "peak_error": peak_error(e).tolist(),
    }
