"""Intervals across training seeds, for an evaluation given several models of one kind.

When :func:`agents.rl.evaluation.evaluate_policies` compares two or more learned policies of the
same kind (algorithm, and base controller for a residual agent) they are taken as training
seeds of that kind, and :func:`seed_intervals` reports, with the estimators of
:mod:`fohflc_gym.stats` (rliable's, Agarwal et al. 2021):

- per scenario, the IQM of the COF over the seeds with its 95 % bootstrap interval;
- against every other competitor (each classical controller, each other kind): the probability
  of improvement P(COF of a seed < COF of the other) averaged over the scenarios, with its
  stratified-bootstrap interval; against a single controller also the IQM of the COF ratio
  (seed / controller) over seeds x scenarios, and the scenarios won by each seed, with the
  interval of their mean.

With three seeds a per-scenario interval spans little more than the three values; it says how
far apart the seeds are, not where a fourth would land. The aggregate intervals pool the
scenarios and are tighter.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from fohflc_gym import stats


def kind_of(entry) -> str | None:
    """The seed group of a competing learned entry (``"sac"``, ``"residual-sac on fohflc"``),
    ``None`` for classical controllers and reference columns."""
    p = entry.policy
    if entry.reference or not hasattr(p, "kind") or not hasattr(p, "meta"):
        return None
    base = getattr(p, "base", None)
    return p.kind + (f" on {base.kind}" if base is not None else "")


def seed_groups(entries) -> dict[str, list]:
    """Kinds with two or more competing learned entries -> those entries, in order."""
    groups: dict[str, list] = {}
    for e in entries:
        k = kind_of(e)
        if k is not None:
            groups.setdefault(k, []).append(e)
    return {k: v for k, v in groups.items() if len(v) >= 2}


def _cofs(members) -> np.ndarray:
    return np.array([[r["cof"] for r in e.rows] for e in members], dtype=np.float64)


def _triple(t: tuple[float, float, float]) -> dict[str, float]:
    return {"point": t[0], "low": t[1], "high": t[2]}


def seed_intervals(entries, scenarios: list[str], reps: int = stats.REPS,
                   seed: int = 0) -> dict[str, Any]:
    """Interval estimates for every seed group among ``entries`` (module docstring).

    :param entries: evaluated :class:`~agents.rl.evaluation.Entry` objects (rows filled)
    :param scenarios: scenario names, the order of every entry's rows
    :param reps: bootstrap replicates
    :param seed: the bootstrap generator's seed (the same intervals on every machine)
    :returns: ``{"groups": {kind: {...}}, "reps", "confidence", "seed", "estimator"}``; empty
        ``groups`` when no kind has two models
    """
    groups = seed_groups(entries)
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
                     "against": against}
    return {"groups": out, "reps": reps, "confidence": stats.CONFIDENCE, "seed": seed,
            "estimator": "IQM (trim_mean 0.25) with stratified percentile bootstrap; "
                         "probability of improvement with independent stratified bootstrap "
                         "(rliable's, fohflc_gym.stats)"}


def _ci(d: dict[str, float], fmt: str = ".4g") -> str:
    return f"{d['point']:{fmt}} [{d['low']:{fmt}}, {d['high']:{fmt}}]"


def intervals_markdown(iv: dict[str, Any]) -> str:
    """``intervals.md``: one section per seed group."""
    conf = round(100 * iv["confidence"])
    lines = [f"### Across training seeds ({conf} % intervals, {iv['reps']} stratified bootstrap "
             f"replicates, seed {iv['seed']})", ""]
    for kind, g in iv["groups"].items():
        lines += [f"#### {kind}: {g['n_seeds']} seeds ({', '.join(g['members'])})", "",
                  "| scenario | IQM of COF | 95 % CI | min | max |", "|---|---|---|---|---|"]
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
    lines.append("P(improvement): the probability that a seed's COF is below the other's in a "
                 "scenario (ties count 1/2), averaged over the scenarios; COF ratio: seed / "
                 "other, lower is better.")
    return "\n".join(lines) + "\n"
