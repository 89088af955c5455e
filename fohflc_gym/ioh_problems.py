"""The tuning problems of ``fohflc tune`` as IOHexperimenter (``ioh``) problems, and their logs.

A tuning problem is a controller kind, a timing and an objective (the COF of one scenario, or
the mean or worst COF over a design set of scenarios, ``fohflc_gym.objective``), plus the
conditions (torque limit, duration, deployment, ...). ``tuning_problem`` builds it as
``fohflc tune --controller KIND --timing T --objective O`` does and returns it as a
``tuners.ioh.SpaceProblem``: any IOHexperimenter algorithm runs on it, on the unit cube the
project's tuners search (``problem.to_box(u)`` gives the parameters; docs/tuners.md,
*IOHprofiler*). ``log_tuner_runs`` writes the project's tuner runs on such a problem in the
IOHprofiler format (``fohflc tune`` / ``compare-tuners --log-ioh DIR``), under the same name and
id, so runs of both kinds load side by side in IOHanalyzer.

Names say controller, timing and objective: ``<kind>_<timing>_cof-<scenario>`` for the COF of
one scenario (``fohflc_continuous_cof-nominal``; ``%`` of the scenario names written ``pct``),
``<kind>_<timing>_scenarios-mean`` and ``..._scenarios-worst`` for the robust objectives. The
``ioh`` function id is a digest of the name and of the objective's full description
(``function_id``), so problems that differ only in a condition (a shortened scenario, another
torque limit) get different ids; the conditions themselves are experiment attributes
(``problem_attributes``).

Needs the ``[ioh]`` extra (``pip install -e ".[ioh]"``).
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from numbers import Integral
from pathlib import Path
from typing import Any

from fohflc_gym.objective import (
    OBJECTIVES,
    ControllerObjective,
    ScenarioSetObjective,
    tuning_objective,
)

__all__ = ["function_id", "ioh_problem", "log_attributes", "log_tuner_runs",
           "objective_label", "problem_attributes", "problem_name",
           "tuning_problem"]

_LABELS = {v: k for k, v in OBJECTIVES.items() if v is not None}


def _check_objective(f) -> None:
    if not isinstance(f, (ControllerObjective, ScenarioSetObjective)):
        raise ValueError("f must be a fohflc_gym.objective.ControllerObjective or "
                         f"ScenarioSetObjective, got {type(f).__name__}")


def _slug(text: str) -> str:
    text = text.replace("%", "pct")
    return "".join(c if c.isascii() and (c.isalnum() or c in "._+-") else "-" for c in text)


def objective_label(f) -> str:
    """Name the objective of ``f`` as ``--objective`` does.

    Parameters
    ----------
    f : ControllerObjective or ScenarioSetObjective
        The tuning objective.

    Returns
    -------
    str
        ``"nominal"``, ``"scenarios-mean"`` or ``"scenarios-worst"``.
    """
    _check_objective(f)
    return "nominal" if isinstance(f, ControllerObjective) else _LABELS[f.aggregate]


def problem_name(f) -> str:
    """Name the ``ioh`` problem of ``f``.

    Parameters
    ----------
    f : ControllerObjective or ScenarioSetObjective
        The tuning objective.

    Returns
    -------
    str
        ``<kind>_<timing>_cof-<scenario>`` or ``<kind>_<timing>_scenarios-mean`` /
        ``_scenarios-worst``.
    """
    label = objective_label(f)
    what = f"cof-{_slug(f.scenario.name)}" if label == "nominal" else label
    return f"{_slug(f.kind)}_{f.timing}_{what}"


def function_id(f) -> int:
    """Return the ``ioh`` function id of ``f`` (``function_id`` of the JSON files).

    ``tuners.ioh.stable_problem_id`` of its name and of ``f.describe()`` (kind, scenario
    or design set in full, timing, operators, weights, torque limit, deployment, effort), in
    [20000, 60000).

    Parameters
    ----------
    f : ControllerObjective or ScenarioSetObjective
        The tuning objective.

    Returns
    -------
    int
        The id, in [20000, 60000).
    """
    from tuners.ioh import stable_problem_id

    return stable_problem_id(problem_name(f), json.dumps(f.describe(), sort_keys=True))


def problem_attributes(f) -> dict[str, str]:
    """Record the conditions of ``f`` as flat IOHprofiler experiment attributes.

    ``controller``, ``timing``, ``objective`` (as ``--objective``), ``scenario`` (nominal) or
    ``scenarios`` and ``noise_seeds`` (robust), ``duration_s``, ``sim_dt_s``, ``control_dt_s``
    (``null``: every ``sim_dt`` step), ``torque_limit_Nm``, ``weights``, ``pi_form``,
    ``gravity``, ``deployment.*``, ``effort.weight`` and ``effort.measure``, the parameters
    (``parameters``, ``scale``, ``lower``, ``upper``: the box of the unit cube the problem's
    points live on), ``coordinates`` (``unit-cube``) and ``fohflc_gym_version``.

    Parameters
    ----------
    f : ControllerObjective or ScenarioSetObjective
        The tuning objective.

    Returns
    -------
    dict of str to str
        The attributes, flattened (`tuners.ioh.flat_attributes`).
    """
    from fohflc_gym import __version__
    from tuners.ioh import flat_attributes

    label = objective_label(f)
    first = f if label == "nominal" else f.parts[0]
    sc = first.scenario
    rec: dict[str, Any] = {"controller": f.kind, "timing": f.timing, "objective": label}
    if label == "nominal":
        rec["scenario"] = sc.name
    else:
        rec["scenarios"] = [p.scenario.name for p in f.parts[::len(f.noise_seeds)]]
        rec["noise_seeds"] = list(f.noise_seeds)
    deployment = first.deployment.to_dict()
    if label != "nominal":
        deployment.pop("noise_seed")  # one per part: noise_seeds
    rec.update(duration_s=sc.duration, sim_dt_s=sc.sim_dt, control_dt_s=first.control_dt,
               torque_limit_Nm=first.torque_limit, weights=list(first.weights),
               pi_form=first.options.pi_form, gravity=sc.plant.gravity, deployment=deployment,
               effort={"weight": first.effort_weight, "measure": first.effort_measure},
               parameters=list(f.names), scale=list(f.scale), lower=f.bounds[:, 0].tolist(),
               upper=f.bounds[:, 1].tolist(), coordinates="unit-cube",
               fohflc_gym_version=__version__)
    return flat_attributes(rec)


def ioh_problem(f, *, instance: int = 1, problem_id: int | None = None):
    """Wrap a tuning objective as an ``ioh`` problem on the unit cube of its parameters.

    Parameters
    ----------
    f : ControllerObjective or ScenarioSetObjective
        The objective (COF, or COF plus weighted effort; dimensionless in the sense of eq. 13:
        rad s per link, summed with the weights).
    instance : int
        ``ioh`` instance id (>= 1); the objective does not depend on it.
    problem_id : int, optional
        ``ioh`` function id; default ``function_id`` of ``f``.

    Returns
    -------
    tuners.ioh.SpaceProblem
        Named ``problem_name``; ``problem(u)`` is ``f(problem.to_box(u))``, ``u`` in
        ``[0, 1]^d`` (log10-uniform along the gains).
    """
    from tuners.ioh import SpaceProblem
    from tuners.space import Space

    _check_objective(f)
    pid = function_id(f) if problem_id is None else problem_id
    return SpaceProblem(f, Space(f.bounds, f.scale), problem_name(f), instance=instance,
                        problem_id=pid)


def tuning_problem(controller: str = "fohflc", *, timing: str = "continuous",
                   objective: str = "nominal", instance: int = 1, **kwargs):
    """Make a named tuning problem an ``ioh`` problem.

    It is ``ioh_problem`` of ``fohflc_gym.objective.tuning_objective``.

    Parameters
    ----------
    controller : str, default "fohflc"
        As in ``fohflc_gym.objective.tuning_objective``.
    timing : str, default "continuous"
        As in ``fohflc_gym.objective.tuning_objective``.
    objective : str, default "nominal"
        As in ``fohflc_gym.objective.tuning_objective``.
    instance : int
        ``ioh`` instance id (>= 1).
    **kwargs
        The rest of ``fohflc_gym.objective.tuning_objective`` (``scenario``, ``design_scenarios``,
        ``noise_seeds``, ``torque_limit`` [N m], ``control_dt`` [s], ...).

    Returns
    -------
    tuners.ioh.SpaceProblem
        The problem (`ioh_problem`).
    """
    f = tuning_objective(controller, timing=timing, objective=objective, **kwargs)
    return ioh_problem(f, instance=instance)


def log_attributes(f, tuner: str, settings: Mapping[str, Any], budget: int,
                   **extra: Any) -> dict[str, str]:
    """Record the experiment attributes of a tuner's runs on ``f``.

    Parameters
    ----------
    f : ControllerObjective or ScenarioSetObjective
        The tuning objective.
    tuner : str
        The tuner's name.
    settings : Mapping of str to Any
        The tuner's settings (``setting.*``).
    budget : int
        Evaluations per run.
    **extra
        Further attributes.

    Returns
    -------
    dict of str to str
        ``problem_attributes`` and ``tuners.ioh.tuner_attributes`` (``tuner``, ``budget``,
        ``setting.*``, ``extra``).

    Raises
    ------
    ValueError
        If ``extra`` names an attribute of the problem.
    """
    from tuners.ioh import tuner_attributes

    attrs = problem_attributes(f)
    more = tuner_attributes(tuner, settings, budget, **extra)
    clash = sorted(set(attrs) & set(more))
    if clash:
        raise ValueError(f"extra names attributes of the problem: {clash}")
    return {**attrs, **more}


def log_tuner_runs(folder: str | Path, f, tuner: str, settings: Mapping[str, Any], budget: int,
                   histories: Sequence, seeds: Sequence[int], *, overwrite: bool = False,
                   **extra: Any) -> Path:
    """Write one tuner's runs on ``f`` as an IOHprofiler data set (``tuners.ioh.log_runs``).

    Parameters
    ----------
    folder : path
        The data set's folder (``fohflc`` writes ``DIR/<tuner>``).
    f : ControllerObjective or ScenarioSetObjective
        The objective the runs minimised.
    tuner : str
        The tuner's registry name: the ``ioh`` algorithm name.
    settings : mapping
        Its full settings (``TuneResult.settings``).
    budget : int
        Evaluations per run.
    histories : sequence of tuners.History
        One per seed, in the order of ``seeds``: the ``ioh`` runs.
    seeds : sequence of int
        The runs' seeds, the run attribute ``seed``.
    overwrite : bool
        Replace an existing ``folder``.
    **extra
        More experiment attributes (``early_stop=True``).

    Returns
    -------
    Path
        ``folder``.
    """
    from tuners.ioh import flat_attributes, log_runs
    from tuners.space import Space

    _check_objective(f)
    seeds = list(seeds)
    if any(isinstance(s, bool) or not isinstance(s, Integral) or s < 0 for s in seeds):
        raise ValueError(f"seeds must be integers >= 0, got {seeds!r}")
    if isinstance(histories, (str, Mapping)) or not isinstance(histories, Sequence) \
            or len(histories) != len(seeds):
        raise ValueError(f"histories must be a sequence of {len(seeds)} tuners.History (one "
                         f"per seed), got {type(histories).__name__}")
    attrs = log_attributes(f, tuner, settings, budget, **extra)
    info = " ".join(f"{k}={v}" for k, v in flat_attributes(settings).items())
    return log_runs(folder, list(histories), Space(f.bounds, f.scale), problem=problem_name(f),
                    problem_id=function_id(f), algorithm=tuner, algorithm_info=info,
                    attributes=attrs, run_attributes=[{"seed": int(s)} for s in seeds],
                    overwrite=overwrite)
