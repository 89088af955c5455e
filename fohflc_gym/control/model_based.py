"""Model-based controller kinds: computed torque (``ctc``) and PD with gravity compensation.

The two manipulator baselines a control engineer expects beside FOHFLC (both on the ``MODEL``
kernel of `fohflc_gym.control.kernels`). With ``e = theta_ref - theta``,
``de = dtheta_ref - dtheta`` and the designer's model ``M^, c^, b^, g^`` of eq. 1:

    ctc:         tau = M^(theta) (ddtheta_ref + Kd de + Kp e + Ki int e)
                       + c^(theta, dtheta) + b^ dtheta + g^(theta)
    pd-gravity:  tau = Kp e + Kd de + g^(theta)

then the torque limit. Computed torque cancels the designer's model of the dynamics and
places the error dynamics ``e''' + Kd e'' + Kp e' + Ki e = 0`` (per link, exact only if the model
is): its gains are in 1/s^2 (Kp), 1/s^3 (Ki), 1/s (Kd). PD with gravity compensation is what
an industrial drive ships: its gains are torques (N m/rad, N m s/rad), like PID's.

The designer's model (`DesignerModel`) is a parameter of its own: the plant the designer
believes in (Table 1 unless scaled) and the payload they assume. The default is Table 1 with the
paper's gravity (g22 = 0, the plant of every scenario) and a *constant* payload in the middle of
the Fig. 2 range, (0.56699 + 0.14174) / 2 = 0.354365 kg: the designer does not know the payload.
``model="exact"`` (or `DesignerModel.exact`) is the **oracle**: the scenario's own plant
(its scale factors included) and its payload schedule, known at every instant. It is labelled
as such wherever it appears; it is not a controller one can build.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from numbers import Real
from typing import Any, cast

import numpy as np

from fohflc_gym.control.base import (
    RELAY_STEP,
    ControllerKind,
    Layout,
    check_gains,
    design_space,
    refuse_non_real,
)
from fohflc_gym.control.kernels import (
    M_INVDYN,
    M_MAX_BREAKS,
    M_PAYLOAD,
    M_PLANT,
    MODEL,
    P_LEN,
    P_LIMIT,
    RULES3,
    RULES7,
    Packed,
)
from fohflc_gym.control.options import OperatorOptions
from fohflc_gym.control.pid import KD_FACE, KP_FACE, integrator_sections
from fohflc_gym.payload import STAIRCASE_LEVELS, PayloadSchedule
from fohflc_gym.plant import PlantParams
from fohflc_gym.scenarios import PAPER_PLANT, Scenario, get_scenario

#: The designer's payload guess: the middle of the Fig. 2 range [kg].
MID_PAYLOAD = 0.5 * (STAIRCASE_LEVELS[0] + STAIRCASE_LEVELS[-1])
EXACT = "exact"


@dataclass(frozen=True)
class DesignerModel:
    """The model a model-based controller is designed on (eq. 1 with the designer's numbers).

    Parameters
    ----------
    plant : PlantParams
        The designer's plant (default: Table 1 with the scenarios' gravity, g22 = 0). Masses
        and inertias must be > 0 (`fohflc_gym.plant.PlantParams` checks).
    payload : PayloadSchedule or float
        The payload the designer assumes [kg]: a number (held constant) or a schedule of at
        most 8 breakpoints. Default: 0.354365 kg, the middle of the Fig. 2 range.
    oracle : bool
        True for the exact model of a scenario (`exact`); a label only.
    """

    plant: PlantParams = PAPER_PLANT
    # A mass in kg is accepted and turned into a constant schedule by __post_init__.
    payload: PayloadSchedule | float = field(
        default_factory=lambda: PayloadSchedule.constant(MID_PAYLOAD))
    oracle: bool = False

    def __post_init__(self) -> None:
        if not isinstance(self.plant, PlantParams):
            raise ValueError(f"DesignerModel.plant must be a PlantParams, got "
                             f"{type(self.plant).__name__}")
        pay: Any = self.payload
        if isinstance(pay, Real) and not isinstance(pay, bool):
            mass = float(pay)
            if not (np.isfinite(mass) and mass >= 0):
                raise ValueError(f"DesignerModel.payload must be finite and >= 0 kg, got {pay!r}")
            object.__setattr__(self, "payload", PayloadSchedule.constant(mass))
        elif not isinstance(pay, PayloadSchedule):
            raise ValueError(f"DesignerModel.payload must be a PayloadSchedule or a mass in kg, "
                             f"got {type(pay).__name__}")
        if len(self.schedule.times) > M_MAX_BREAKS:
            raise ValueError(f"DesignerModel.payload may hold at most {M_MAX_BREAKS} breakpoints,"
                             f" got {len(self.schedule.times)}")

    @property
    def schedule(self) -> PayloadSchedule:
        """The assumed payload as a schedule (a mass given in kg became a constant one)."""
        return cast(PayloadSchedule, self.payload)  # __post_init__ converted a mass

    @classmethod
    def exact(cls, scenario: str | Scenario) -> DesignerModel:
        """The oracle: the scenario's own plant (scaled) and payload schedule."""
        sc = get_scenario(scenario)
        return cls(sc.plant_params(), sc.payload, oracle=True)

    @classmethod
    def scaled(cls, payload: float = MID_PAYLOAD, **factors: float) -> DesignerModel:
        """Table 1 with ``m1, m2, b11, b21`` scaled by ``factors`` and an assumed ``payload``."""
        return cls(PAPER_PLANT.scaled(**factors), payload)

    def as_array(self) -> np.ndarray:
        """``(plant, payload table)`` in the ``MODEL`` kernel's layout (``p[M_PLANT:]``)."""
        out = np.zeros(P_LEN - M_PLANT)
        plant = self.plant.as_array()
        out[:plant.size] = plant
        tab = self.schedule.as_array()
        out[M_PAYLOAD - M_PLANT:M_PAYLOAD - M_PLANT + tab.size] = tab
        return out

    def label(self) -> str:
        return "exact model (oracle)" if self.oracle else "designer's model"

    def to_dict(self) -> dict:
        return {"plant": self.plant.to_dict(), "payload": self.schedule.to_dict(),
                "oracle": self.oracle}

    @classmethod
    def from_dict(cls, d: dict) -> DesignerModel:
        pay = d["payload"]
        return cls(PlantParams(**d["plant"]),
                   PayloadSchedule(tuple(pay["times"]), tuple(pay["values"]), pay["mode"],
                                   pay.get("kind", "custom")), bool(d.get("oracle", False)))


