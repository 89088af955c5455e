"""Intervals across training seeds, for an evaluation given several models of one kind.

When `agents.evaluation.evaluate_policies` compares two or more learned policies that
are seeds of one training configuration -- the same kind (algorithm, and base controller with
its gains for a residual agent), the same hyperparameters, env and budget, as their
fohflc-gym records say (`seed_signature`; the seed, the command and the step at which a
best model was saved may differ) -- `seed_intervals` reports, with the estimators of
`fohflc_gym.stats` (rliable's, Agarwal et al. 2021):

- per scenario, the IQM of the COF over the seeds with its 95 % bootstrap interval;
- against every other competitor (each classical controller, each other kind): the probability
  of improvement P(COF of a seed < COF of the other) averaged over the scenarios, with its
  stratified-bootstrap interval; against a single controller also the IQM of the COF ratio
  (seed / controller) over seeds x scenarios, and the scenarios won by each seed, with the
  interval of their mean.

Models of one algorithm that differ in hyperparameters or budget, or whose record does not say
(a foreign SB3 zip), are not seeds of anything: they are reported side by side, each as its own
column, and `pooling` says why each was left out of a group.

With three seeds a per-scenario interval spans little more than the three values; it says how
far apart the seeds are, not where a fourth would land (below
`tuners.compare.median_ci_min_runs` = 6 seeds even the range of the values is not a 95 %
interval of their median, and the tables say so). The aggregate intervals pool the scenarios
and are tighter.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from fohflc_gym import stats
from tuners.compare import median_ci_min_runs, range_coverage

#: Below this many seeds no 95 % interval of a median fits inside the sample (the range of n
#: values covers the median with probability 1 - 2^(1 - n) only): 6.
MIN_SEEDS_MEDIAN_CI = median_ci_min_runs()


def kind_of(entry) -> str | None:
    """Name the seed group of a competing learned entry.

    Parameters
    ----------
    entry : Entry
        An entry of the comparison (`agents.evaluation.Entry`).

    Returns
    -------
    str or None
        ``"sac"``, ``"residual-sac on fohflc"``, ...; ``None`` for classical controllers and
        reference columns.
    """
    p = entry.policy
    if entry.reference or not hasattr(p, "kind") or not hasattr(p, "meta"):
        return None
    base = getattr(p, "base", None)
    return p.kind + (f" on {base.kind}" if base is not None else "")


#: Hyperparameter keys that are not part of a training configuration: the default budget (the
#: run's own budget is compared instead) and the env count (the run's, below).
_NOT_CONFIG = ("n_timesteps", "n_envs")


def seed_signature(entry) -> dict[str, Any] | None:
    """Return what two models must share to be seeds of one training configuration.

    It is read from the entry's fohflc-gym record: kind, residual base with its gains,
    hyperparameters (but the default budget), env arguments, the training conditions
    (``trained_under``: deployment, scenarios, randomisation), number of envs and the budget
    asked for.

    Parameters
    ----------
    entry : Entry
        An entry of the comparison (`agents.evaluation.Entry`).

    Returns
    -------
    dict of str to Any or None
        The signature; ``None`` when the record does not say (no ``hyperparams``: a foreign
        zip, a model saved outside ``fohflc train-rl``) or the entry is not a competing
        learned one.
    """
    kind = kind_of(entry)
    if kind is None:
        return None
    meta = getattr(entry.policy, "meta", None) or {}
    hp, tr = meta.get("hyperparams"), meta.get("train") or {}
    if not isinstance(hp, dict) or not isinstance(tr, dict):
        return None
    # records before 2026-12-16 lack timesteps_requested: the run's budget was the YAML's
    budget = tr.get("timesteps_requested") or hp.get("n_timesteps")
    if budget is None:
        return None
    res = meta.get("residual") or None
    return {"kind": kind, "residual": res, "env_kwargs": meta.get("env_kwargs"),
            "trained_under": meta.get("trained_under"),
            "n_envs": tr.get("n_envs", hp.get("n_envs")), "budget": int(budget),
            "hyperparams": {k: v for k, v in hp.items() if k not in _NOT_CONFIG}}


def _differences(a: dict[str, Any], b: dict[str, Any]) -> list[str]:
    out = []
    for key in ("residual", "env_kwargs", "trained_under", "n_envs", "budget"):
        if a[key] != b[key]:
            out.append(key if key != "budget" else f"budget ({a[key]} vs {b[key]} steps)")
    ha, hb = a["hyperparams"], b["hyperparams"]
    keys = sorted(k for k in set(ha) | set(hb) if ha.get(k) != hb.get(k))
    if keys:
        out.append("hyperparameters (" + ", ".join(keys) + ")")
    return out


def pooling(entries) -> dict[str, Any]:
    """Say which learned entries are pooled as seeds, and why the others are not.

    Parameters
    ----------
    entries : list of Entry
        The comparison's entries (`agents.evaluation.Entry`).

    Returns
    -------
    dict[str, Any]
        ``{"groups": {name: [labels]}, "unpooled": [{"label", "kind", "reason"}]}``: a
        group is named by its kind, with ``" (config k)"`` when one kind has several
        configurations of two or more models each.
    """
    by_kind: dict[str, list[tuple[Any, dict | None]]] = {}
    for e in entries:
        k = kind_of(e)
        if k is not None:
            by_kind.setdefault(k, []).append((e, seed_signature(e)))
    groups: dict[str, list] = {}
    unpooled = []
    for kind, members in by_kind.items():
        configs: list[tuple[dict, list]] = []
        for e, sig in members:
            if sig is None:
                continue
            for known, es in configs:
                if known == sig:
                    es.append(e)
                    break
            else:
                configs.append((sig, [e]))
        multi = [(sig, es) for sig, es in configs if len(es) >= 2]
        for i, (_, es) in enumerate(multi):
            groups[kind if len(multi) == 1 else f"{kind} (config {i + 1})"] = es
        pooled = {id(e) for _, es in multi for e in es}
        for e, sig in members:
            if id(e) in pooled or len(members) < 2:
                continue
            if sig is None:
                why = ("it has no fohflc-gym record of its training configuration "
                       "(hyperparameters and budget), so it is no seed of another model")
            else:
                others = [s for s, es in configs if s is not sig and s != sig]
                diffs = sorted({d for o in others for d in _differences(sig, o)})
                why = ("no other model shares its training configuration" +
                       (f": it differs in {'; '.join(diffs)}" if diffs else ""))
            unpooled.append({"label": e.label, "kind": kind, "reason": why})
    return {"groups": groups, "unpooled": unpooled}


def seed_groups(entries) -> dict[str, list]:
    """Group the competing learned entries that are seeds of one training configuration.

    Parameters
    ----------
    entries : list of Entry
        The comparison's entries (`agents.evaluation.Entry`).

    Returns
    -------
    dict of str to list
        Each group of two or more entries of one configuration (`seed_signature`), by name
        (`pooling`), to those entries, in order.
    """
    return pooling(entries)["groups"]


def _cofs(members) -> np.ndarray:
    return np.array([[r["cof"] for r in e.rows] for e in members], dtype=np.float64)


def _triple(t: tuple[float, float, float]) -> dict[str, float]:
    return {"point": t[0], "low": t[1], "high": t[2]}


def seed_intervals(entries, scenarios: list[str], reps: int = stats.REPS,
                   seed: int = 0) -> dict[str, Any]:
    """Interval estimates for every seed group among ``entries`` (module docstring).

    Parameters
    ----------
    entries : list of Entry
        Evaluated `agents.evaluation.Entry` objects (rows filled).
    scenarios : list of str
        Scenario names, the order of every entry's rows.
    reps : int, default stats.REPS
        Bootstrap replicates.
    seed : int, default 0
        The bootstrap generator's seed (the same intervals on every machine).

    Returns
    -------
    dict[str, Any]
        ``{"groups": {kind: {...}}, "reps", "confidence", "seed", "estimator"}``; empty
        ``groups`` when no kind has two models.
    """
    pool = pooling(entries)
    groups = pool["groups"]
    grouped = {id(e) for m in groups.values() for e in m}
    singles = [e for e in entries if not e.reference and id(e) not in grouped]
    out: dict[str, Any] = {}
    for kind, members in groups.items():
        c = _cofs(members)
        per = []
        for j, sc in enumerate(scenarios):
            p, lo, hi = stats.stratified_bootstrap_ci(c[:, j], "iqm", reps, seed=seed)
            per.append({"scenario": sc, "iqm": p, "low": lo, "high": hi,
                        "min": float(c[:, j].min()), "max": float(c[:, j].max()),
                        "values": c[:, j].tolist()})
        p, lo, hi = stats.stratified_bootstrap_ci(c, "iqm", reps, seed=seed)
        against = {}
        for other in singles:
            b = _cofs([other])
            wins = (c < b).sum(axis=1)
            against[other.label] = {
                "poi": _triple(stats.poi_ci(c, b, reps=reps, seed=seed)),
                "cof_ratio_iqm": _triple(stats.stratified_bootstrap_ci(c / b, "iqm", reps,
                                                                       seed=seed)),
                "wins": wins.tolist(),
                "wins_mean": _triple(stats.stratified_bootstrap_ci(wins.astype(float), "mean",
                                                                   reps, seed=seed)),
            }
        for k2, m2 in groups.items():
            if k2 != kind:
                against[k2] = {"poi": _triple(stats.poi_ci(c, _cofs(m2), reps=reps, seed=seed))}
        out[kind] = {"members": [e.label for e in members], "n_seeds": len(members),
                     "per_scenario": per, "iqm_all_scenarios": _triple((p, lo, hi)),
                     "against": against,
                     "per_scenario_interval_supported": len(members) >= MIN_SEEDS_MEDIAN_CI}
    return {"groups": out, "unpooled": pool["unpooled"], "reps": reps,
            "confidence": stats.CONFIDENCE, "seed": seed,
            "estimator": "IQM (trim_mean 0.25) with stratified percentile bootstrap; "
                         "probability of improvement with independent stratified bootstrap "
                         "(rliable's, fohflc_gym.stats)"}


def _ci(d: dict[str, float], fmt: str = ".4g") -> str:
    return f"{d['point']:{fmt}} [{d['low']:{fmt}}, {d['high']:{fmt}}]"


def intervals_markdown(iv: dict[str, Any]) -> str:
    """Format ``intervals.md``: one section per seed group.

    Parameters
    ----------
    iv : dict of str to Any
        What `seed_intervals` returns.

    Returns
    -------
    str
        The Markdown text.
    """
    conf = round(100 * iv["confidence"])
    lines = [f"### Across training seeds ({conf} % intervals, {iv['reps']} stratified bootstrap "
             f"replicates, seed {iv['seed']})", ""]
    for kind, g in iv["groups"].items():
        lines += [f"#### {kind}: {g['n_seeds']} seeds ({', '.join(g['members'])})", ""]
        if g["n_seeds"] < MIN_SEEDS_MEDIAN_CI:
            lines += [f"**With {g['n_seeds']} seeds the per-scenario intervals cannot tell "
                      f"much:** a bootstrap interval never leaves the range of the "
                      f"{g['n_seeds']} values (min, max), and that range covers the median of "
                      f"the seeds' distribution with probability "
                      f"{range_coverage(g['n_seeds']):.3g} only; a 95 % interval of a median "
                      f"needs {MIN_SEEDS_MEDIAN_CI} seeds. The all-scenario rows pool the "
                      "scenarios.", ""]
        lines += ["| scenario | IQM of COF | 95 % CI | min | max |", "|---|---|---|---|---|"]
        lines += [f"| {r['scenario']} | {r['iqm']:.4g} | [{r['low']:.4g}, {r['high']:.4g}] | "
                  f"{r['min']:.4g} | {r['max']:.4g} |" for r in g["per_scenario"]]
        lines += [f"| **all scenarios** | {_ci(g['iqm_all_scenarios'])} | | | |", "",
                  "| against | P(improvement) [95 % CI] | IQM of COF ratio [95 % CI] | "
                  "scenarios won, per seed | mean won [95 % CI] |", "|---|---|---|---|---|"]
        for other, a in g["against"].items():
            ratio = _ci(a["cof_ratio_iqm"]) if "cof_ratio_iqm" in a else "–"
            wins = ", ".join(map(str, a["wins"])) if "wins" in a else "–"
            mean = _ci(a["wins_mean"], ".3g") if "wins_mean" in a else "–"
            lines.append(f"| {other} | {_ci(a['poi'], '.3f')} | {ratio} | {wins} | {mean} |")
        lines.append("")
    for u in iv.get("unpooled", []):
        lines.append(f"- `{u['label']}` ({u['kind']}) is not pooled with other models of its "
                     f"kind: {u['reason']}; it is reported on its own.")
    if iv.get("unpooled"):
        lines.append("")
    lines.append("P(improvement): the probability that a seed's COF is below the other's in a "
                 "scenario (ties count 1/2), averaged over the scenarios; COF ratio: seed / "
                 "other, lower is better.")
    return "\n".join(lines) + "\n"
