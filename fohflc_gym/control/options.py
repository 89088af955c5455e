"""How the hybrid controllers' fractional operators are realised: `OperatorOptions`."""

from __future__ import annotations

import dataclasses
import warnings
from dataclasses import dataclass
from typing import Literal

from fohflc_gym.fractional import INTEGRAL_MODES, oustaloup

#: The values of `INTEGRAL_MODES`, as a type (what `FractionalOperator` accepts)
IntegralMode = Literal["exact-dc", "plain"]

COUPLINGS = ("cross", "same")
# How the FOFLC's integrator is read. "literal": eqs. 4-5 as printed, the integrator acts on the
# increment of the fuzzy output, tau = Ku y + Kd I^delta(dy/dt) = Ku y + Kd D^(1-delta) y (for
# delta = 1: (Ku + Kd) y). "integral": the original design brief's first reading,
# tau = Ku y + Kd I^delta y.
# docs/assumptions.md shows only "literal" (with g22 = 0) brings both controllers of Table 4
# within 1.34x of the paper on both links, so it is the default.
PI_FORMS = ("literal", "integral")
#: How a sampled controller discretises its fractional operators: Tustin of the Oustaloup
#: approximation (the default, the continuous design sampled), or Grunwald-Letnikov with a
#: finite memory (the short-memory principle); continuous timing always uses Oustaloup.
FO_DISCRETIZATIONS = ("tustin-oustaloup", "grunwald-letnikov")
#: Where the hybrid controllers' derivatives D^gamma e come from in sampled timing. "mixed" (the
#: paper's realisation, the default): an order of exactly 1 reads the rate sensor (de), any
#: other order filters the measured angle's error e. "rate": every order from the rate sensor,
#: D^gamma e = I^(1-gamma) de (an order of 1: de itself). "angle": every order from the angle,
#: an order of 1 by the backward difference (1 - z^-1)/dt of e. Continuous timing has no
#: sensors: there D^gamma e and I^(1-gamma) de are one operator, and "angle" is "mixed".
DERIVATIVE_SOURCES = ("mixed", "rate", "angle")
#: The old spelling of `FO_DISCRETIZATIONS` (public names spell -ize, as ``minimize`` and
#: ``randomize`` do); kept as an alias.
FO_DISCRETISATIONS = FO_DISCRETIZATIONS


