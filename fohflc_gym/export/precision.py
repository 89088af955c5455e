"""Where a float export is known to fail: the measured cases, and the cause they share.

``benchmarks/export_timing.py`` ran every kind in double and in float at 1e-4, 1e-3 and 1e-2 s
(``docs/results/export/float_vs_double.json``); the runs it flags (more than 1 % of the COF lost)
are `FLOAT_EVIDENCE`, copied here so an installed package can warn without the repository's
docs (a test keeps the copy equal to the committed file). The worst of them has a structural
cause that also holds at periods nobody measured: rounding a Tustin second-order section's
``a1``, ``a2`` to float can put its slow pole on (or outside) the unit circle, so a fractional
operator becomes an integrator and the error drifts; `float_hazard` checks that on the
controller being exported.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fohflc_gym.control.kernels import HYBRID, Packed

#: The committed measurement `FLOAT_EVIDENCE` is copied from (repository-relative).
FLOAT_EVIDENCE_FILE = "docs/results/export/float_vs_double.json"


@dataclass(frozen=True)
class FloatEvidence:
    """One measured case where the float export lost more than 1 % of the double one's COF."""

    kind: str
    fo_discretization: str | None  # the record's key: fo_discretisation
    period: float
    gains: str
    cof_double: float
    cof_float: float

    @property
    def change(self) -> float:
        """Relative COF change of float against double."""
        return self.cof_float / self.cof_double - 1.0


#: The flagged runs of `FLOAT_EVIDENCE_FILE`.
FLOAT_EVIDENCE = (
    FloatEvidence("fohflc", "tustin-oustaloup", 0.0001, "paper (Table 4)",
                  0.005137799639310013, 60.630860248729164),
    FloatEvidence("fohflc", "tustin-oustaloup", 0.001, "paper (Table 4)",
                  0.11578037435410216, 0.11826910518531282),
    FloatEvidence("iohflc", None, 0.01, "tuned at 10 ms (agents/models)",
                  0.02809311215993802, 0.029602882695073766),
    FloatEvidence("ctc", None, 0.01, "tuned at 10 ms (agents/models)",
                  0.007485683176509252, 0.0076445995752678336),
)


def _same_period(a: float, b: float) -> bool:
    return math.isclose(a, b, rel_tol=1e-9, abs_tol=0.0)


def _stable(a1: np.ndarray, a2: np.ndarray) -> np.ndarray:
    """Both roots of ``z^2 + a1 z + a2`` strictly inside the unit circle (Jury's test)."""
    return (np.abs(a2) < 1.0) & (1.0 + a1 + a2 > 0.0) & (1.0 - a1 + a2 > 0.0)


def unstable_float_sections(packed: Packed) -> tuple[int, int]:
    """``(n, total)``: of the ``total`` Tustin sections of a hybrid controller's operators,
    the ``n`` that are stable in double but whose poles lie on or outside the unit circle once
    ``a1``, ``a2`` are rounded to float ((0, 0) for the other kernels).

    Parameters
    ----------
    packed
        a controller packed for sampled timing with Tustin sections (a Grunwald-Letnikov
        controller's rows are weights, not sections: do not pass one)

    Returns
    -------
    tuple of int
        the sections float rounding destabilises, and all sections
    """
    if packed.kind != HYBRID or int(packed.n_sos) == 0:
        return 0, 0
    sos = np.asarray(packed.ctrl[2], dtype=np.float64).reshape(-1, 6)
    a1, a2 = sos[:, 4], sos[:, 5]
    f1 = a1.astype(np.float32).astype(np.float64)
    f2 = a2.astype(np.float32).astype(np.float64)
    return int(np.sum(_stable(a1, a2) & ~_stable(f1, f2))), int(sos.shape[0])


def float_hazard(packed: Packed, kind: str, fo_discretization: str | None,
                 control_dt: float) -> str | None:
    """Why a float export of this controller is known to fail, in one line; None if it is not.

    Parameters
    ----------
    packed
        the controller as packed for sampled timing at ``control_dt``
    kind
        its kind's registered name
    fo_discretization
        its fractional operators' discretisation (None for kinds without them)
    control_dt
        the export's control period [s]

    Returns
    -------
    str or None
        a measured case of `FLOAT_EVIDENCE` at this kind and period (with its COF in double
        and in float and the file it comes from), else the count of operator sections that
        float rounding makes marginal or unstable, else None
    """
    for e in FLOAT_EVIDENCE:
        if e.kind == kind and e.fo_discretization == fo_discretization \
                and _same_period(e.period, control_dt):
            what = kind + (f" ({fo_discretization})" if fo_discretization else "")
            return (f"float at control_dt = {control_dt:g} s is known to degrade {what}: "
                    f"measured COF {e.cof_float:.4g} in float against {e.cof_double:.4g} "
                    f"in double ({100 * e.change:+.3g} %, {e.gains} gains; {FLOAT_EVIDENCE_FILE}); "
                    "use --precision double")
    if fo_discretization == "grunwald-letnikov":
        return None  # no sections: its float run survived at every measured period
    bad, total = unstable_float_sections(packed)
    if bad:
        return (f"float at control_dt = {control_dt:g} s puts the poles of {bad} of {total} "
                "operator sections on or outside |z| = 1 (the fractional operators become "
                "integrators; measured at 0.0001 s: COF 60.6 instead of 0.00514, "
                f"{FLOAT_EVIDENCE_FILE}); use --precision double or --fo-discretization "
                "grunwald-letnikov")
    return None


__all__ = ["FLOAT_EVIDENCE", "FLOAT_EVIDENCE_FILE", "FloatEvidence", "float_hazard",
           "unstable_float_sections"]
