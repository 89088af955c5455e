"""Gains -> policy, one owner: read a gains file or mapping and build the classical policy.

A gains file is JSON ``{"kind": ..., "params": {name: value}, "options": {...}}`` (what
``fohflc tune`` and ``python -m agents.rl.tuning`` write; ``"options"`` is optional). Gains come
as one of

- ``"paper"``: the paper's parameters (Table 4); ValueError for a kind the paper gives none of
  (PID: "the paper gives no PID gains ...");
- ``"default"``: the kind's default parameters (the paper's where it gives them, else the
  kind's hand-set ones);
- ``"tuned"``: the gains shipped in ``agents/models/`` tuned at ``control_dt``;
- a path to a gains file, or a ``{name: value}`` mapping (``"__options__"`` may hold operator
  options).

`policy_from_gains` serves ``fohflc simulate --gains`` and the RL comparison
(`classical_policy`).
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from agents.classical import SampledController, policy_class
from fohflc_gym import validation as check
from fohflc_gym.control import KINDS, ControllerKind, get_kind
from fohflc_gym.control.options import DEFAULT_OPTIONS, OperatorOptions
from fohflc_gym.validation import DEFAULT_TORQUE_LIMIT

MODELS_DIR = Path(__file__).resolve().parent / "models"
#: The words `policy_from_gains` takes besides a file or a mapping.
GAINS_WORDS = ("paper", "default", "tuned")


def tuned_gains_path(kind: str, control_dt: float) -> Path:
    """Return the shipped gains file of ``kind`` tuned at ``control_dt``.

    Parameters
    ----------
    kind : str
        A registered controller kind's name.
    control_dt : float
        The control period the gains were tuned at [s].

    Returns
    -------
    Path
        ``agents/models/<kind>_tuned_dt<control_dt>.json``.

    Raises
    ------
    ValueError
        If no such file ships with the package.
    """
    path = MODELS_DIR / f"{kind}_tuned_dt{control_dt:g}.json"
    if not path.is_file():
        raise ValueError(f"no {kind} gains tuned at control_dt = {control_dt:g} s ship with the "
                         f"package (looked for {path.name} in {MODELS_DIR}); tune them with "
                         f"`python -m agents.rl.tuning --kind {kind} --control-dt {control_dt:g} "
                         f"--out FILE` and pass --gains-file FILE, or use --gains paper")
    return path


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
                      options: OperatorOptions | None = None) -> SampledController:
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
        gains = tuned_gains_path(spec.name, control_dt)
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


__all__ = ["DEFAULT_AGENT_CONTROL_DT", "GAINS_WORDS", "MODELS_DIR", "classical_policy",
           "policy_from_gains", "read_gains", "read_options", "tuned_gains_path"]