@dataclass(frozen=True, init=False)
class OperatorOptions:
    """How the fractional operators are realised (docs/design.md defaults).

    Parameters
    ----------
    wb
        low band edge of the Oustaloup approximation [rad/s]
    wh
        high band edge [rad/s]
    n
        2n + 1 zero/pole pairs (eqs. 7-10)
    integral
        ``"exact-dc"`` ((1/s) * Oustaloup(s^(1-delta))) or ``"plain"`` (s^-delta);
        applies to ``pi_form="integral"``
    coupling
        ``"cross"`` (C-FOFLC of link i reads the other link's error) or ``"same"``
    pi_form
        ``"literal"`` (eqs. 4-5 as printed: Ku y + Kd D^(1-delta) y) or
        ``"integral"`` (Ku y + Kd I^delta y), see `PI_FORMS`
    fo_discretization
        sampled timing's realisation of the fractional operators,
        ``"tustin-oustaloup"`` or ``"grunwald-letnikov"`` (`FO_DISCRETIZATIONS`)
    gl_memory
        Grunwald-Letnikov memory length [s] (``N = round(gl_memory /
        control_dt)`` past samples), >= the control period and at most
        `fohflc_gym.validation.MAX_MEMORY_SAMPLES` (100,000) of them: each sample sums all N
        past inputs, so the cap bounds both the memory and the work (10 s at 1e-4 s, 100 s at
        1e-3 s). The period is known only when a sampled controller is packed, so the evaluator
        and the policies check it then, before any simulation, with a ``ValueError`` naming
        ``gl_memory``, its value and the cap.
    derivative_source
        where D^gamma e comes from in sampled timing: ``"mixed"`` (order 1 from the rate
        sensor, other orders from the angle), ``"rate"`` (all from the rate sensor,
        I^(1-gamma) de) or ``"angle"`` (all from the angle), see `DERIVATIVE_SOURCES`
    fo_discretisation
        the old spelling of ``fo_discretization``: accepted with a ``FutureWarning``
        (records keep either key: `from_dict` reads both)
    """

    wb: float = 1e-3
    wh: float = 1e3
    n: int = 5
    integral: IntegralMode = "exact-dc"
    coupling: str = "cross"
    pi_form: str = "literal"
    fo_discretization: str = "tustin-oustaloup"
    gl_memory: float = 1.0
    derivative_source: str = "mixed"

    def __init__(self, wb: float = 1e-3, wh: float = 1e3, n: int = 5,
                 integral: IntegralMode = "exact-dc", coupling: str = "cross",
                 pi_form: str = "literal", fo_discretization: str = "tustin-oustaloup",
                 gl_memory: float = 1.0, derivative_source: str = "mixed", *,
                 fo_discretisation: str | None = None) -> None:
        # written out (init=False) for the keyword of the old spelling
        if fo_discretisation is not None:
            warnings.warn("OperatorOptions(fo_discretisation=...) is now spelled "
                          "fo_discretization=...", FutureWarning, stacklevel=2)
            if fo_discretization not in ("tustin-oustaloup", fo_discretisation):
                raise ValueError("give fo_discretization or its old spelling "
                                 "fo_discretisation, not both")
            fo_discretization = fo_discretisation
        for name, value in (("wb", wb), ("wh", wh), ("n", n), ("integral", integral),
                            ("coupling", coupling), ("pi_form", pi_form),
                            ("fo_discretization", fo_discretization),
                            ("gl_memory", gl_memory),
                            ("derivative_source", derivative_source)):
            object.__setattr__(self, name, value)
        self.__post_init__()

    @property
    def fo_discretisation(self) -> str:
        """The old spelling of ``fo_discretization`` (with a ``FutureWarning``)."""
        warnings.warn("OperatorOptions.fo_discretisation is now spelled fo_discretization",
                      FutureWarning, stacklevel=2)
        return self.fo_discretization

    def __post_init__(self) -> None:
        if self.fo_discretization not in FO_DISCRETIZATIONS:
            raise ValueError(f"fo_discretization must be one of {FO_DISCRETIZATIONS}, got "
                             f"{self.fo_discretization!r}")
        gm = self.gl_memory
        if isinstance(gm, bool) or not isinstance(gm, (int, float)) or not 0 < gm < float("inf"):
            raise ValueError(f"gl_memory must be a finite number > 0 s, got {gm!r}")
        if not isinstance(self.derivative_source, str) \
                or self.derivative_source not in DERIVATIVE_SOURCES:
            raise ValueError(f"derivative_source must be one of {DERIVATIVE_SOURCES}, got "
                             f"{self.derivative_source!r}")
        if self.coupling not in COUPLINGS:
            raise ValueError(f"coupling must be one of {COUPLINGS}, got {self.coupling!r}")
        if self.pi_form not in PI_FORMS:
            raise ValueError(f"pi_form must be one of {PI_FORMS}, got {self.pi_form!r}")
        if self.integral not in INTEGRAL_MODES:
            raise ValueError(f"integral must be one of {INTEGRAL_MODES}, got {self.integral!r}")
        oustaloup(0.5, self.wb, self.wh, self.n)  # validates band and n

    def to_dict(self) -> dict:
        """The options as a JSON-ready dict (the Grunwald-Letnikov fields only when used, the
        derivative source only when not ``"mixed"``)."""
        d = dataclasses.asdict(self)
        if self.fo_discretization == "tustin-oustaloup":
            # the fields GL added, left out when unused: records and checkpoints made before
            # them still describe the same options
            del d["fo_discretization"], d["gl_memory"]
        if self.derivative_source == "mixed":
            del d["derivative_source"]  # left out when the default, as above
        return d

    @classmethod
    def from_dict(cls, d: dict) -> OperatorOptions:
        """Options from a record's dict (`to_dict`), either spelling of the discretization.

        Parameters
        ----------
        d : dict
            fields of `OperatorOptions`; ``fo_discretisation``, the key of records written
            before the -ize spelling, is read as ``fo_discretization``

        Returns
        -------
        OperatorOptions
        """
        d = dict(d)
        if "fo_discretisation" in d:
            d.setdefault("fo_discretization", d.pop("fo_discretisation"))
        return cls(**d)




DEFAULT_OPTIONS = OperatorOptions()
