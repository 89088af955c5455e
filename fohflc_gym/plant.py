"""Two-link rigid planar manipulator with a point payload at the tip (paper eq. 1, Table 1).

The model is

    M(q) qdd + c(q, qd) + b qd + g(q) = tau                                    (eq. 1)

with ``M = [[z11, z12], [z21, z22]]``, ``c = [B11, B21]`` (Coriolis and centrifugal),
``b qd = [V11, V22]`` (viscous joint friction) and ``g = [g11, g22]`` (gravity). Angles are in
rad, torques in N m, masses in kg, lengths in m. ``theta1`` is measured from the horizontal, so
gravity acts through cos terms (the arm moves in a vertical plane); ``gravity="horizontal"`` drops
the gravity terms and ``gravity="joint1"`` keeps them on joint 1 only (g22 = 0), two readings the
assumption study compares.

The compiled kernels (``_mass``, ``_accel``, ...) take the plant as a flat float64 array (see
`PlantParams.as_array`) so one compiled variant serves every parameter set. The public
functions broadcast over leading axes and return arrays shaped ``(..., 2)`` or ``(..., 2, 2)``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from numba import njit

from fohflc_gym import validation as check

GRAVITY_MODES = ("vertical", "horizontal", "joint1")

# Indices into the flat parameter array used by the compiled kernels.
M1, M2, L1, L2, LC1, LC2, I11, I22, B11, B21, G, GON1, GON2 = range(13)
N_PLANT_PARAMS = 13


@dataclass(frozen=True)
class PlantParams:
    """Physical parameters of the two-link arm (paper Table 1), SI units.

    Attributes
    ----------
    m1 : float
        Mass of link 1 [kg].
    m2 : float
        Mass of link 2 [kg].
    l1 : float
        Length of link 1 [m].
    l2 : float
        Length of link 2 [m].
    lc1 : float
        Distance from joint 1 to the centre of gravity of link 1 [m], in [0, l1].
    lc2 : float
        Distance from joint 2 to the centre of gravity of link 2 [m], in [0, l2].
    I11 : float
        Lengthwise centroid inertia of link 1 [kg m^2].
    I22 : float
        Lengthwise centroid inertia of link 2 [kg m^2].
    b11 : float
        Viscous friction at joint 1 [N m s/rad].
    b21 : float
        Viscous friction at joint 2 [N m s/rad].
    g : float
        Acceleration due to gravity [m/s^2].
    gravity : str
        ``"vertical"`` (eq. 1 as written), ``"horizontal"`` (no gravity terms) or
        ``"joint1"`` (gravity on joint 1 only, g22 = 0).

    Raises
    ------
    ValueError
        Naming the field: a number that is not a finite real (``str``, ``bool``, ``complex``,
        ``None``, NaN, inf), a mass, length or inertia <= 0, a centre of mass, friction or
        ``g`` < 0, a centre of mass beyond its link (``lc1 > l1``, ``lc2 > l2``), an unknown
        ``gravity``. Every number is stored as a ``float``; `scaled` plants are checked too.
    """

    m1: float = 0.392924
    m2: float = 0.094403
    l1: float = 0.2032
    l2: float = 0.1524
    lc1: float = 0.104648
    lc2: float = 0.081788
    I11: float = 0.0011411
    I22: float = 0.0020247
    b11: float = 0.141231
    b21: float = 0.3530776
    g: float = 9.81
    gravity: str = "vertical"

    def __post_init__(self) -> None:
        """Check every field and store every number as a float (see the class's Raises)."""
        # A number given as str, bool or complex is refused by name (np.isfinite("1") raised a
        # TypeError naming nothing, True counted as 1 kg); every field is stored as a float.
        for f in dataclasses.fields(self):
            if f.name == "gravity":
                continue
            v = getattr(self, f.name)
            fv = check.real(f"PlantParams.{f.name}", v)  # a finite real number, or ValueError
            if f.name in ("m1", "m2", "l1", "l2", "I11", "I22") and fv <= 0:
                raise ValueError(f"PlantParams.{f.name} must be > 0, got {v!r}")
            if f.name in ("lc1", "lc2", "b11", "b21", "g") and fv < 0:
                raise ValueError(f"PlantParams.{f.name} must be >= 0, got {v!r}")
            object.__setattr__(self, f.name, fv)
        # The centre of mass of a link lies on it, between its joint and its end.
        for lc, length in (("lc1", "l1"), ("lc2", "l2")):
            if getattr(self, lc) > getattr(self, length):
                raise ValueError(f"PlantParams.{lc} must be <= {length} (the centre of mass of "
                                 f"link {lc[-1]} lies on the link), got {lc} = "
                                 f"{getattr(self, lc)!r} m > {length} = "
                                 f"{getattr(self, length)!r} m")
        if not isinstance(self.gravity, str) or self.gravity not in GRAVITY_MODES:
            raise ValueError(
                f"PlantParams.gravity must be one of {GRAVITY_MODES}, got {self.gravity!r}"
            )

    def scaled(
        self, m1: float = 1.0, m2: float = 1.0, b11: float = 1.0, b21: float = 1.0
    ) -> PlantParams:
        """Return a copy with m1, m2, b11, b21 multiplied by the given factors.

        The paper's robustness study (Table 5) uses factors 0.95 and 1.05.

        Parameters
        ----------
        m1 : float, default 1.0
            Factor on the mass of link 1.
        m2 : float, default 1.0
            Factor on the mass of link 2.
        b11 : float, default 1.0
            Factor on the viscous friction at joint 1.
        b21 : float, default 1.0
            Factor on the viscous friction at joint 2.

        Returns
        -------
        PlantParams
            The scaled copy (checked as any plant).

        Raises
        ------
        ValueError
            If a factor is not a finite real number > 0.
        """
        for name, k in (("m1", m1), ("m2", m2), ("b11", b11), ("b21", b21)):
            if not (check.is_real(k) and np.isfinite(k) and k > 0):
                raise ValueError(f"scale factor {name} must be finite and > 0, got {k!r}")
        return dataclasses.replace(
            self, m1=self.m1 * m1, m2=self.m2 * m2, b11=self.b11 * b11, b21=self.b21 * b21
        )

    def as_array(self) -> np.ndarray:
        """Return the flat float64 array read by the compiled kernels.

        Returns
        -------
        ndarray, shape (13,)
            The parameters in the layout of the module constants ``M1`` .. ``GON2``, the
            gravity mode as the two switches ``GON1`` and ``GON2`` (1 or 0).
        """
        gon1 = 0.0 if self.gravity == "horizontal" else 1.0
        gon2 = 1.0 if self.gravity == "vertical" else 0.0
        return np.array(
            [self.m1, self.m2, self.l1, self.l2, self.lc1, self.lc2, self.I11, self.I22,
             self.b11, self.b21, self.g, gon1, gon2],
            dtype=np.float64,
        )

    def to_dict(self) -> dict:
        """Return the fields as a dict.

        Returns
        -------
        dict
            ``{field: value}`` (`dataclasses.asdict`).
        """
        return dataclasses.asdict(self)


# ---------------------------------------------------------------------------------------------
# Compiled scalar kernels: the one implementation of eq. 1 used everywhere.


@njit(cache=True, inline="always")
def plant_coefs(p: np.ndarray, mo: float) -> tuple[float, float, float, float, float]:
    """Compute the terms of eq. 1 that depend on the parameters and the payload only.

    ``(z22, hc, z11_0, ga, gb)``: z22; the coupling coefficient ``hc = m2 l1 lc2 + mo l1 l2``
    (``z12 = z22 + hc cos theta2``, ``h = hc sin theta2``); ``z11_0 = I11 + m1 lc1^2 +
    (m2 + mo) l1^2``; the gravity coefficients ``ga = (m2 lc2 + mo l2) g`` and ``gb = (m1 lc1 +
    (m2 + mo) l1) g``. The engine computes them once per time point instead of once per
    right-hand side; they are the leading operations of `_mass`, `_coriolis` and
    `_gravity` in their own order, so hoisting them changes no bit.

    Parameters
    ----------
    p : ndarray, shape (13,)
        `PlantParams.as_array`.
    mo : float
        The payload [kg].

    Returns
    -------
    tuple of float
        ``(z22, hc, z11_0, ga, gb)``.
    """
    z22 = p[I22] + p[M2] * p[LC2] ** 2 + mo * p[L2] ** 2
    hc = p[M2] * p[L1] * p[LC2] + mo * p[L1] * p[L2]
    z11_0 = p[I11] + p[M1] * p[LC1] ** 2 + (p[M2] + mo) * p[L1] ** 2
    ga = (p[M2] * p[LC2] + mo * p[L2]) * p[G]
    gb = (p[M1] * p[LC1] + (p[M2] + mo) * p[L1]) * p[G]
    return z22, hc, z11_0, ga, gb


@njit(cache=True, inline="always")
def _mass(q2: float, pc: tuple) -> tuple[float, float, float]:
    """Mass-matrix entries (z11, z12, z22) of eq. 1 (``pc`` from `plant_coefs`)."""
    z22, hc, z11_0 = pc[0], pc[1], pc[2]
    z12 = z22 + hc * np.cos(q2)
    # z11 = I11 + m1 lc1^2 + (m2 + mo) l1^2 + z22 + 2 h cos(theta2), written through z12
    z11 = z11_0 + 2.0 * z12 - z22
    return z11, z12, z22


@njit(cache=True, inline="always")
def _coriolis(q2: float, qd1: float, qd2: float, pc: tuple) -> tuple[float, float]:
    """Coriolis/centrifugal terms (B11, B21) of eq. 1."""
    h = pc[1] * np.sin(q2)
    return -h * (2.0 * qd1 + qd2) * qd2, h * qd1 * qd1


@njit(cache=True, inline="always")
def _gravity(q1: float, q2: float, p: np.ndarray, pc: tuple) -> tuple[float, float]:
    """Gravity terms (g11, g22) of eq. 1, switched by the plane of motion."""
    a2 = pc[3] * np.cos(q1 + q2)
    g11 = pc[4] * np.cos(q1) + a2
    return p[GON1] * g11, p[GON2] * a2


@njit(cache=True, inline="always")
def accel_coefs(q1: float, q2: float, qd1: float, qd2: float, tau1: float, tau2: float,
                p: np.ndarray, pc: tuple) -> tuple[float, float]:
    """Joint accelerations from eq. 1 by Cramer's rule on the 2x2 mass matrix.

    ``pc`` is `plant_coefs` of ``p`` and the payload at this time.

    Parameters
    ----------
    q1 : float
        Angle of joint 1 [rad].
    q2 : float
        Angle of joint 2 [rad].
    qd1 : float
        Rate of joint 1 [rad/s].
    qd2 : float
        Rate of joint 2 [rad/s].
    tau1 : float
        Torque at joint 1 [N m].
    tau2 : float
        Torque at joint 2 [N m].
    p : ndarray, shape (13,)
        `PlantParams.as_array`.
    pc : tuple of float
        `plant_coefs` of ``p`` and the payload.

    Returns
    -------
    tuple of float
        The joint accelerations ``(qdd1, qdd2)`` [rad/s^2].
    """
    z11, z12, z22 = _mass(q2, pc)
    c1, c2 = _coriolis(q2, qd1, qd2, pc)
    g1, g2 = _gravity(q1, q2, p, pc)
    r1 = tau1 - c1 - p[B11] * qd1 - g1
    r2 = tau2 - c2 - p[B21] * qd2 - g2
    det = z11 * z22 - z12 * z12
    return (z22 * r1 - z12 * r2) / det, (z11 * r2 - z12 * r1) / det


@njit(cache=True, inline="always")
def _accel(q1: float, q2: float, qd1: float, qd2: float, tau1: float, tau2: float,
           p: np.ndarray, mo: float) -> tuple[float, float]:
    """`accel_coefs` for a payload ``mo`` [kg]."""
    return accel_coefs(q1, q2, qd1, qd2, tau1, tau2, p, plant_coefs(p, mo))


@njit(cache=True)
def _forward_dynamics_loop(q: np.ndarray, qd: np.ndarray, tau: np.ndarray, p: np.ndarray,
                           mo: np.ndarray, out: np.ndarray) -> None:
    for i in range(q.shape[0]):
        out[i, 0], out[i, 1] = _accel(q[i, 0], q[i, 1], qd[i, 0], qd[i, 1],
                                      tau[i, 0], tau[i, 1], p, mo[i])


@njit(cache=True)
def _terms_loop(q: np.ndarray, qd: np.ndarray, p: np.ndarray, mo: np.ndarray,
                mass: np.ndarray, cor: np.ndarray, grav: np.ndarray) -> None:
    for i in range(q.shape[0]):
        pc = plant_coefs(p, mo[i])
        z11, z12, z22 = _mass(q[i, 1], pc)
        mass[i, 0, 0] = z11
        mass[i, 0, 1] = z12
        mass[i, 1, 0] = z12
        mass[i, 1, 1] = z22
        cor[i, 0], cor[i, 1] = _coriolis(q[i, 1], qd[i, 0], qd[i, 1], pc)
        grav[i, 0], grav[i, 1] = _gravity(q[i, 0], q[i, 1], p, pc)


# ---------------------------------------------------------------------------------------------
# Array API (python-control style: arrays in, arrays out).


def _pair(name: str, a: np.ndarray | float | list) -> np.ndarray:
    a = np.asarray(a, dtype=np.float64)
    if a.ndim == 0 or a.shape[-1] != 2:
        raise ValueError(f"{name} must have shape (..., 2), got shape {a.shape}")
    return a


def _payload(payload: float | np.ndarray) -> np.ndarray:
    mo = np.asarray(payload, dtype=np.float64)
    if not np.all(np.isfinite(mo)) or np.any(mo < 0):
        raise ValueError(f"payload must be finite and >= 0 kg, got {payload!r}")
    return mo


def _broadcast(*arrays: np.ndarray, payload: np.ndarray) -> tuple[tuple, list[np.ndarray]]:
    lead = np.broadcast_shapes(*(a.shape[:-1] for a in arrays), payload.shape)
    flat = [np.ascontiguousarray(np.broadcast_to(a, lead + (2,)).reshape(-1, 2)) for a in arrays]
    flat.append(np.ascontiguousarray(np.broadcast_to(payload, lead).reshape(-1)))
    return lead, flat


def _terms(q, qd, params: PlantParams, payload):
    q, qd, mo = _pair("q", q), _pair("qd", qd), _payload(payload)
    lead, (qf, qdf, mof) = _broadcast(q, qd, payload=mo)
    n = qf.shape[0]
    mass, cor, grav = np.empty((n, 2, 2)), np.empty((n, 2)), np.empty((n, 2))
    _terms_loop(qf, qdf, params.as_array(), mof, mass, cor, grav)
    return lead, mass, cor, grav


def mass_matrix(q, params: PlantParams = PlantParams(), payload=0.56699) -> np.ndarray:
    """Compute the mass matrix ``M(q)`` of eq. 1.

    Parameters
    ----------
    q : array_like, shape (..., 2)
        Joint angles [rad].
    params : PlantParams, default PlantParams()
        Plant parameters (Table 1 by default).
    payload : float or array_like, default 0.56699
        Tip payload mass m_o [kg], broadcast over the leading axes.

    Returns
    -------
    ndarray, shape (..., 2, 2)
        The mass matrix [kg m^2].
    """
    lead, mass, _, _ = _terms(q, np.zeros_like(np.asarray(q, dtype=float)), params, payload)
    return mass.reshape(lead + (2, 2))


def coriolis(q, qd, params: PlantParams = PlantParams(), payload=0.56699) -> np.ndarray:
    """Compute the Coriolis and centrifugal torques ``(B11, B21)`` of eq. 1.

    Parameters
    ----------
    q : array_like, shape (..., 2)
        Joint angles [rad].
    qd : array_like, shape (..., 2)
        Joint rates [rad/s].
    params : PlantParams, default PlantParams()
        Plant parameters (Table 1 by default).
    payload : float or array_like, default 0.56699
        Tip payload mass m_o [kg], broadcast over the leading axes.

    Returns
    -------
    ndarray, shape (..., 2)
        The torques [N m].
    """
    lead, _, cor, _ = _terms(q, qd, params, payload)
    return cor.reshape(lead + (2,))


def friction(qd, params: PlantParams = PlantParams()) -> np.ndarray:
    """Compute the viscous friction torques ``(V11, V22) = (b11 qd1, b21 qd2)`` of eq. 1.

    Parameters
    ----------
    qd : array_like, shape (..., 2)
        Joint rates [rad/s].
    params : PlantParams, default PlantParams()
        Plant parameters (Table 1 by default).

    Returns
    -------
    ndarray, shape (..., 2)
        The torques [N m].
    """
    qd = _pair("qd", qd)
    return qd * np.array([params.b11, params.b21])


def gravity(q, params: PlantParams = PlantParams(), payload=0.56699) -> np.ndarray:
    """Compute the gravity torques ``(g11, g22)`` of eq. 1.

    Parameters
    ----------
    q : array_like, shape (..., 2)
        Joint angles [rad].
    params : PlantParams, default PlantParams()
        Plant parameters (Table 1 by default); its ``gravity`` mode switches the terms.
    payload : float or array_like, default 0.56699
        Tip payload mass m_o [kg], broadcast over the leading axes.

    Returns
    -------
    ndarray, shape (..., 2)
        The torques [N m].
    """
    lead, _, _, grav = _terms(q, np.zeros_like(np.asarray(q, dtype=float)), params, payload)
    return grav.reshape(lead + (2,))


def potential_energy(q, params: PlantParams = PlantParams(), payload=0.56699) -> np.ndarray:
    """Compute the potential energy whose gradient is `gravity`; zero at theta1 = theta2 = 0.

    Parameters
    ----------
    q : array_like, shape (..., 2)
        Joint angles [rad].
    params : PlantParams, default PlantParams()
        Plant parameters (Table 1 by default).
    payload : float or array_like, default 0.56699
        Tip payload mass m_o [kg], broadcast over the leading axes.

    Returns
    -------
    ndarray, shape (...)
        The potential energy [J] (zero for a horizontal arm).

    Raises
    ------
    ValueError
        For ``gravity="joint1"``, which is not conservative.
    """
    q, mo = _pair("q", q), _payload(payload)
    gon2 = 1.0 if params.gravity == "vertical" else 0.0
    a1 = (params.m1 * params.lc1 + (params.m2 + mo) * params.l1) * params.g
    a2 = (params.m2 * params.lc2 + mo * params.l2) * params.g
    s1, s12 = np.sin(q[..., 0]), np.sin(q[..., 0] + q[..., 1])
    if params.gravity == "joint1":
        # g22 = 0 with g11 unchanged is not the gradient of any potential.
        raise ValueError("potential_energy is undefined for gravity='joint1' (not conservative)")
    return gon2 * (a1 * s1 + a2 * s12)


def forward_dynamics(q, qd, tau, params: PlantParams = PlantParams(),
                     payload=0.56699) -> np.ndarray:
    """Compute the joint accelerations ``qdd`` solving eq. 1.

    Parameters
    ----------
    q, qd, tau : array_like, shape (..., 2)
        Joint angles [rad], joint rates [rad/s] and joint torques [N m]; broadcast together.
    params : PlantParams
        Plant parameters (Table 1 by default).
    payload : float or array_like
        Tip payload mass m_o [kg], broadcast over the leading axes.

    Returns
    -------
    ndarray, shape (..., 2)
        Joint accelerations [rad/s^2].
    """
    q, qd, tau, mo = _pair("q", q), _pair("qd", qd), _pair("tau", tau), _payload(payload)
    lead, (qf, qdf, tf, mof) = _broadcast(q, qd, tau, payload=mo)
    out = np.empty_like(qf)
    _forward_dynamics_loop(qf, qdf, tf, params.as_array(), mof, out)
    return out.reshape(lead + (2,))


def kinetic_energy(q, qd, params: PlantParams = PlantParams(), payload=0.56699) -> np.ndarray:
    """Compute the kinetic energy ``0.5 qd^T M(q) qd``.

    Parameters
    ----------
    q : array_like, shape (..., 2)
        Joint angles [rad].
    qd : array_like, shape (..., 2)
        Joint rates [rad/s].
    params : PlantParams, default PlantParams()
        Plant parameters (Table 1 by default).
    payload : float or array_like, default 0.56699
        Tip payload mass m_o [kg], broadcast over the leading axes.

    Returns
    -------
    ndarray, shape (...)
        The kinetic energy [J].
    """
    m = mass_matrix(q, params, payload)
    qd = _pair("qd", qd)
    return 0.5 * np.einsum("...i,...ij,...j->...", qd, m, qd)


def end_effector(q, params: PlantParams = PlantParams()) -> np.ndarray:
    """Compute the tip position (x, y) by forward kinematics.

    Parameters
    ----------
    q : array_like, shape (..., 2)
        Joint angles [rad].
    params : PlantParams, default PlantParams()
        Plant parameters (Table 1 by default).

    Returns
    -------
    ndarray, shape (..., 2)
        The tip position [m].
    """
    q = _pair("q", q)
    x = params.l1 * np.cos(q[..., 0]) + params.l2 * np.cos(q[..., 0] + q[..., 1])
    y = params.l1 * np.sin(q[..., 0]) + params.l2 * np.sin(q[..., 0] + q[..., 1])
    return np.stack([x, y], axis=-1)