DEFAULT_MODEL = DesignerModel()


def _check_model(model) -> None:
    if not (isinstance(model, DesignerModel) or (isinstance(model, str) and model == EXACT)):
        raise ValueError(f"model must be a DesignerModel or {EXACT!r}, got {model!r}")


CTC_GAINS = ("Kp1", "Ki1", "Kd1", "Kp2", "Ki2", "Kd2")
PDG_GAINS = ("Kp1", "Kd1", "Kp2", "Kd2")


@dataclass(frozen=True)
class CTCParams:
    """Computed-torque control, per link: the error dynamics' gains and the designer's model.

    Parameters
    ----------
    Kp1, Kp2
        [1/s^2]  :param Ki1, Ki2: [1/s^3]  :param Kd1, Kd2: [1/s]
    model
        a `DesignerModel` (default: Table 1, payload 0.354365 kg) or
        ``"exact"``, the oracle resolved per scenario by the evaluator
    """

    Kp1: float
    Ki1: float
    Kd1: float
    Kp2: float
    Ki2: float
    Kd2: float
    model: DesignerModel | str = DEFAULT_MODEL

    def __post_init__(self) -> None:
        check_gains(self, CTC_GAINS)
        _check_model(self.model)

    def to_dict(self) -> dict:
        d = {n: getattr(self, n) for n in CTC_GAINS}
        d["model"] = self.model if isinstance(self.model, str) else self.model.to_dict()
        return d


@dataclass(frozen=True)
class PDGravityParams:
    """PD per link plus the designer's gravity torque g^(theta).

    Parameters
    ----------
    Kp1, Kp2
        [N m/rad]  :param Kd1, Kd2: [N m s/rad]
    model
        as in `CTCParams` (only its gravity terms are used)
    """

    Kp1: float
    Kd1: float
    Kp2: float
    Kd2: float
    model: DesignerModel | str = DEFAULT_MODEL

    def __post_init__(self) -> None:
        refuse_non_real(self, PDG_GAINS)
        check_gains(self, PDG_GAINS)
        _check_model(self.model)

    def to_dict(self) -> dict:
        d = {n: getattr(self, n) for n in PDG_GAINS}
        d["model"] = self.model if isinstance(self.model, str) else self.model.to_dict()
        return d


# A triple real pole at -20 rad/s of each link's error dynamics on the designer's model:
# (s + w)^3 = s^3 + 3w s^2 + 3w^2 s + w^3. Hand-set, not tuned.
_W = 20.0
CTC_DEFAULT = CTCParams(Kp1=3 * _W ** 2, Ki1=_W ** 3, Kd1=3 * _W,
                        Kp2=3 * _W ** 2, Ki2=_W ** 3, Kd2=3 * _W)
# PID's hand-set P and D gains (fohflc_gym.control.pid.PID_DEFAULT), gravity in place of Ki.
PDG_DEFAULT = PDGravityParams(Kp1=300.0, Kd1=6.0, Kp2=150.0, Kd2=3.0)


def pack_model(gains, model: DesignerModel | str, invdyn: bool, control_dt: float,
               torque_limit: float) -> Packed:
    """Six gains ``(Kp1, Ki1, Kd1, Kp2, Ki2, Kd2)`` and the designer's model on ``MODEL``."""
    if not isinstance(model, DesignerModel):
        raise ValueError("model='exact' is the oracle of a scenario and cannot be packed "
                         "without one: evaluate it with fohflc_gym.evaluate (which resolves it "
                         "per scenario) or pass DesignerModel.exact(scenario)")
    p = np.zeros(P_LEN)
    p[P_LIMIT] = torque_limit
    p[1:7] = gains
    p[M_INVDYN] = 1.0 if invdyn else 0.0
    p[M_PLANT:] = model.as_array()
    sec, sos = integrator_sections(control_dt)
    return Packed(MODEL, (p, sec, sos, RULES7, RULES3), 2, 2)


