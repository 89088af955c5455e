"""Deployment conditions of a digital controller: actuator slew, encoder, sensor noise, delay.

The paper's world has perfect sensing and an ideal actuator. A real controller reads an encoder
(angles quantised to its resolution), a rate sensor with noise, sees its measurements late, and
drives motors whose torque cannot jump. `Deployment` holds these conditions; the engine
applies them in one place (`fohflc_gym.engine.measure` and
`fohflc_gym.engine.actuate`), so ``TwoLinkArm-v0``, `fohflc_gym.evaluate.evaluate`,
`fohflc_gym.evaluate.evaluate_batch` and the tuning objective give the same numbers.

At each control sample ``j`` (time ``j * control_dt``), in this order:

1. **Encoder** (``encoder_resolution`` = q [rad], 0: none): ``theta_m = q * floor(theta / q +
   1/2)``, a mid-tread quantiser.
2. **Sensor noise** (``sensor_noise`` = (s_theta [rad], s_rate [rad/s])): ``theta_m += s_theta
   * n``, ``dtheta_m = dtheta + s_rate * n`` with standard normal ``n``, four per sample in the
   order (theta1, theta2, dtheta1, dtheta2). By default the rate comes from its own sensor (a
   tachometer or a drive's velocity estimate), not from differencing the encoder, which at
   1e-4 s would turn one count into a rate error of ``q / 1e-4`` (the filtered difference is
   the option ``velocity="encoder-filter"``, below).
3. **Delay** (``delay`` [s], a whole number ``d`` of control periods, at most
   `fohflc_gym.validation.MAX_MEMORY_SAMPLES` = 100,000 of them): the controller at sample
   ``j`` gets the measurement of sample ``j - d`` (the first one until ``j >= d``) and the
   reference at ``j``, its own.
4. The controller computes a torque, which is clipped to ``+-torque_limit``.
5. **Slew limit** (``torque_rate_limit`` = R [N m/s], ``inf``: none): the held torque moves
   by at most ``R * control_dt`` per sample from the previous one (starting at 0), a discrete
   slew limit of the zero-order hold.

Two options of the measurement path change what the controller is given (both off by default,
so a `Deployment` without them is what it always was):

- **Velocity from the encoder** (``velocity="encoder-filter"``, between steps 2 and 3): the rate
  sensor is not read (its noise draws are still made, and dropped); the rates are a first-order
  low-pass of the backward difference of the measured angles, ``v_j = a v_(j-1) + (1 - a)
  (theta_m,j - theta_m,(j-1)) / control_dt`` with ``a = exp(-velocity_cutoff * control_dt)``
  (``velocity_cutoff`` [rad/s], ``inf``: the plain difference), ``v_0 = 0`` (the arm starts
  at rest). Exact for a ramp after its transient (the difference of a ramp is its slope).
- **Delay-compensating predictor** (``predictor="model"``, after step 3): the delayed
  measurement of sample ``j - n`` (``n = min(j, d)``) is advanced to sample ``j`` on the
  designer's model (`fohflc_gym.control.model_based.DesignerModel`'s default: Table 1 with
  g22 = 0, a constant payload of 0.354365 kg, no disturbance: the designer knows neither the
  payload nor the disturbance) under the torques the actuator applied over those ``n``
  periods (after the clip and the slew limit, which the controller computes itself), by RK4
  of eq. 1 at the engine's own step ``sim_dt``, the operations of the plant's integration in
  their order: when the plant is the model and nothing is noisy or quantised, the prediction
  is the true state bit for bit. The errors are then recomputed from the prediction.

Both run where the conditions run (`fohflc_gym.engine.measure`), so every kind sees them: the
compiled kinds in the evaluator and the envs, and a learned or NMPC policy through the env's
observation.

Noise comes from a seeded generator: the env's (``reset(seed=s)``), or
``np.random.default_rng(noise_seed)`` in the evaluator, which draws the same numbers in the same
order, so an env episode reset with seed ``s`` and an evaluation with ``noise_seed=s`` agree
(without ``reset_noise_scale``, which draws from the env's generator first). Every candidate of
a batch sees the same noise (common random numbers, so tuners compare like with like).

The conditions need a sampled controller: continuous timing (the controller inside the ODE)
refuses any but the ideal ones.

Named profiles (`PROFILES`, `Deployment.from_profile`): ``industrial`` (a 16-bit
encoder, half a count of angle noise, 5 mrad/s of rate noise, a one-period delay, a 1e4 N m/s
slew), ``hobby`` (12 bits, ten times the noise, 2e3 N m/s, one period) and ``ideal`` (sampling
alone). The delay of a profile is a number of control periods, so a profile with a delay is a
`Deployment` only at a given ``control_dt``::

    from fohflc_gym.deployment import Deployment, encoder_resolution

    dep = Deployment.from_profile("industrial", control_dt=1e-3)   # delay = 1e-3 s
    dep = Deployment(encoder_resolution=encoder_resolution(14))    # 2 pi / 2**14 rad
    env = gym.make("fohflc_gym/TwoLinkArm-v0", control_dt=1e-3, **dep.env_kwargs())
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from fohflc_gym import validation as check

__all__ = ["Deployment", "IDEAL", "DEP_SIZE", "PROFILES", "PREDICTORS", "VELOCITY_SOURCES",
           "encoder_resolution"]

# Layout of the engine's float64 deployment array (fohflc_gym.engine reads these offsets).
DEP_RATE_STEP, DEP_RESOLUTION, DEP_SD_ANGLE, DEP_SD_RATE, DEP_DELAY, DEP_ACTIVE = range(6)
# The measurement-path options, after the conditions (all 0 when off: a backend that reads
# only the first six entries must check DEP_PREDICT and DEP_VELOCITY are 0): the predictor
# (1: on), the encoder velocity (1: on), its filter pole a = exp(-cutoff control_dt), the
# control period [s], the predictor's RK4 step [s] (sim_dt) and steps per period, then the
# designer's model (plant, payload table: `DesignerModel.as_array`).
DEP_PREDICT, DEP_VELOCITY, DEP_VEL_POLE, DEP_CONTROL_DT, DEP_PRED_H, DEP_PRED_NSUB = range(6, 12)
DEP_MODEL = 12
DEP_MODEL_LEN = 31   # N_PLANT_PARAMS (13) + a payload table of at most 8 breakpoints (18)
DEP_SIZE = DEP_MODEL + DEP_MODEL_LEN

#: ``predictor``: none, or the designer's model advanced over the delay.
PREDICTORS = ("none", "model")
#: ``velocity``: the rate sensor, or a low-passed difference of the encoder angle.
VELOCITY_SOURCES = ("sensor", "encoder-filter")
#: The default cutoff of the encoder velocity filter [rad/s]: 500 rad/s (80 Hz), ten times
#: the arm's closed-loop bandwidths (tens of rad/s) and below the Nyquist rate of 1e-3 s.
DEFAULT_VELOCITY_CUTOFF = 500.0

#: Named sensor and actuator conditions; ``delay_samples`` is in control periods (a digital
#: controller's computation delay is one period, whatever the period). The deployment study
#: (``fohflc study deployment``) and ``--profile NAME`` of the commands read them from here.
PROFILES: dict[str, dict[str, Any]] = {
    # a 16-bit absolute encoder per joint, angle noise of half a count, a drive's velocity
    # estimate good to 5 mrad/s, and a torque loop that slews the 40 N m range in 4 ms
    "industrial": {"encoder_bits": 16, "sensor_noise": (5e-5, 5e-3), "torque_rate_limit": 1e4,
                   "delay_samples": 1},
    # a 12-bit magnetic encoder (AS5600 class), ten times the noise, a 5x slower slew
    "hobby": {"encoder_bits": 12, "sensor_noise": (5e-4, 5e-2), "torque_rate_limit": 2e3,
              "delay_samples": 1},
    # sampling alone: no encoder, noise, delay or slew limit (what the others add to it)
    "ideal": {"encoder_bits": None, "sensor_noise": (0.0, 0.0), "torque_rate_limit": math.inf,
              "delay_samples": 0},
}


def encoder_resolution(bits: int) -> float:
    """The angle quantum of an absolute encoder of ``bits`` bits per turn: ``2 pi / 2**bits``
    [rad] (16 bits: 9.59e-5 rad).

    Parameters
    ----------
    bits
        resolution of the encoder, an integer in [1, 64]

    Raises
    ------
    ValueError
        ``bits`` is not an integer in [1, 64]
    """
    if isinstance(bits, (bool, np.bool_)) or not isinstance(bits, (int, np.integer)) \
            or not 1 <= bits <= 64:
        raise ValueError(f"bits (of the encoder per turn, --encoder-bits) must be an integer in "
                         f"[1, 64], got {bits!r}")
    return 2 * math.pi / 2 ** int(bits)


@dataclass(frozen=True)
class Deployment:
    """Sensor and actuator conditions of a sampled controller (module docstring).

    Parameters
    ----------
    torque_rate_limit
        actuator slew limit [N m/s], > 0; ``inf`` for none
    encoder_resolution
        angle quantum [rad], >= 0; 0 for none
    sensor_noise
        standard deviations (angle [rad], rate [rad/s]), >= 0
    delay
        measurement delay [s], >= 0, a whole number of control periods, at most
        `fohflc_gym.validation.MAX_MEMORY_SAMPLES` (100,000) of them (checked where the
        period is known: `delay_samples`, by the envs and the evaluator before any work)
    noise_seed
        seed of the evaluator's noise generator (the env uses its own)
    profile
        the name of the `PROFILES` entry it was made from (`from_profile`, `resolve`),
        ``None`` for conditions given field by field; a label, not a condition: it takes no
        part in equality or `to_dict`, so recorded configurations compare as before
    profile_control_dt
        the control period [s] a profile's delay was counted in (``None``: no profile, or a
        profile without a delay); a run at another period is refused (`check_period`),
        since the profile's delay of whole periods would then mean another number of them
    predictor
        ``"none"`` or ``"model"``: the delayed measurement advanced by the delay on the
        designer's model (module docstring)
    velocity
        ``"sensor"`` (the rate sensor) or ``"encoder-filter"`` (the rates from the encoder,
        low-passed backward difference; module docstring)
    velocity_cutoff
        cutoff of that filter [rad/s], > 0; ``inf`` for the plain difference
    """

    torque_rate_limit: float = math.inf
    encoder_resolution: float = 0.0
    sensor_noise: tuple[float, float] = (0.0, 0.0)
    delay: float = 0.0
    noise_seed: int = 0
    profile: str | None = field(default=None, compare=False)
    profile_control_dt: float | None = field(default=None, compare=False)
    predictor: str = "none"
    velocity: str = "sensor"
    velocity_cutoff: float = DEFAULT_VELOCITY_CUTOFF

    def __post_init__(self) -> None:
        # Validated on construction, so a Deployment that exists is a valid one.
        object.__setattr__(self, "torque_rate_limit", check.real(
            "torque_rate_limit", self.torque_rate_limit, low=0.0, allow_inf=True,
            unit="N m/s"))
        object.__setattr__(self, "encoder_resolution", check.real(
            "encoder_resolution", self.encoder_resolution, low=0.0, strict_low=False,
            unit="rad"))
        sn = self.sensor_noise
        if isinstance(sn, (str, bytes)) or not hasattr(sn, "__len__") or len(sn) != 2:
            raise ValueError("sensor_noise must be (std of angle [rad], std of rate [rad/s]), "
                             f"two numbers >= 0, got {sn!r}")
        object.__setattr__(self, "sensor_noise", (
            check.real("sensor_noise[0]", sn[0], low=0.0, strict_low=False, unit="rad"),
            check.real("sensor_noise[1]", sn[1], low=0.0, strict_low=False, unit="rad/s")))
        object.__setattr__(self, "delay", check.real("delay", self.delay, low=0.0,
                                                     strict_low=False, unit="s"))
        seed = self.noise_seed
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ValueError(f"noise_seed must be an integer >= 0, got {seed!r}")
        object.__setattr__(self, "noise_seed", int(seed))
        if self.profile is not None and self.profile not in PROFILES:
            raise ValueError(f"profile must be None or one of {list(PROFILES)}, got "
                             f"{self.profile!r}")
        if self.profile_control_dt is not None:
            object.__setattr__(self, "profile_control_dt", check.real(
                "profile_control_dt", self.profile_control_dt, low=0.0, unit="s"))
        if not isinstance(self.predictor, str) or self.predictor not in PREDICTORS:
            raise ValueError(f"predictor must be one of {list(PREDICTORS)}, got "
                             f"{self.predictor!r}")
        if not isinstance(self.velocity, str) or self.velocity not in VELOCITY_SOURCES:
            raise ValueError(f"velocity must be one of {list(VELOCITY_SOURCES)}, got "
                             f"{self.velocity!r}")
        object.__setattr__(self, "velocity_cutoff", check.real(
            "velocity_cutoff", self.velocity_cutoff, low=0.0, allow_inf=True, unit="rad/s"))

    @classmethod
    def coerce(cls, value) -> Deployment:
        """``None`` -> `IDEAL`; a dict -> ``Deployment(**dict)``; a Deployment as is."""
        if value is None:
            return IDEAL
        if isinstance(value, Deployment):
            return value
        if isinstance(value, dict):
            unknown = sorted(set(value) - set(CONDITION_FIELDS))
            if unknown:
                raise ValueError(f"deployment keys must be among "
                                 f"{sorted(CONDITION_FIELDS)}, got {unknown}")
            return cls(**value)
        raise ValueError(f"deployment must be None, a dict or a Deployment, got "
                         f"{type(value).__name__}")

    @classmethod
    def from_profile(cls, name: str, control_dt: float | None = None,
                     noise_seed: int = 0) -> Deployment:
        """The conditions of a named profile of `PROFILES`.

        Parameters
        ----------
        name
            ``"industrial"``, ``"hobby"`` or ``"ideal"``
        control_dt
            the controller's sample period [s]; needed by a profile with a
            delay (its delay is a number of control periods)
        noise_seed
            seed of the evaluator's noise generator

        Raises
        ------
        ValueError
            an unknown profile, or a profile with a delay and no ``control_dt``
        """
        if not isinstance(name, str) or name not in PROFILES:
            raise ValueError(f"profile must be one of {list(PROFILES)}, got {name!r}")
        p = PROFILES[name]
        n_delay = p["delay_samples"]
        if n_delay and control_dt is None:
            raise ValueError(f"control_dt [s] is needed for the {name!r} profile: its delay is "
                             f"{n_delay} control period{'s' if n_delay > 1 else ''}")
        delay, dt = 0.0, None
        if n_delay:
            dt = check.real("control_dt", control_dt, low=0.0, unit="s")
            delay = n_delay * dt
        bits = p["encoder_bits"]
        return cls(torque_rate_limit=p["torque_rate_limit"],
                   encoder_resolution=0.0 if bits is None else encoder_resolution(bits),
                   sensor_noise=tuple(p["sensor_noise"]), delay=delay, noise_seed=noise_seed,
                   profile=name, profile_control_dt=dt)

    @classmethod
    def resolve(cls, spec, control_dt: float | None = None) -> Deployment:
        """Conditions from what a user gave: ``None`` (ideal), a `Deployment`, a
        profile name, or a dict of fields with an optional ``"profile"`` whose values the
        other keys replace (``{"profile": "industrial", "delay": 0.0}``).

        Parameters
        ----------
        spec
            the conditions, as above
        control_dt
            the sample period [s] a profile's delay is counted in

        Raises
        ------
        ValueError
            an unknown profile or key, a profile with a delay and no
            ``control_dt``, or a field out of range (named)
        """
        if spec is None or isinstance(spec, Deployment):
            return cls.coerce(spec)
        if isinstance(spec, str):
            return cls.from_profile(spec, control_dt)
        if not isinstance(spec, dict):
            raise ValueError(f"deployment must be None, a profile name {list(PROFILES)}, a dict "
                             f"or a Deployment, got {type(spec).__name__}")
        fields = dict(spec)
        profile = fields.pop("profile", None)
        unknown = sorted(set(fields) - set(CONDITION_FIELDS))
        if unknown:
            raise ValueError(f"deployment keys must be among "
                             f"{['profile', *sorted(CONDITION_FIELDS)]}, got {unknown}")
        if profile is None:
            return cls(**fields)
        base = cls.from_profile(profile, control_dt, fields.pop("noise_seed", 0))
        # a replaced delay is the user's, in seconds: the profile's period no longer applies
        dt = None if "delay" in fields else base.profile_control_dt
        return cls(**{**base.to_dict(), "sensor_noise": base.sensor_noise, **fields,
                      "profile": profile, "profile_control_dt": dt})

    def env_kwargs(self) -> dict:
        """The conditions as keyword arguments of ``TwoLinkArm-v0`` (the env draws its noise
        from the generator of ``reset(seed=...)``, so ``noise_seed`` is not among them); the
        measurement-path options only when not their defaults."""
        kw = {"torque_rate_limit": self.torque_rate_limit,
              "encoder_resolution": self.encoder_resolution,
              "sensor_noise": self.sensor_noise, "delay": self.delay}
        kw.update(self.pipeline_dict())
        return kw

    def pipeline_dict(self) -> dict:
        """The measurement-path options that differ from their defaults (``{}``: none)."""
        return {k: getattr(self, k) for k, v in PIPELINE_DEFAULTS.items()
                if getattr(self, k) != v}

    @property
    def ideal(self) -> bool:
        """No slew limit, encoder, noise or delay, nor a measurement-path option: the
        conditions of the paper."""
        return (math.isinf(self.torque_rate_limit) and self.encoder_resolution == 0.0
                and self.sensor_noise == (0.0, 0.0) and self.delay == 0.0
                and self.predictor == "none" and self.velocity == "sensor")

    @property
    def noisy(self) -> bool:
        return self.sensor_noise != (0.0, 0.0)

    def delay_samples(self, control_dt: float) -> int:
        """``delay`` in control periods; ``ValueError`` unless it is a whole number of them, at
        most `fohflc_gym.validation.MAX_MEMORY_SAMPLES` (100,000: the ring buffer of the
        delayed measurements holds that many samples)."""
        if self.delay == 0.0:
            return 0
        check.memory_samples("delay", self.delay, control_dt)
        return check.multiple_of("delay", self.delay, control_dt, "control_dt")

    def as_array(self, control_dt: float, sim_dt: float | None = None) -> np.ndarray:
        """The engine's float64 array (layout ``DEP_*``) for a controller sampled at
        ``control_dt`` [s] on a plant integrated at ``sim_dt`` [s] (the predictor's step;
        needed with ``predictor="model"``, a whole fraction of ``control_dt``).

        Raises
        ------
        ValueError
            ``predictor="model"`` without ``sim_dt``, or a ``control_dt`` that is not a whole
            number of ``sim_dt``
        """
        d = np.zeros(DEP_SIZE)
        d[DEP_RATE_STEP] = self.torque_rate_limit * control_dt
        d[DEP_RESOLUTION] = self.encoder_resolution
        d[DEP_SD_ANGLE], d[DEP_SD_RATE] = self.sensor_noise
        d[DEP_DELAY] = self.delay_samples(control_dt)
        d[DEP_ACTIVE] = 0.0 if self.ideal else 1.0
        d[DEP_CONTROL_DT] = control_dt
        if self.velocity == "encoder-filter":
            d[DEP_VELOCITY] = 1.0
            d[DEP_VEL_POLE] = math.exp(-self.velocity_cutoff * control_dt)
        if self.predictor == "model":
            if sim_dt is None:
                raise ValueError("sim_dt [s] is needed for predictor='model': the predictor "
                                 "integrates the designer's model at the plant's RK4 step")
            n_sub = check.multiple_of("control_dt", control_dt, sim_dt, "sim_dt")
            from fohflc_gym.control.model_based import DEFAULT_MODEL  # control imports us
            model = DEFAULT_MODEL.as_array()
            d[DEP_PREDICT] = 1.0
            d[DEP_PRED_H] = sim_dt
            d[DEP_PRED_NSUB] = n_sub
            d[DEP_MODEL:DEP_MODEL + model.size] = model
        return d

    def noise_table(self, n_samples: int) -> np.ndarray:
        """Standard normals for ``n_samples`` control samples, shape (n, 4); (0, 4) without
        noise. Drawn as ``TwoLinkArm-v0`` draws them: four per sample, in order."""
        if not self.noisy:
            return np.zeros((0, 4))
        return np.random.default_rng(self.noise_seed).standard_normal((n_samples, 4))

    def check_period(self, control_dt: float) -> None:
        """Refuse a run at a period other than the one a profile's delay was counted in.

        Parameters
        ----------
        control_dt : float
            the control period [s] of the run

        Raises
        ------
        ValueError
            the conditions come from a profile with a delay made at another ``control_dt``
        """
        pdt = self.profile_control_dt
        if pdt is not None and abs(control_dt - pdt) > 1e-9 * pdt:
            raise ValueError(
                f"deployment: the {self.profile!r} profile was made at control_dt={pdt:g} s "
                f"(a delay of {self.delay / pdt:.0f} period(s)) but the run is at "
                f"control_dt={control_dt:g} s; make it with Deployment.from_profile("
                f"{self.profile!r}, control_dt={control_dt:g})")

    def to_dict(self) -> dict:
        """The conditions as a JSON-ready dict (``profile`` is a label, left out; the
        measurement-path options only when not their defaults, so records made before them
        still compare equal)."""
        d = {k: getattr(self, k) for k in CONDITION_FIELDS[:5]}
        d["sensor_noise"] = list(self.sensor_noise)
        d.update(self.pipeline_dict())
        return d


#: The measurement-path options and their defaults (recorded only when changed).
PIPELINE_DEFAULTS: dict[str, Any] = {"predictor": "none", "velocity": "sensor",
                                     "velocity_cutoff": DEFAULT_VELOCITY_CUTOFF}
#: The fields that are conditions (what `to_dict` records and a dict may give).
CONDITION_FIELDS = ("torque_rate_limit", "encoder_resolution", "sensor_noise", "delay",
                    "noise_seed", *PIPELINE_DEFAULTS)

#: The paper's conditions: nothing between the plant and the controller.
IDEAL = Deployment()
