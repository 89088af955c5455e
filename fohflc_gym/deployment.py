"""Deployment conditions of a digital controller: actuator slew, encoder, sensor noise, delay.

The paper's world has perfect sensing and an ideal actuator. A real controller reads an encoder
(angles quantised to its resolution), a rate sensor with noise, sees its measurements late, and
drives motors whose torque cannot jump. :class:`Deployment` holds these conditions; the engine
applies them in one place (:func:`fohflc_gym.engine.measure` and
:func:`fohflc_gym.engine.actuate`), so ``TwoLinkArm-v0``, :func:`fohflc_gym.evaluate.evaluate`,
:func:`~fohflc_gym.evaluate.evaluate_batch` and the tuning objective give the same numbers.

At each control sample ``j`` (time ``j * control_dt``), in this order:

1. **Encoder** (``encoder_resolution`` = q [rad], 0: none): ``theta_m = q * floor(theta / q +
   1/2)``, a mid-tread quantiser.
2. **Sensor noise** (``sensor_noise`` = (s_theta [rad], s_rate [rad/s])): ``theta_m += s_theta
   * n``, ``dtheta_m = dtheta + s_rate * n`` with standard normal ``n``, four per sample in the
   order (theta1, theta2, dtheta1, dtheta2). The rate comes from its own sensor (a tachometer
   or a drive's velocity estimate), not from differencing the encoder, which at 1e-4 s would
   turn one count into a rate error of ``q / 1e-4``.
3. **Delay** (``delay`` [s], a whole number ``d`` of control periods): the controller at
   sample ``j`` gets the measurement of sample ``j - d`` (the first one until ``j >= d``) and
   the reference at ``j``, its own.
4. The controller computes a torque, which is clipped to ``+-torque_limit``.
5. **Slew limit** (``torque_rate_limit`` = R [N m/s], ``inf``: none): the held torque moves
   by at most ``R * control_dt`` per sample from the previous one (starting at 0), a discrete
   slew limit of the zero-order hold.

Noise comes from a seeded generator: the env's (``reset(seed=s)``), or
``np.random.default_rng(noise_seed)`` in the evaluator, which draws the same numbers in the same
order, so an env episode reset with seed ``s`` and an evaluation with ``noise_seed=s`` agree
(without ``reset_noise_scale``, which draws from the env's generator first). Every candidate of
a batch sees the same noise (common random numbers, so tuners compare like with like).

The conditions need a sampled controller: continuous timing (the controller inside the ODE)
refuses any but the ideal ones.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from fohflc_gym import validation as check

__all__ = ["Deployment", "IDEAL", "DEP_SIZE"]

# Layout of the engine's float64 deployment array (fohflc_gym.engine reads these offsets).
DEP_RATE_STEP, DEP_RESOLUTION, DEP_SD_ANGLE, DEP_SD_RATE, DEP_DELAY, DEP_ACTIVE = range(6)
DEP_SIZE = 6


@dataclass(frozen=True)
class Deployment:
    """Sensor and actuator conditions of a sampled controller (module docstring).

    :param torque_rate_limit: actuator slew limit [N m/s], > 0; ``inf`` for none
    :param encoder_resolution: angle quantum [rad], >= 0; 0 for none
    :param sensor_noise: standard deviations (angle [rad], rate [rad/s]), >= 0
    :param delay: measurement delay [s], >= 0, a whole number of control periods
    :param noise_seed: seed of the evaluator's noise generator (the env uses its own)
    """

    torque_rate_limit: float = math.inf
    encoder_resolution: float = 0.0
    sensor_noise: tuple[float, float] = (0.0, 0.0)
    delay: float = 0.0
    noise_seed: int = 0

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

    @classmethod
    def coerce(cls, value) -> Deployment:
        """``None`` -> :data:`IDEAL`; a dict -> ``Deployment(**dict)``; a Deployment as is."""
        if value is None:
            return IDEAL
        if isinstance(value, Deployment):
            return value
        if isinstance(value, dict):
            unknown = sorted(set(value) - set(cls.__dataclass_fields__))
            if unknown:
                raise ValueError(f"deployment keys must be among "
                                 f"{sorted(cls.__dataclass_fields__)}, got {unknown}")
            return cls(**value)
        raise ValueError(f"deployment must be None, a dict or a Deployment, got "
                         f"{type(value).__name__}")

    @property
    def ideal(self) -> bool:
        """No slew limit, encoder, noise or delay: the conditions of the paper."""
        return (math.isinf(self.torque_rate_limit) and self.encoder_resolution == 0.0
                and self.sensor_noise == (0.0, 0.0) and self.delay == 0.0)

    @property
    def noisy(self) -> bool:
        return self.sensor_noise != (0.0, 0.0)

    def delay_samples(self, control_dt: float) -> int:
        """``delay`` in control periods; ``ValueError`` unless it is a whole number of them."""
        if self.delay == 0.0:
            return 0
        return check.multiple_of("delay", self.delay, control_dt, "control_dt")

    def as_array(self, control_dt: float) -> np.ndarray:
        """The engine's float64 array (layout ``DEP_*``) for a controller sampled at
        ``control_dt`` [s]."""
        d = np.zeros(DEP_SIZE)
        d[DEP_RATE_STEP] = self.torque_rate_limit * control_dt
        d[DEP_RESOLUTION] = self.encoder_resolution
        d[DEP_SD_ANGLE], d[DEP_SD_RATE] = self.sensor_noise
        d[DEP_DELAY] = self.delay_samples(control_dt)
        d[DEP_ACTIVE] = 0.0 if self.ideal else 1.0
        return d

    def noise_table(self, n_samples: int) -> np.ndarray:
        """Standard normals for ``n_samples`` control samples, shape (n, 4); (0, 4) without
        noise. Drawn as ``TwoLinkArm-v0`` draws them: four per sample, in order."""
        if not self.noisy:
            return np.zeros((0, 4))
        return np.random.default_rng(self.noise_seed).standard_normal((n_samples, 4))

    def to_dict(self) -> dict:
        d = asdict(self)
        d["sensor_noise"] = list(self.sensor_noise)
        return d


#: The paper's conditions: nothing between the plant and the controller.
IDEAL = Deployment()