def pack_ctc(params: CTCParams, options: OperatorOptions, control_dt: float,
             torque_limit: float, sampled: bool) -> Packed:
    return pack_model([params.Kp1, params.Ki1, params.Kd1, params.Kp2, params.Ki2, params.Kd2],
                      params.model, True, control_dt, torque_limit)


def pack_pd_gravity(params: PDGravityParams, options: OperatorOptions, control_dt: float,
                    torque_limit: float, sampled: bool) -> Packed:
    return pack_model([params.Kp1, 0.0, params.Kd1, params.Kp2, 0.0, params.Kd2],
                      params.model, False, control_dt, torque_limit)


def for_scenario(params, scenario):
    """``params`` with ``model="exact"`` replaced by the scenario's exact model (the oracle)."""
    if params.model == EXACT:
        return dataclasses.replace(params, model=DesignerModel.exact(scenario))
    return params


def _bounds(kind: str, names, params_class, bounds: dict) -> Layout:
    b = np.array([bounds[n[:-1]] for n in names], dtype=np.float64)
    return Layout(kind, tuple(names), b, np.ones(len(names), dtype=bool), params_class)


# Log-scaled search boxes. CTC's gains are rates of the error dynamics, not torques: up to a
# bandwidth of 1e3 rad/s (Kp = w^2 = 1e6), far beyond what 20 N m can follow. PD-gravity's
# are torques per radian, PID's box (fohflc_gym.control.base.GAIN_BOUNDS), so the two differ
# only by gravity compensation in place of integral action.
CTC_BOUNDS = {"Kp": (1e-2, 1e6), "Ki": (1e-4, 1e9), "Kd": (1e-2, 1e4)}
PDG_BOUNDS = {"Kp": (1e-4, 300.0), "Kd": (1e-4, 300.0)}

# The fair study's search boxes (fohflc_gym.control.base.DesignSpace). CTC's gains place the
# error dynamics' poles, so its faces are bandwidths: a triple pole at w has Kd = 3 w,
# Kp = 3 w^2, Ki = w^3; from w = 3e-3 rad/s (a 333 s time constant, 80x the run: the term is
# off) to the Nyquist limit of the 1e-4 s RK4 step, pi / 1e-4 s (a faster pole the
# simulation cannot represent, nor any drive sampled at or below 10 kHz).
W_OFF, W_NYQUIST = 3e-3, np.pi / RELAY_STEP
_CTC_OFF = f"term off (pole below {W_OFF:g} rad/s)"
_CTC_TOP = f"Nyquist: a triple pole at pi / {RELAY_STEP:g} s"
_CTC_ROW = {"Kp": (3 * W_OFF ** 2, 3 * W_NYQUIST ** 2, True, _CTC_OFF, _CTC_TOP),
            "Ki": (W_OFF ** 3, W_NYQUIST ** 3, True, _CTC_OFF, _CTC_TOP),
            "Kd": (3 * W_OFF, 3 * W_NYQUIST, True, _CTC_OFF, _CTC_TOP)}
CTC_SPACE = design_space([_CTC_ROW[n[:-1]] for n in CTC_GAINS])
# PD+gravity's gains are PID's P and D (torques per radian): PID's faces (fohflc_gym.control.pid).
_OFF = "term off (< 1e-4 N m at a unit error)"
PDG_SPACE = design_space([(1e-4, KP_FACE[0], True, _OFF, KP_FACE[1]) if n.startswith("Kp")
                          else (1e-4, KD_FACE[0], True, _OFF, KD_FACE[1]) for n in PDG_GAINS])

CTC_KIND = ControllerKind(
    name="ctc", label="CTC", params_class=CTCParams,
    layout=_bounds("ctc", CTC_GAINS, CTCParams, CTC_BOUNDS),
    kernel=MODEL, packer=pack_ctc, default_params=CTC_DEFAULT, design_space=CTC_SPACE,
    color="tab:olive", baseline=True,
    summary="Computed-torque control (inverse dynamics on the designer's model plus PID on the "
            "error dynamics, 6 gains).",
    no_paper="the paper has no computed-torque controller; use CTC() for the hand-set default "
             "(triple pole at -20 rad/s) or tune it with `fohflc tune --controller ctc`",
    for_scenario=for_scenario)

PDG_KIND = ControllerKind(
    name="pd-gravity", label="PDGravity", params_class=PDGravityParams,
    layout=_bounds("pd-gravity", PDG_GAINS, PDGravityParams, PDG_BOUNDS),
    kernel=MODEL, packer=pack_pd_gravity, default_params=PDG_DEFAULT,
    design_space=PDG_SPACE, display="PD+gravity", color="tab:cyan", baseline=True,
    summary="PD per link with gravity compensation from the designer's model (4 gains).",
    no_paper="the paper has no PD with gravity compensation; use PDGravity() for the hand-set "
             "default or tune it with `fohflc tune --controller pd-gravity`",
    for_scenario=for_scenario)
