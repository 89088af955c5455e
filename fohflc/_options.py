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
    from fohflc_gym.deployment import PREDICTORS, VELOCITY_SOURCES

    d.add_argument("--predictor", choices=list(PREDICTORS), default=None,
                   help="model: advance the delayed measurement over the delay on the "
                        "designer's model with the applied torques (default: %(default)s = "
                        "none)")
    d.add_argument("--velocity", choices=list(VELOCITY_SOURCES), default=None,
                   help="where the measured rates come from: the rate sensor, or a low-passed "
                        "difference of the encoder angle (default: %(default)s = sensor)")
    d.add_argument("--velocity-cutoff", type=number(float, 0.0, strict=True, allow_inf=True,
                                                     unit=" rad/s"),
                   default=None, help="cutoff of the encoder velocity filter [rad/s]; inf: "
                                      "the plain difference (default: %(default)s = 500)")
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
    for name in ("predictor", "velocity", "velocity_cutoff"):
        if getattr(args, name, None) is not None:
            spec[name] = getattr(args, name)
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


# -- the options every command and study shares: one builder each ------------------------------

#: ``--control-dt``'s one parser: a control period > 0 [s] (whole RK4 steps: checked where the
#: scenario's step is known, `fohflc_gym.validation.control_dt`).
CONTROL_DT = number(float, 0.0, strict=True, unit=" s")
#: ``--torque-limit``'s one parser: a limit > 0 [N m], or inf for none.
TORQUE_LIMIT = number(float, 0.0, strict=True, allow_inf=True, unit=" N m")


def add_output_arguments(p: argparse.ArgumentParser, default: str | None, *,
                         resume: str | None = None, overwrite: str = "replace the outputs "
                         "of an earlier run in --out", out_help: str = "output folder",
                         type: Any = None, required: bool = False) -> None:
    """``--out``, ``--overwrite`` and (if ``resume`` names what it does) ``--resume``, the
    last two mutually exclusive.

    Parameters
    ----------
    p : argparse.ArgumentParser
        The command's parser.
    default : str or None
        ``--out``'s default.
    resume : str, optional
        ``--resume``'s help (None: the command cannot resume, and has no such flag).
    overwrite : str
        ``--overwrite``'s help.
    out_help : str
        ``--out``'s help.
    type : callable, optional
        ``--out``'s argparse type (e.g. `pathlib.Path`).
    required : bool
        ``--out`` must be given.
    """
    kw: dict[str, Any] = {"required": True} if required else {"default": default}
    if type is not None:
        kw["type"] = type
    p.add_argument("--out", help=out_help, **kw)
    g = p.add_mutually_exclusive_group()
    if resume is not None:
        g.add_argument("--resume", action="store_true", help=resume)
    g.add_argument("--overwrite", action="store_true", help=overwrite)


def add_control_dt(p: argparse.ArgumentParser | argparse._ArgumentGroup, help: str,
                   default: float | None = None, required: bool = False) -> None:
    """``--control-dt``, parsed by `CONTROL_DT`."""
    kw: dict[str, Any] = {"required": True} if required else {"default": default}
    p.add_argument("--control-dt", type=CONTROL_DT, help=help, **kw)


def add_torque_limit(p: argparse.ArgumentParser | argparse._ArgumentGroup,
                     help: str = "actuator saturation |tau_i| <= limit [N m]; inf = "
                                 "unlimited, the paper's world (default: %(default)s, the "
                                 "env's)", default: float | None = None) -> None:
    """``--torque-limit``, parsed by `TORQUE_LIMIT` (default: the env's 20 N m)."""
    from fohflc_gym.validation import DEFAULT_TORQUE_LIMIT

    p.add_argument("--torque-limit", type=TORQUE_LIMIT, help=help,
                   default=DEFAULT_TORQUE_LIMIT if default is None else default)


def add_budget(p: argparse.ArgumentParser, default: Any, minimum: int = 25,
               what: str = "evaluations per tune", required: bool = False) -> None:
    """``--budget``: a name of `fohflc.studies.toolkit.BUDGETS` (one meaning everywhere) or a
    number of evaluations ``>= minimum``; the command parses it with
    `fohflc.studies.toolkit.parse_budget` (so that its refusal is one line with exit code 2)."""
    from fohflc.studies.toolkit import BUDGETS

    names = ", ".join(f"{k} ({v})" for k, v in BUDGETS.items())
    kw: dict[str, Any] = {"required": True} if required else {"default": default}
    p.add_argument("--budget", help=f"{what}: {names} or a number >= {minimum}", **kw)


class _DeprecatedQuiet(argparse.Action):
    """``--no-progress-bar``: the old spelling of ``--quiet``, with a warning."""

    def __init__(self, option_strings, dest, **kwargs) -> None:
        kwargs.pop("nargs", None)
        super().__init__(option_strings, dest, nargs=0, **kwargs)

    def __call__(self, parser, namespace, values, option_string=None) -> None:
        import warnings

        warnings.warn(f"{option_string} is deprecated; use --quiet (the same: no progress "
                      "bar)", FutureWarning, stacklevel=2)
        setattr(namespace, self.dest, True)


def add_progress(p: argparse.ArgumentParser) -> None:
    """``--quiet`` (no progress bar), and ``--no-progress-bar``, its hidden deprecated alias."""
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--no-progress-bar", dest="quiet", action=_DeprecatedQuiet, default=False,
                   help=argparse.SUPPRESS)


def add_executor(p: argparse.ArgumentParser, what: str = "each batch") -> None:
    """Add ``--executor``: where the work runs (`tuners.executors.make_executor`).

    Parameters
    ----------
    p : argparse.ArgumentParser
        The command's parser.
    what : str
        What the executor's workers get, in words (``"each batch"``, ``"whole cells"``).
    """
    p.add_argument("--executor", default=None,
                   help=f"where {what} runs: none, processes[:N], threads[:N], dask-local[:N], "
                        "or a Dask scheduler address tcp://host:port (default: %(default)s = "
                        "in-process, all cores)")


def add_kind_module(p: argparse.ArgumentParser) -> None:
    """``--kind-module``: register the controller kinds of a module or ``.py`` file.

    `fohflc.cli.main` (and a study's standalone parser) load them before the parser is built
    (`preload_kind_modules`), so the command's kind choices and ``--help`` list them.

    Parameters
    ----------
    p : argparse.ArgumentParser
        The command's parser.
    """
    p.add_argument("--kind-module", action="append", default=None, metavar="FILE|MOD[:NAME]",
                   help="register the controller kinds of a .py file or an importable module "
                        "(every fohflc_gym.control.ControllerKind it defines at module level, "
                        "or only NAME) before the command, without packaging it; repeatable")


def preload_kind_modules(argv: list[str]) -> list[str]:
    """Register the kinds of every ``--kind-module`` in ``argv`` (`fohflc_gym.control.load_module`).

    Parameters
    ----------
    argv : list of str
        The command line.

    Returns
    -------
    list of str
        The kinds registered.

    Raises
    ------
    ValueError
        A module that does not import or defines no kind (`fohflc_gym.control.load_module`).
    """
    pre = argparse.ArgumentParser(add_help=False, allow_abbrev=False)
    pre.add_argument("--kind-module", action="append", default=[])
    known, _ = pre.parse_known_args(argv)
    names: list[str] = []
    if known.kind_module:
        from fohflc_gym.control import load_module

        for spec in known.kind_module:
            names += load_module(spec)
    return names
