"""Gains -> policy, one owner: read a gains file or mapping and build the classical policy.

A gains file is JSON ``{"kind": ..., "params": {name: value}, "options": {...}}`` (what
``fohflc tune`` and ``python -m agents.rl.tuning`` write; ``"options"`` is optional). Gains come
as one of

- ``"paper"``: the paper's parameters (Table 4); ValueError for a kind the paper gives none of
  (PID: "the paper gives no PID gains ...");
- ``"default"``: the kind's default parameters (the paper's where it gives them, else the
  kind's hand-set ones);
- ``"tuned"``: the gains shipped in ``agents/models/`` (or committed under ``docs/results``)
  tuned at ``control_dt`` under a profile (`tuned_gains_path`; ideal sensing by default);
- a path to a gains file, or a ``{name: value}`` mapping (``"__options__"`` may hold operator
  options).

A gains file records the conditions it was tuned under, ``"tuned_under"``: timing, control
period, profile, the `fohflc_gym.deployment.Deployment` and the torque limit (`tuned_under`,
`gains_conditions`); `conditions_mismatch` says when gains are judged under others.

`policy_from_gains` serves ``fohflc simulate --gains`` and the RL comparison
(`classical_policy`).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from agents.classical import SampledController, policy_class
from fohflc_gym import validation as check
from fohflc_gym.control import KINDS, ControllerKind, get_kind
from fohflc_gym.control.options import DEFAULT_OPTIONS, OperatorOptions
from fohflc_gym.deployment import IDEAL, PROFILES, Deployment
from fohflc_gym.provenance import display_path
from fohflc_gym.validation import DEFAULT_TORQUE_LIMIT

MODELS_DIR = Path(__file__).resolve().parent / "models"
#: The words `policy_from_gains` takes besides a file or a mapping.
GAINS_WORDS = ("paper", "default", "tuned")


#: Committed tuned gains besides the shipped ones (present in a source checkout only): the
#: model-based baselines and the base FOHFLC tuned under the ``industrial`` profile.
COMMITTED_GAINS_DIRS = (MODELS_DIR.parents[1] / "docs" / "results" / "deployment" / "gains",
                        MODELS_DIR.parents[1] / "docs" / "results" / "rl" / "industrial")


class GainsConditionsWarning(UserWarning):
    """Gains judged under conditions other than those they were tuned under."""


def profile_of(deployment: Deployment | None, control_dt: float | None) -> str | None:
    """Name the `PROFILES` entry that conditions are, whatever way they were given.

    Parameters
    ----------
    deployment : Deployment or None
        The conditions (None: ideal).
    control_dt : float or None
        The control period [s] a profile's delay is counted in (None: continuous timing).

    Returns
    -------
    str or None
        ``"ideal"`` for ideal conditions, the profile whose conditions at ``control_dt`` they
        equal (the noise seed aside), else None (conditions of the user's own).
    """
    dep = Deployment.coerce(deployment)
    if dep.ideal:
        return "ideal"
    if control_dt is None:
        return None
    names = [dep.profile] if dep.profile else []
    for name in [*names, *PROFILES]:
        if Deployment.from_profile(name, control_dt, noise_seed=dep.noise_seed) == dep:
            return name
    return None


def tuned_under(timing: str, control_dt: float | None, deployment: Any = None,
                torque_limit: float = DEFAULT_TORQUE_LIMIT) -> dict[str, Any]:
    """Build the ``tuned_under`` record a gains file carries (the conditions of its tuning).

    Parameters
    ----------
    timing : str
        ``"sampled"`` or ``"continuous"``.
    control_dt : float or None
        The control period [s] (None in continuous timing).
    deployment : Deployment, dict or None
        The conditions (None: ideal); a dict as `Deployment.to_dict` writes it (a robust
        tune's list of noise seeds is kept as given).
    torque_limit : float, default DEFAULT_TORQUE_LIMIT
        The torque clip [N m].

    Returns
    -------
    dict
        ``{"timing", "control_dt", "profile", "deployment", "torque_limit"}``; ``profile`` is
        the `PROFILES` entry the conditions equal (`profile_of`), None for the user's own.
    """
    if isinstance(deployment, Mapping):
        record = dict(deployment)
        dep = _deployment(record)
    else:
        dep = Deployment.coerce(deployment)
        record = dep.to_dict()
    dt = control_dt if timing == "sampled" else None
    return {"timing": timing, "control_dt": dt, "profile": profile_of(dep, dt),
            "deployment": record, "torque_limit": torque_limit}


def _deployment(record: Mapping[str, Any] | None) -> Deployment:
    """Read the conditions of a recorded deployment dict, its noise seed(s) aside."""
    if not record:
        return IDEAL
    # json_safe writes an infinite slew limit or cutoff as the string "inf"
    return Deployment.coerce({k: (tuple(v) if k == "sensor_noise" else
                                  float(v) if isinstance(v, str) and k != "predictor"
                                  and k != "velocity" else v)
                              for k, v in record.items() if k != "noise_seed"})


def gains_conditions(path: str | Path) -> dict[str, Any] | None:
    """Read the conditions a gains file was tuned under.

    Parameters
    ----------
    path : str or Path
        A gains file.

    Returns
    -------
    dict or None
        Its ``tuned_under`` record (`tuned_under`); for a file written by ``fohflc tune``
        before the record existed, the same rebuilt from its provenance; None when the file
        says nothing of them (or cannot be read).
    """
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, json.JSONDecodeError):
        return None
    if not isinstance(data, dict):
        return None
    if isinstance(data.get("tuned_under"), dict):
        return data["tuned_under"]
    cond = (data.get("provenance") or {}).get("conditions")
    if isinstance(cond, dict) and "timing" in cond:
        try:
            return tuned_under(cond["timing"], cond.get("control_dt"), cond.get("deployment"),
                               float(cond.get("torque_limit", DEFAULT_TORQUE_LIMIT)))
        except (TypeError, ValueError):
            return None
    return None


def describe_tuned_under(record: Mapping[str, Any] | None) -> str:
    """Say in a few words what a ``tuned_under`` record holds.

    Parameters
    ----------
    record : Mapping or None
        The record (`tuned_under`), None: unknown.

    Returns
    -------
    str
        E.g. ``"the industrial profile, sampled at 0.01 s, torque limit 20 N m"``.
    """
    if not record:
        return "unrecorded conditions"
    prof = record.get("profile")
    where = "ideal sensing" if prof == "ideal" else f"the {prof} profile" if prof \
        else "conditions of their own"
    dt = record.get("control_dt")
    timing = f"sampled at {dt:g} s" if record.get("timing") == "sampled" and dt is not None \
        else "continuous timing"
    return f"{where}, {timing}, torque limit {float(record['torque_limit']):g} N m"


def conditions_mismatch(record: Mapping[str, Any] | None, timing: str,
                        control_dt: float | None, deployment: Any = None,
                        torque_limit: float = DEFAULT_TORQUE_LIMIT) -> str | None:
    """Compare the conditions gains were tuned under with those they are judged under.

    Parameters
    ----------
    record : Mapping or None
        The gains' ``tuned_under`` record (`gains_conditions`); None: unknown, no verdict.
    timing : str
        The judging timing, ``"sampled"`` or ``"continuous"``.
    control_dt : float or None
        The judging control period [s].
    deployment : Deployment, dict or None
        The judging conditions (None: ideal).
    torque_limit : float, default DEFAULT_TORQUE_LIMIT
        The judging torque clip [N m].

    Returns
    -------
    str or None
        None when they agree (the noise seed aside), else ``"tuned under A; judged under
        B"``.
    """
    if not record:
        return None
    now = tuned_under(timing, control_dt, deployment, torque_limit)
    same = record.get("timing") == timing
    if same and timing == "sampled":
        a, b = record.get("control_dt"), control_dt
        same = a is not None and b is not None and math.isclose(a, b, rel_tol=1e-9)
    try:
        same = same and _deployment(record.get("deployment")) == _deployment(now["deployment"])
    except (TypeError, ValueError):  # a record of conditions this version cannot read
        same = False
    same = same and math.isclose(float(record["torque_limit"]), float(torque_limit))
    if same:
        return None
    return f"tuned under {describe_tuned_under(record)}; judged under " \
           f"{describe_tuned_under(now)}"


def tuned_gains_files(kind: str | None = None) -> list[tuple[Path, dict[str, Any] | None]]:
    """List the shipped (``agents/models/``) and committed (`COMMITTED_GAINS_DIRS`) gains files.

    Parameters
    ----------
    kind : str, optional
        Only the files of this kind; None: every kind.

    Returns
    -------
    list of (Path, dict or None)
        Each file with its ``tuned_under`` record (`gains_conditions`), the shipped ones first.
    """
    out = []
    for folder in (MODELS_DIR, *COMMITTED_GAINS_DIRS):
        for path in sorted(folder.glob("*.json")) if folder.is_dir() else []:
            try:
                data = json.loads(path.read_text())
            except (OSError, json.JSONDecodeError):
                continue
            if not (isinstance(data, dict) and "params" in data and "kind" in data):
                continue  # shipped.json, a tune record
            if kind is None or data["kind"] == kind:
                out.append((path, gains_conditions(path)))
    return out


def tuned_gains_path(kind: str, control_dt: float, profile: str | None = "ideal",
                     flags: tuple[str, str] | None = None) -> Path:
    """Return the shipped or committed gains file of ``kind`` tuned at a period and profile.

    Parameters
    ----------
    kind : str
        A registered controller kind's name.
    control_dt : float
        The control period the gains were tuned at [s] (sampled timing).
    profile : str or None, default "ideal"
        The `PROFILES` entry they were tuned under; None (conditions of the user's own)
        matches no file.
    flags : tuple of (str, str), optional
        The calling command's own spelling of the alternatives, ``(file flag, default
        flag)`` (e.g. ``("--gains", "--gains default")``), for the refusal's advice; None:
        no flag spelled (the callers take different ones).

    Returns
    -------
    Path
        The first match, the shipped files (``agents/models/``) before the committed ones.

    Raises
    ------
    ValueError
        If no file matches; the message lists the files of ``kind`` there are.
    """
    have = tuned_gains_files(kind)
    for path, rec in have:
        if rec and rec.get("timing") == "sampled" and rec.get("profile") == profile \
                and rec.get("control_dt") is not None \
                and math.isclose(rec["control_dt"], control_dt, rel_tol=1e-9):
            return path
    listed = "; ".join(f"{display_path(p)} ({describe_tuned_under(r)})" for p, r in have)
    under = f"the {profile} profile" if profile else "these conditions of your own"
    flag = f" --profile {profile}" if profile not in (None, "ideal") else ""
    other = "the paper's" if get_kind(kind).paper_params is not None else "its default"
    use = (f"pass DIR/gains.json as the gains file, or use {other} gains" if flags is None
           else f"pass `{flags[0]} DIR/gains.json`, or `{flags[1]}` ({other} gains)")
    raise ValueError(f"no {kind} gains tuned at control_dt = {control_dt:g} s under {under} "
                     f"ship or are committed (there are: {listed or 'none'}); tune them with "
                     f"`fohflc tune --controller {kind} --timing sampled --control-dt "
                     f"{control_dt:g}{flag} ... --out DIR` and {use}")


def read_gains(path: str | Path, kind: str | None = None) -> tuple[str, dict[str, float]]:
    """Read a gains JSON file ``{"kind": ..., "params": {...}}``.

    A file may also hold ``"options"`` (the `fohflc_gym.control.options.OperatorOptions` it was
    tuned with); `read_options` reads them.

    Parameters
    ----------
    path : str or Path
        The gains file.
    kind : str, optional
        The kind the file must hold; None accepts any registered kind.

    Returns
    -------
    kind : str
        The file's kind.
    params : dict of str to float
        Its parameters by name.

    Raises
    ------
    ValueError
        If there is no such file, it is a folder, it is malformed, its kind is not registered,
        or it is not ``kind``.
    """
    path = check.existing_file("gains file", path)  # a folder, or nothing there: ValueError
    try:
        data = json.loads(path.read_text())
        file_kind, params = data["kind"], dict(data["params"])
    except (json.JSONDecodeError, KeyError, TypeError, ValueError) as exc:
        raise ValueError(f"gains file {path} must hold {{'kind': ..., 'params': {{...}}}}: "
                         f"{exc}") from None
    if not isinstance(file_kind, str) or file_kind not in KINDS:
        raise ValueError(f"gains file {path}: unknown kind {file_kind!r}; one of {list(KINDS)}")
    if kind is not None and file_kind != kind:
        raise ValueError(f"gains file {path} holds {file_kind} gains, not {kind}")
    return file_kind, params


def read_options(gains) -> OperatorOptions:
    """Read the operator options recorded with gains.

    Parameters
    ----------
    gains : str, Path or Mapping
        A gains file (its ``"options"``) or a mapping (its ``"__options__"``).

    Returns
    -------
    OperatorOptions
        The recorded options, else ``DEFAULT_OPTIONS`` (also for a file that cannot be read).

    Raises
    ------
    ValueError
        If the recorded options hold unknown fields.
    """
    if isinstance(gains, Mapping):
        opts = gains.get("__options__")
    else:
        try:
            opts = json.loads(Path(gains).read_text()).get("options")
        except (OSError, json.JSONDecodeError, AttributeError):
            opts = None
    if not opts:
        return DEFAULT_OPTIONS
    try:
        return OperatorOptions.from_dict(opts)
    except TypeError as exc:
        raise ValueError(f"gains carry unknown operator options {opts!r}: {exc}") from None


def policy_from_gains(kind: str | ControllerKind,
                      gains: str | Path | Mapping[str, Any] = "default",
                      control_dt: float | None = None,
                      torque_limit: float = DEFAULT_TORQUE_LIMIT, timing: str = "sampled",
                      options: OperatorOptions | None = None,
                      profile: str | None = "ideal") -> SampledController:
    """Build the classical policy of ``kind`` with ``gains``.

    Parameters
    ----------
    kind : str or ControllerKind
        A registered controller kind (``"fohflc"``, ``"iohflc"``, ``"pid"``, ...), or the
        `ControllerKind` itself.
    gains : str, Path or Mapping, default "default"
        ``"paper"``, ``"default"``, ``"tuned"`` (see the module docstring), a gains
        JSON file (its kind must be ``kind``) or a ``{name: value}`` mapping.
    control_dt : float, optional
        The policy's sample period [s]; None (or ``timing="continuous"``): the
        policy's default, for an evaluation in ``continuous`` timing. ``"tuned"`` needs it.
    torque_limit : float, default DEFAULT_TORQUE_LIMIT
        Output clip [N m] (``inf``: none).
    timing : str, default "sampled"
        ``"sampled"`` or ``"continuous"``; in continuous timing ``control_dt`` is
        not the policy's (only the kernels' sampled sections depend on it).
    options : OperatorOptions, optional
        Operator options of kinds that take them; None: those recorded with the
        gains (a file's ``"options"``, a mapping's ``"__options__"``), else the defaults.
    profile : str or None, default "ideal"
        The profile ``"tuned"`` gains must have been tuned under (`tuned_gains_path`).

    Returns
    -------
    SampledController
        The policy.

    Raises
    ------
    ValueError
        For an unknown kind, a missing file, a wrong kind in the file, missing names, or
        ``"tuned"`` without ``control_dt``.
    """
    spec = get_kind(kind)
    cls = policy_class(spec)
    kw: dict[str, Any] = {"torque_limit": torque_limit}
    if control_dt is not None and timing == "sampled":
        kw["control_dt"] = control_dt
    if isinstance(gains, str) and gains in ("paper", "default"):
        params = spec.paper() if gains == "paper" else spec.default_params
        if spec.takes_options and options is not None:
            kw["options"] = options
        return cls(params, **kw)
    if isinstance(gains, str) and gains == "tuned":
        if control_dt is None:
            raise ValueError("tuned gains need a control_dt")
        gains = tuned_gains_path(spec.name, control_dt, profile)
    if isinstance(gains, Mapping):
        params = dict(gains)
        where = "gains"
    else:
        if not Path(gains).is_file():
            what = "is a folder, not a file" if Path(gains).is_dir() else "does not exist"
            raise ValueError(f"gains file {gains} {what} (gains must be one of "
                             f"{', '.join(repr(w) for w in GAINS_WORDS)}, an existing JSON "
                             "file or a mapping)")
        params = read_gains(gains, spec.name)[1]
        where = f"gains file {gains}"
    params.pop("__options__", None)
    if spec.takes_options:
        kw["options"] = read_options(gains) if options is None else options
    names = spec.layout.names
    missing = set(names) - set(params)
    if missing:
        raise ValueError(f"{where} lack {sorted(missing)}")
    return cls.from_vector([params[n] for n in names], **kw)


#: The control period [s] of the shipped learned agents and of the shipped tuned gains.
DEFAULT_AGENT_CONTROL_DT = 0.01


def classical_policy(kind: str, control_dt: float | None,
                     gains: str | Path | dict[str, float] = "tuned",
                     torque_limit: float = DEFAULT_TORQUE_LIMIT):
    """Build a classical policy of ``kind`` for a comparison (`policy_from_gains`).

    Parameters
    ----------
    kind : str
        A registered controller kind's name (``"fohflc"``, ``"iohflc"``, ``"pid"``, ...).
    control_dt : float or None
        Its sample period [s]; None for one meant for ``continuous`` timing.
    gains : str, Path or dict of str to float, default "tuned"
        ``"tuned"`` (the shipped gains tuned at ``control_dt``), ``"paper"`` (Table 4;
        the kind's default where the paper gives none, e.g. PID's hand-set gains), a gains JSON
        file or a ``{name: value}`` mapping.
    torque_limit : float, default DEFAULT_TORQUE_LIMIT
        Output clip [N m].

    Returns
    -------
    SampledController
        The policy.

    Raises
    ------
    ValueError
        For an unknown kind, or gains `policy_from_gains` refuses.
    """
    if kind not in KINDS:
        raise ValueError(f"unknown classical controller {kind!r}; one of {list(KINDS)}")
    spec = get_kind(kind)
    if isinstance(gains, str) and gains == "paper" and spec.paper_params is None:
        gains = "default"
    return policy_from_gains(spec, gains, control_dt, torque_limit)


__all__ = ["COMMITTED_GAINS_DIRS", "DEFAULT_AGENT_CONTROL_DT", "GAINS_WORDS", "MODELS_DIR",
           "GainsConditionsWarning", "classical_policy", "conditions_mismatch",
           "describe_tuned_under", "gains_conditions", "policy_from_gains", "profile_of",
           "read_gains", "read_options", "tuned_gains_files", "tuned_gains_path", "tuned_under"]
