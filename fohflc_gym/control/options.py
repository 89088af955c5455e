"""How the hybrid controllers' fractional operators are realised: :class:`OperatorOptions`."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from fohflc_gym.fractional import INTEGRAL_MODES, oustaloup

COUPLINGS = ("cross", "same")
# How the FOFLC's integrator is read. "literal": eqs. 4-5 as printed, the integrator acts on the
# increment of the fuzzy output, tau = Ku y + Kd I^delta(dy/dt) = Ku y + Kd D^(1-delta) y (for
# delta = 1: (Ku + Kd) y). "integral": the original design brief's first reading,
# tau = Ku y + Kd I^delta y.
# docs/assumptions.md shows only "literal" (with g22 = 0) brings both controllers of Table 4
# within 1.34x of the paper on both links, so it is the default.
PI_FORMS = ("literal", "integral")


@dataclass(frozen=True)
class OperatorOptions:
    """How the fractional operators are realised (docs/design.md defaults).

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
        if self.integral not in INTEGRAL_MODES:
            raise ValueError(f"integral must be one of {INTEGRAL_MODES}, got {self.integral!r}")
        oustaloup(0.5, self.wb, self.wh, self.n)  # validates band and n

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


DEFAULT_OPTIONS = OperatorOptions()
