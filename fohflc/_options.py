"""Options the commands share: checked numbers, and the deployment conditions every command
takes -- ``--profile NAME`` and the individual conditions, which replace the profile's values
(``fohflc_gym.deployment``).

``fohflc tune``, ``compare-tuners``, ``simulate`` and ``evaluate`` share them, so the conditions
reach every path by the same flags::

    fohflc evaluate --policy pid ppo --profile industrial --out runs/ev
    fohflc simulate --controller pid --timing sampled --control-dt 1e-3 --profile hobby \\
        --delay 0
"""

from __future__ import annotations

import argparse
import math
from typing import Any

#: The individual flags: argparse destination -> Deployment field.
FIELDS = ("torque_rate_limit", "encoder_resolution", "encoder_bits", "sensor_noise", "delay",
          "noise_seed")


def number(kind: type, minimum: float, *, strict: bool = False, allow_inf: bool = False,
           unit: str = ""):
    """An argparse ``type``: a number ``>= minimum`` (``>`` if ``strict``), finite unless
    ``allow_inf``; argparse names the option when it refuses one."""
    what = (f"{'an integer' if kind is int else 'a number'} {'>' if strict else '>='} "
            f"{minimum:g}{unit}" + (" (or inf)" if allow_inf else ""))

    def parse(text: str):
        try:
            v = kind(text)
        except (TypeError, ValueError):
            raise argparse.ArgumentTypeError(f"must be {what}, got {text!r}") from None
        ok = not math.isnan(v) and (v > minimum if strict else v >= minimum)
        if ok and not allow_inf:
            ok = math.isfinite(v)
        if ok and allow_inf and math.isinf(v):
            ok = v > 0
        if not ok:
            raise argparse.ArgumentTypeError(f"must be {what}, got {text!r}")
        return v

    parse.__name__ = what
    return parse


def add_deployment_arguments(p: argparse.ArgumentParser,
                             title: str = "deployment conditions (sampled timing; "
                                          "fohflc_gym.deployment)") -> argparse._ArgumentGroup:
    """Add ``--profile`` and the individual conditions to ``p``; returns the group (for more
    options of the same kind)."""
    from fohflc_gym.deployment import PROFILES

    d = p.add_argument_group(title)
    d.add_argument("--profile", choices=list(PROFILES), default=None,
                   help="named sensor and actuator conditions (industrial: 16-bit encoder, "
                        "noise (5e-5 rad, 5e-3 rad/s), one-period delay, 1e4 N m/s slew; hobby: "
                        "12 bits, ten times the noise, 2e3 N m/s; ideal: sampling alone); the "
                        "flags below replace its values (default: %(default)s = ideal sensing "
                        "and actuation, the paper's)")
    d.add_argument("--torque-rate-limit", type=number(float, 0.0, strict=True, allow_inf=True,
                                                       unit=" N m/s"),
                   default=None, help="actuator slew limit [N m/s] (default: %(default)s = the "
                                      "profile's, else inf)")
    enc = d.add_mutually_exclusive_group()
    enc.add_argument("--encoder-resolution", type=number(float, 0.0, unit=" rad"), default=None,
                     help="angle quantum [rad]; 0 = none (default: %(default)s = the "
                          "profile's, else 0)")
    enc.add_argument("--encoder-bits", type=number(int, 1), default=None,
                     help="an encoder of N bits per turn: --encoder-resolution 2 pi / 2**N")
    d.add_argument("--sensor-noise", type=number(float, 0.0), nargs=2, default=None,
                   metavar=("STD_ANGLE", "STD_RATE"),
                   help="Gaussian noise std of the angles [rad] and rates [rad/s] (default: "
                        "%(default)s = the profile's, else 0 0)")
    d.add_argument("--delay", type=number(float, 0.0, unit=" s"), default=None,
                   help="measurement delay [s], a whole number of control periods (default: "
                        "%(default)s = the profile's, else 0)")
    d.add_argument("--noise-seed", type=number(int, 0), default=0,
                   help="seed of the sensor noise (the same noise for every candidate; an env "
                        "episode is reset with it)")
    return d


def deployment_spec(args: argparse.Namespace) -> dict[str, Any] | None:
    """The conditions the user asked for, as a spec for
    `fohflc_gym.deployment.Deployment.resolve` (None: ideal), not yet tied to a
    control period."""
    from fohflc_gym.deployment import encoder_resolution

    spec: dict[str, Any] = {}
    if getattr(args, "profile", None) is not None:
        spec["profile"] = args.profile
    if getattr(args, "torque_rate_limit", None) is not None:
        spec["torque_rate_limit"] = args.torque_rate_limit
    if getattr(args, "encoder_resolution", None) is not None:
        spec["encoder_resolution"] = args.encoder_resolution
    if getattr(args, "encoder_bits", None) is not None:
        spec["encoder_resolution"] = encoder_resolution(args.encoder_bits)
    if getattr(args, "sensor_noise", None) is not None:
        spec["sensor_noise"] = tuple(args.sensor_noise)
    if getattr(args, "delay", None) is not None:
        spec["delay"] = args.delay
    if getattr(args, "noise_seed", 0):
        spec["noise_seed"] = args.noise_seed
    return spec or None


def resolve_deployment(args: argparse.Namespace, timing: str, control_dt: float | None):
    """The `fohflc_gym.deployment.Deployment` of the options at ``control_dt`` [s].

    Raises
    ------
    ValueError
        conditions with ``timing="continuous"`` (they need samples), or a
        profile's delay without a control period, naming the option
    """
    from fohflc_gym.deployment import Deployment

    spec = deployment_spec(args)
    if spec is None:
        return Deployment()
    if timing == "continuous":
        dep = Deployment.resolve(spec, control_dt=1.0)  # any period: is it ideal at all?
        if not dep.ideal:
            given = ", ".join(f"--{k.replace('_', '-')}" for k in spec if k != "noise_seed")
            raise ValueError(f"{given} need timing='sampled' (--timing sampled) with a "
                             "--control-dt: in continuous timing the controller has no samples "
                             "to apply them to")
    return Deployment.resolve(spec, control_dt)
