"""Tune the classical controllers at the RL agent's sample period, for a like-with-like comparison.

The paper's Table 4 gains were found for a continuous-time loop; sampled with a zero-order hold
at the agent's ``control_dt`` (10 ms by default) they lose most of their performance (FOHFLC,
Table 4, nominal: COF 0.00284 continuous, 2.10 sampled at 10 ms with the env's 20 N m clip). So the
comparison tunes each controller where the agent acts: ``sampled`` timing at ``control_dt``, with
the env's torque clip, on the nominal scenario (as the paper tunes), with the project's cuckoo
search (`tuners`). The result is a JSON file ``{"kind": ..., "params": {name: value}, ...}``
(the format of ``fohflc simulate --gains``).

Reproduce the shipped files::

    python -m agents.rl.tuning --kind KIND --control-dt 0.01 ... --out FILE

with the arguments recorded in ``agents/models/README.md`` and in each file's ``config``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path

import numpy as np

import tuners
from agents.gains import tuned_under
from fohflc_gym.control import KINDS, ControllerKind, get_kind
from fohflc_gym.control.options import DEFAULT_OPTIONS, OperatorOptions
from fohflc_gym.evaluate import evaluate_batch
from fohflc_gym.objective import ControllerObjective
from fohflc_gym.scenarios import get_scenario
from fohflc_gym.validation import DEFAULT_TORQUE_LIMIT


class SampledCOF(ControllerObjective):
    """``f(X) -> COF`` of controller vectors run sampled at ``control_dt`` with a torque clip.

    `fohflc_gym.objective.ControllerObjective` in ``sampled`` timing with the env's
    torque limit, so the tuned controller is judged exactly as ``TwoLinkArm-v0`` would judge it.

    Parameters
    ----------
    kind : str
        A registered controller kind (``"fohflc"``, ``"iohflc"``, ``"pid"``, ...).
    control_dt : float
        Sample period [s].
    scenario : str, default "nominal"
        Scenario to tune on.
    torque_limit : float, default DEFAULT_TORQUE_LIMIT
        Torque clip [N m].
    options : OperatorOptions, default DEFAULT_OPTIONS
        Operator options (Oustaloup band and order, ...) of hybrid controllers.
    """

    def __init__(self, kind: str, control_dt: float, scenario: str = "nominal",
                 torque_limit: float = DEFAULT_TORQUE_LIMIT,
                 options: OperatorOptions = DEFAULT_OPTIONS) -> None:
        super().__init__(kind, scenario, timing="sampled", control_dt=float(control_dt),
                         options=options, torque_limit=float(torque_limit))
        self.scenario_name = scenario

    def describe(self) -> dict:
        """Describe the objective as a tuner's checkpoint records it.

        Returns
        -------
        dict
            The kind, scenario, timing, ``control_dt`` [s], ``torque_limit`` [N m] and
            operator options.
        """
        return {"kind": self.kind, "scenario": self.scenario_name, "timing": "sampled",
                "control_dt": self.control_dt, "torque_limit": self.torque_limit,
                "options": self.options.to_dict()}


def _search(f: SampledCOF, budget: int, seed: int, tuner: str) -> tuple[np.ndarray, str]:
    """Run one global search with the project's tuner ``tuner`` over the layout's bounds.

    Gains are searched in log10 space (`tuners.space.Space`, through the tuner's ``scale``).
    """
    result = tuners.get(tuner)().minimize(f, f.bounds, budget=budget, seed=seed,
                                          scale=f.scale)
    return np.asarray(result.x, dtype=np.float64), tuner


def _log_coordinates(layout):
    """Return ``(to_x, lo, hi)``: the polish's coordinates -> parameter vectors, and bounds.

    The coordinates are log10 for log-scaled gains, not the unit cube of
    `tuners.space.Space`. Nelder-Mead is not scale-invariant: its initial simplex (5 % of each
    coordinate) and ``xatol`` are in these coordinates, and the shipped gains (``polish:
    1000`` in their ``config``) were polished in them, so the unit cube would give other
    numbers.
    """
    lo, hi = layout.bounds[:, 0].copy(), layout.bounds[:, 1].copy()
    log = layout.log_scale
    lo[log], hi[log] = np.log10(lo[log]), np.log10(hi[log])

    def to_x(u: np.ndarray) -> np.ndarray:
        v = np.clip(np.array(u, dtype=np.float64, copy=True), lo, hi)
        v[..., log] = 10.0 ** v[..., log]
        return v

    return to_x, lo, hi


def _polish(f: SampledCOF, x0: np.ndarray, maxfev: int) -> np.ndarray:
    """Nelder-Mead from ``x0`` in the search coordinates, kept inside the bounds."""
    from scipy.optimize import minimize

    to_x, _lo, _hi = _log_coordinates(f.layout)
    u0 = np.array(x0, dtype=np.float64)
    log = f.layout.log_scale
    u0[log] = np.log10(u0[log])
    res = minimize(lambda u: float(f(to_x(u)[None, :])[0]), u0, method="Nelder-Mead",
                   options={"maxfev": maxfev, "xatol": 1e-4, "fatol": 1e-7, "adaptive": True})
    return to_x(res.x)


def embed(kind: str | ControllerKind, params: dict[str, float]) -> np.ndarray:
    """Turn a gains mapping into a ``kind`` vector.

    A parameter it lacks takes its parameter class's default clipped into the kind's bounds:
    IOHFLC gains enter FOHFLC with orders 1 clipped to the upper bound (0.9999, the
    integer-order limit); a kind's own vector is returned as is.

    Parameters
    ----------
    kind : str or ControllerKind
        The kind of the vector.
    params : dict of str to float
        The gains by name.

    Returns
    -------
    ndarray, shape (d,)
        The vector, in the order of the kind's layout.

    Raises
    ------
    ValueError
        If a parameter without a default is missing.
    """
    spec = get_kind(kind)
    layout = spec.layout
    full = dict(params)
    defaults = {f.name: f.default for f in dataclasses.fields(spec.params_class)
                if f.default is not dataclasses.MISSING}
    for i, name in enumerate(layout.names):
        if name not in full and name in defaults:
            lo, hi = layout.bounds[i]
            full[name] = float(min(max(defaults[name], lo), hi))
    missing = set(layout.names) - set(full)
    if missing:
        raise ValueError(f"start point for {spec.name} lacks {sorted(missing)}")
    return np.array([full[n] for n in layout.names], dtype=np.float64)


def tune_classical(kind: str, control_dt: float, budget: int = 5025, seeds=(0,),
                   tuner: str = "cuckoo", scenario: str = "nominal",
                   torque_limit: float = DEFAULT_TORQUE_LIMIT, starts=(), polish: int = 0,
                   options: OperatorOptions = DEFAULT_OPTIONS,
                   out: str | Path | None = None) -> dict:
    """Tune ``kind`` in sampled timing at ``control_dt``; return (and optionally write) its gains.

    One global search per seed with ``tuners.get(tuner)`` (cuckoo search by default, 25 nests)
    over the layout's bounds, gains searched in log10 space (`tuners.space.Space`); the
    best of those and of the ``starts`` is then optionally polished by Nelder-Mead.

    Parameters
    ----------
    kind : str
        A registered controller kind (``"fohflc"``, ``"iohflc"``, ``"pid"``, ...).
    control_dt : float
        Sample period of the controller [s].
    budget : int, default 5025
        Objective evaluations per global search.
    seeds : sequence of int, default (0,)
        One global search per seed.
    tuner : str, default "cuckoo"
        Tuner plugin name.
    scenario : str, default "nominal"
        Scenario to tune on.
    torque_limit : float, default DEFAULT_TORQUE_LIMIT
        Torque clip [N m] (the env's).
    starts : sequence of str or Path, default ()
        Gains JSON files whose gains compete as start points (IOHFLC gains enter a
        FOHFLC search with orders 0.9999).
    polish : int, default 0
        Nelder-Mead evaluations after the global searches (0: none).
    options : OperatorOptions, default DEFAULT_OPTIONS
        Operator options of hybrid controllers (e.g. an Oustaloup band inside the
        Nyquist frequency of ``control_dt``).
    out : str or Path, optional
        JSON file to write.

    Returns
    -------
    dict
        ``{"kind", "params", "options", "cof", "iae", "config"}``.
    """
    if isinstance(budget, bool) or not isinstance(budget, int) or budget <= 0:
        raise ValueError(f"budget must be a positive integer, got {budget!r}")
    seeds = [int(s) for s in seeds]
    if not seeds:
        raise ValueError("give at least one seed")
    f = SampledCOF(kind, control_dt, scenario, torque_limit, options)
    layout = f.layout
    t0 = time.perf_counter()
    candidates, runs = [], []
    for seed in seeds:
        x, used = _search(f, budget, seed, tuner)
        cof = float(f(x[None, :])[0])
        candidates.append(x)
        runs.append({"seed": seed, "tuner": used, "cof": cof})
    for path in starts:
        data = json.loads(Path(path).read_text())
        x = embed(f.spec, data["params"])
        cof = float(f(x[None, :])[0])
        candidates.append(x)
        runs.append({"start": str(path), "kind": data["kind"], "cof": cof})
    best = candidates[int(np.argmin([r["cof"] for r in runs]))]
    if polish > 0:
        polished = _polish(f, best, polish)
        cof = float(f(polished[None, :])[0])
        runs.append({"polish": "nelder-mead", "maxfev": polish, "cof": cof})
        if cof < min(r["cof"] for r in runs[:-1]):
            best = polished
    x = best
    wall = time.perf_counter() - t0
    final = evaluate_batch(f.spec, x[None, :], scenario, timing="sampled", control_dt=control_dt,
                           options=options, torque_limit=torque_limit)[0]
    data = {
        "kind": f.kind,
        "params": dict(zip(layout.names, (float(v) for v in x), strict=True)),
        "options": options.to_dict(),
        "cof": final.cof,
        "iae": [float(v) for v in final.iae],
        "config": {**f.describe(), "plant_gravity": get_scenario(scenario).plant.gravity,
                   "tuner": runs[0].get("tuner", tuner), "budget_per_search": budget,
                   "seeds": seeds, "starts": [str(p) for p in starts], "polish": polish,
                   "runs": runs, "wall_time_s": round(wall, 1)},
        "tuned_under": tuned_under("sampled", control_dt, None, torque_limit),
    }
    if out is not None:
        out = Path(out)
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps(data, indent=2) + "\n")
    return data


def main(argv: list[str] | None = None) -> int:
    """Run the command line (``python -m agents.rl.tuning``).

    Parameters
    ----------
    argv : list of str, optional
        The arguments; None: ``sys.argv[1:]``.

    Returns
    -------
    int
        The exit status, 0.
    """
    p = argparse.ArgumentParser(prog="python -m agents.rl.tuning", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--kind", choices=list(KINDS), required=True)
    p.add_argument("--control-dt", type=float, required=True)
    p.add_argument("--budget", type=int, default=5025)
    p.add_argument("--seeds", type=int, nargs="+", default=[0],
                   help="one global search per seed; the best is kept")
    p.add_argument("--start", action="append", default=[],
                   help="gains JSON file competing as a start point (repeatable)")
    p.add_argument("--polish", type=int, default=0,
                   help="Nelder-Mead evaluations from the best point (default 0: none)")
    p.add_argument("--tuner", default="cuckoo")
    p.add_argument("--torque-limit", type=float, default=DEFAULT_TORQUE_LIMIT)
    p.add_argument("--wb", type=float, default=DEFAULT_OPTIONS.wb,
                   help="Oustaloup band, low edge [rad/s] (hybrid controllers)")
    p.add_argument("--wh", type=float, default=DEFAULT_OPTIONS.wh,
                   help="Oustaloup band, high edge [rad/s] (hybrid controllers)")
    p.add_argument("--out", required=True)
    args = p.parse_args(argv)
    data = tune_classical(args.kind, args.control_dt, args.budget, args.seeds, args.tuner,
                          torque_limit=args.torque_limit, starts=args.start,
                          polish=args.polish,
                          options=OperatorOptions(wb=args.wb, wh=args.wh), out=args.out)
    print(f"{args.kind} tuned at control_dt = {args.control_dt} s: COF = {data['cof']:.5g} "
          f"(IAE {data['iae'][0]:.4g}, {data['iae'][1]:.4g}) in "
          f"{data['config']['wall_time_s']} s -> {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
