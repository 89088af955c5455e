"""Controller parameter sets with the paper's names, their flat vectors and bounds (Table 4).

The hybrid fuzzy controller of link i (paper Fig. 4, eqs. 5-6, SPEC.md):

    y_i      = F7(sat(Kp * e_i), sat(Kr * D^gamma_i e_i))           FOFLC, 7x7 rules (Table 2)
    tau_F,i  = Ku * y_i + Kd * I^delta_i (dy_i/dt)                  eqs. 4-5 as printed (default)
             = Ku * y_i + Kd * D^(1-delta_i) y_i
       (or   = Ku * y_i + Kd * I^delta_i y_i                        OperatorOptions(pi_form=...))
    tau_C,i  = Ku' * F3(sat(Kp' * e_j), sat(Kr' * D^gamma_j e_j))    C-FOFLC, 3x3 rules (Table 3)
    tau_i    = tau_F,i + tau_C,i                                     eq. 6

with j the other link (cross coupling, the default). FOFLC1 has (Kp1, Kr1, Ku1, Kd1), C-FOFLC1
(feeding link 1) has (Kp2, Kr2, Ku2), C-FOFLC2 (feeding link 2) has (Kp3, Kr3, Ku3), FOFLC2 has
(Kp4, Kr4, Ku4, Kd2). FOHFLC tunes the orders delta_i, gamma_i in (0, 1); IOHFLC fixes them to 1.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from numbers import Real

import numpy as np

GAIN_BOUNDS = (1e-4, 300.0)
ORDER_BOUNDS = (1e-4, 0.9999)
HYBRID_GAINS = ("Kp1", "Kr1", "Ku1", "Kd1", "Kp2", "Kr2", "Ku2",
                "Kp3", "Kr3", "Ku3", "Kp4", "Kr4", "Ku4", "Kd2")
ORDERS = ("delta1", "gamma1", "delta2", "gamma2")
PID_GAINS = ("Kp1", "Ki1", "Kd1", "Kp2", "Ki2", "Kd2")
COUPLINGS = ("cross", "same")
# How the FOFLC's integrator is read. "literal": eqs. 4-5 as printed, the integrator acts on the
# increment of the fuzzy output, tau = Ku y + Kd I^delta(dy/dt) = Ku y + Kd D^(1-delta) y (for
# delta = 1: (Ku + Kd) y). "integral": SPEC.md's first reading, tau = Ku y + Kd I^delta y.
# docs/assumptions.md shows only "literal" (with g22 = 0) brings both controllers of Table 4
# within 1.34x of the paper on both links, so it is the default.
PI_FORMS = ("literal", "integral")


def _refuse_non_real(obj, names) -> None:
    # str, complex, None and bool would otherwise pass or fail with an error naming no field
    # (np.isfinite("1") raises TypeError; True counts as 1).
    for name in names:
        v = getattr(obj, name)
        if isinstance(v, np.ndarray) and v.ndim == 0:
            v = v[()]
        if not isinstance(v, Real) or isinstance(v, (bool, np.bool_)):
            raise ValueError(f"{name} must be a real number, got {v!r}")


@dataclass(frozen=True)
class HybridParams:
    """The 18 parameters of FOHFLC (or the 14 gains of IOHFLC, orders = 1).

    Gains are dimensionless scalings of the normalised fuzzy universes; Ku, Kd carry N m.
    Orders must lie in (0, 1]; 1 is the exact integer operator.
    """

    Kp1: float
    Kr1: float
    Ku1: float
    Kd1: float
    Kp2: float
    Kr2: float
    Ku2: float
    Kp3: float
    Kr3: float
    Ku3: float
    Kp4: float
    Kr4: float
    Ku4: float
    Kd2: float
    delta1: float = 1.0
    gamma1: float = 1.0
    delta2: float = 1.0
    gamma2: float = 1.0

    def __post_init__(self) -> None:
        _refuse_non_real(self, HYBRID_GAINS + ORDERS)
        for name in HYBRID_GAINS:
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"gain {name} must be finite and >= 0, got {v!r}")
        for name in ORDERS:
            v = getattr(self, name)
            if not (np.isfinite(v) and 0 < v <= 1):
                raise ValueError(f"order {name} must lie in (0, 1], got {v!r}")

    def to_dict(self) -> dict[str, float]:
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class PIDParams:
    """Independent PID per link: tau_i = Kp_i e_i + Ki_i int e_i + Kd_i de_i.

    :param Kp1, Kp2: [N m/rad]  :param Ki1, Ki2: [N m/(rad s)]  :param Kd1, Kd2: [N m s/rad]
    """

    Kp1: float
    Ki1: float
    Kd1: float
    Kp2: float
    Ki2: float
    Kd2: float

    def __post_init__(self) -> None:
        _refuse_non_real(self, PID_GAINS)
        for name in PID_GAINS:
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"gain {name} must be finite and >= 0, got {v!r}")

    def to_dict(self) -> dict[str, float]:
        return dataclasses.asdict(self)


# Table 4 of the paper. Its Link2 column lists the second order as gamma_1: a typo for gamma_2.
FOHFLC_TABLE4 = HybridParams(
    Kp1=116.5261, Kr1=0.7034, Ku1=300.0, Kd1=0.9685, Kp2=51.8432, Kr2=0.1275, Ku2=0.3815,
    Kp3=165.0072, Kr3=0.1145, Ku3=0.3300, Kp4=72.1687, Kr4=0.0768, Ku4=0.4875, Kd2=6.1595,
    delta1=0.4240, gamma1=0.0001, delta2=0.8600, gamma2=0.9999,
)
IOHFLC_TABLE4 = HybridParams(
    Kp1=143.9640, Kr1=0.000100, Ku1=160.02250, Kd1=0.006343, Kp2=102.303900, Kr2=0.001919,
    Ku2=0.004482, Kp3=272.7322, Kr3=0.0007660, Ku3=0.0044820, Kp4=274.8904, Kr4=0.0001,
    Ku4=0.005235, Kd2=0.8856,
)


@dataclass(frozen=True)
class Layout:
    """How a controller kind maps to a flat parameter vector (what tuners see).

    :param kind: ``"fohflc"``, ``"iohflc"`` or ``"pid"``
    :param names: vector entries in order
    :param bounds: (d, 2) lower/upper bounds
    :param log_scale: (d,) True where the tuner should search in log10 space
    """

    kind: str
    names: tuple[str, ...]
    bounds: np.ndarray
    log_scale: np.ndarray

    @property
    def dim(self) -> int:
        return len(self.names)

    def check(self, x, name: str = "x") -> np.ndarray:
        """Validate one vector (d,) or a population (n, d); returns a float64 array."""
        a = np.asarray(x, dtype=np.float64)
        if a.shape[-1:] != (self.dim,) or a.ndim not in (1, 2):
            raise ValueError(f"{name} for {self.kind} must have shape ({self.dim},) or "
                             f"(n, {self.dim}) ({', '.join(self.names)}), got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{name} for {self.kind} must be finite")
        return a

    def to_params(self, x) -> HybridParams | PIDParams:
        v = self.check(x)
        if v.ndim != 1:
            raise ValueError(f"x must be one vector of shape ({self.dim},), got {v.shape}")
        d = dict(zip(self.names, (float(t) for t in v), strict=True))
        return PIDParams(**d) if self.kind == "pid" else HybridParams(**d)

    def to_vector(self, p: HybridParams | PIDParams) -> np.ndarray:
        return np.array([getattr(p, n) for n in self.names], dtype=np.float64)


def _layout(kind: str, names: tuple[str, ...]) -> Layout:
    b = np.array([ORDER_BOUNDS if n in ORDERS else GAIN_BOUNDS for n in names], dtype=np.float64)
    return Layout(kind, names, b, np.array([n not in ORDERS for n in names]))


LAYOUTS: dict[str, Layout] = {
    "fohflc": _layout("fohflc", HYBRID_GAINS + ORDERS),
    "iohflc": _layout("iohflc", HYBRID_GAINS),
    "pid": _layout("pid", PID_GAINS),
}


def get_layout(kind: str) -> Layout:
    try:
        return LAYOUTS[kind]
    except (KeyError, TypeError):
        raise ValueError(f"controller kind must be one of {list(LAYOUTS)}, got {kind!r}") from None


@dataclass(frozen=True)
class OperatorOptions:
    """How the fractional operators are realised (SPEC.md defaults).

    :param wb: low band edge of the Oustaloup approximation [rad/s]
    :param wh: high band edge [rad/s]
    :param n: 2n + 1 zero/pole pairs (eqs. 7-10)
    :param integral: ``"exact-dc"`` ((1/s) * Oustaloup(s^(1-delta))) or ``"plain"`` (s^-delta);
        applies to ``pi_form="integral"``
    :param coupling: ``"cross"`` (C-FOFLC of link i reads the other link's error) or ``"same"``
    :param pi_form: ``"literal"`` (eqs. 4-5 as printed: Ku y + Kd D^(1-delta) y) or
        ``"integral"`` (Ku y + Kd I^delta y), see :data:`PI_FORMS`
    """

    wb: float = 1e-3
    wh: float = 1e3
    n: int = 5
    integral: str = "exact-dc"
    coupling: str = "cross"
    pi_form: str = "literal"

    def __post_init__(self) -> None:
        if self.coupling not in COUPLINGS:
            raise ValueError(f"coupling must be one of {COUPLINGS}, got {self.coupling!r}")
        if self.pi_form not in PI_FORMS:
            raise ValueError(f"pi_form must be one of {PI_FORMS}, got {self.pi_form!r}")
        from fohflc_gym.fractional import INTEGRAL_MODES, oustaloup

        if self.integral not in INTEGRAL_MODES:
            raise ValueError(f"integral must be one of {INTEGRAL_MODES}, got {self.integral!r}")
        oustaloup(0.5, self.wb, self.wh, self.n)  # validates band and n

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


DEFAULT_OPTIONS = OperatorOptions()
