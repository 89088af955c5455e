r"""How often learned policies command a torque at the actuator's bound.

A deterministic actor ending in tanh (TD3's) can learn to sit at the bound, where the tanh's
gradient vanishes; SAC's squashed-Gaussian likelihood charges its entropy term for every
action pushed there. This module measures which of the two a trained policy does: the fraction
of control steps at which a joint's torque is at the bound, on the validation episodes (never
a judged one) of `fohflc_gym.scenarios.validation_pairs`, beside the episode's COF::

    python -m agents.rl.saturation "td3=runs/td3-seed*/td3.zip" "sac=runs/sac-seed*/sac.zip" \
        --profile industrial --out runs/saturation

Writes ``saturation.json`` and ``saturation.md``; ``--overwrite`` to replace them.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

#: A torque within this fraction of the bound counts as at the bound (the tanh output is
#: continuous, so an exact equality would count almost nothing).
AT_BOUND_TOL = 0.01

OUT_FILES = ("saturation.json", "saturation.md")


def at_bound_fraction(tau, bound: float, tol: float = AT_BOUND_TOL) -> np.ndarray:
    """Return, per joint, the fraction of control steps with the torque at the bound.

    Parameters
    ----------
    tau : array_like, shape (T, 2)
        The torques applied at each control step [N m].
    bound : float
        The actuator's torque bound [N m], > 0.
    tol : float
        ``|tau| >= (1 - tol) * bound`` counts as at the bound, in [0, 1).

    Returns
    -------
    ndarray, shape (2,)
        The fractions, in [0, 1].

    Raises
    ------
    ValueError
        An empty or non-(T, 2) ``tau``, a bound <= 0 or a ``tol`` outside [0, 1).
    """
    tau = np.asarray(tau, dtype=np.float64)
    if tau.ndim != 2 or tau.shape[1] != 2 or len(tau) == 0:
        raise ValueError(f"tau must have shape (T, 2) with T >= 1, got {tau.shape}")
    if not (np.isfinite(bound) and bound > 0):
        raise ValueError(f"bound must be a finite torque > 0 [N m], got {bound!r}")
    if not (0.0 <= tol < 1.0):
        raise ValueError(f"tol must be in [0, 1), got {tol!r}")
    return np.mean(np.abs(tau) >= (1.0 - tol) * bound, axis=0)


def saturation_rows(policy, profile: str | None = "industrial", control_dt: float = 0.01,
                    validation: str = "heldout-noise", n_episodes: int = 16) -> list[dict]:
    """Run ``policy`` on the validation episodes and measure each one.

    Parameters
    ----------
    policy : object with SB3's ``predict``
        A learned policy (`agents.rl.policies.load_learned`); its torque limit is the bound.
    profile : str or None
        The deployment profile of the episodes (`fohflc_gym.deployment.Deployment`), None for
        ideal sensing.
    control_dt : float
        The control period [s].
    validation : str
        The validation set (`fohflc_gym.scenarios.validation_pairs`).
    n_episodes : int
        Its episodes.

    Returns
    -------
    list of dict
        Per episode: ``scenario``, ``noise_seed``, ``cof`` [rad s], ``diverged`` and
        ``at_bound`` (per joint, `at_bound_fraction`).
    """
    from fohflc_gym.deployment import Deployment
    from fohflc_gym.evaluate import evaluate
    from fohflc_gym.scenarios import validation_pairs

    bound = float(getattr(policy, "torque_limit", 20.0))
    rows = []
    for scenario, seed in validation_pairs(validation, n_episodes):
        dep = None if profile is None else Deployment.from_profile(profile, control_dt,
                                                                    noise_seed=seed)
        r = evaluate(policy, scenario, timing="sampled", control_dt=control_dt,
                     deployment=dep, return_series=True)
        rows.append({"scenario": scenario, "noise_seed": seed, "cof": float(r.cof),
                     "diverged": bool(r.diverged),
                     "at_bound": at_bound_fraction(r.tau, bound).tolist()})
    return rows


def summarise(rows: Sequence[Mapping[str, Any]]) -> dict:
    """Return a model's mean fraction at the bound, its median COF and its divergences.

    Parameters
    ----------
    rows : sequence of dict
        `saturation_rows`' episodes.

    Returns
    -------
    dict
        ``episodes``, ``at_bound`` (both joints), ``at_bound_per_joint``, ``cof_median``
        [rad s] and ``diverged`` (episodes).
    """
    frac = np.array([r["at_bound"] for r in rows])
    return {"episodes": len(rows), "at_bound": float(frac.mean()),
            "at_bound_per_joint": frac.mean(axis=0).tolist(),
            "cof_median": float(np.median([r["cof"] for r in rows])),
            "diverged": int(sum(r["diverged"] for r in rows))}


def saturation_markdown(entries: Mapping[str, Mapping[str, Any]], conditions: str) -> str:
    """Return the report: one row per model, grouped by entry.

    Parameters
    ----------
    entries : mapping
        Entry -> ``{"models": {path: {"summary": ...}}}`` (`summarise`).
    conditions : str
        The paragraph that states the episodes and the threshold.

    Returns
    -------
    str
        The Markdown.
    """
    lines = ["# Torque at the bound", "", conditions, "",
             "| entry | model | at the bound (both joints) | joint 1 | joint 2 | median COF "
             "| diverged |", "|---|---|---|---|---|---|---|"]
    for name, e in entries.items():
        for path, m in e["models"].items():
            s = m["summary"]
            j1, j2 = s["at_bound_per_joint"]
            lines.append(f"| {name} | `{path}` | {s['at_bound']:.3f} | {j1:.3f} | {j2:.3f} | "
                         f"{s['cof_median']:.3g} | {s['diverged']} of {s['episodes']} |")
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m agents.rl.saturation NAME=GLOB ... --out DIR``.

    Parameters
    ----------
    argv : sequence of str, optional
        The arguments (default: the command line's).

    Returns
    -------
    int
        0.
    """
    from agents.rl.curves import parse_runs
    from agents.rl.policies import load_learned
    from fohflc_gym.deployment import PROFILES
    from fohflc_gym.provenance import display_path, prepare_out, provenance, write_json
    from fohflc_gym.scenarios import VALIDATION_SETS, validation_pairs

    ap = argparse.ArgumentParser(prog="python -m agents.rl.saturation",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("models", nargs="+", metavar="NAME=GLOB",
                    help="an entry's model zips (fohflc train-rl outputs)")
    ap.add_argument("--profile", default="industrial",
                    help=f"deployment profile of the episodes, one of {sorted(PROFILES)} "
                         "(default: industrial)")
    ap.add_argument("--control-dt", type=float, default=0.01, help="control period [s]")
    ap.add_argument("--validation", default="heldout-noise", choices=VALIDATION_SETS,
                    help="the validation episodes (never judged)")
    ap.add_argument("--episodes", type=int, default=16, help="episodes per model")
    ap.add_argument("--out", required=True, help="output folder")
    ap.add_argument("--overwrite", action="store_true", help="replace saturation.* in --out")
    a = ap.parse_args(argv)
    if a.profile not in PROFILES:
        raise ValueError(f"--profile must be one of {sorted(PROFILES)}, got {a.profile!r}")
    # ideal: no deployment layer at all, as the ideal-sensing models were trained and judged
    profile = None if a.profile == "ideal" else a.profile
    if not (a.control_dt > 0):
        raise ValueError(f"--control-dt must be a period > 0 [s], got {a.control_dt!r}")
    validation_pairs(a.validation, a.episodes)  # its range check, before any model loads
    models = parse_runs(a.models)
    out = prepare_out(a.out, OUT_FILES, a.overwrite)
    policies = {n: {display_path(Path(p)): load_learned(p) for p in ps}
                for n, ps in models.items()}  # every file loads before any episode runs
    from tqdm.auto import tqdm

    entries: dict[str, dict] = {}
    bar = tqdm(total=sum(len(v) for v in policies.values()), unit="model")
    for name, pols in policies.items():
        entries[name] = {"models": {}}
        for path, pol in pols.items():
            rows = saturation_rows(pol, profile, a.control_dt, a.validation, a.episodes)
            entries[name]["models"][path] = {"summary": summarise(rows), "episodes": rows}
            bar.update(1)
    bar.close()
    conditions = (f"Validation episodes `{a.validation}` ({a.episodes} per model, none judged), "
                  f"{'ideal sensing' if profile is None else f'profile `{profile}`'} at "
                  f"{a.control_dt:g} s; a torque within {AT_BOUND_TOL:.0%} of the policy's "
                  "bound counts as at the bound; fractions of control steps, mean over "
                  "episodes.")
    (out / "saturation.md").write_text(saturation_markdown(entries, conditions))
    write_json(out / "saturation.json", {
        "profile": a.profile, "control_dt": a.control_dt, "validation": a.validation,
        "episodes": a.episodes, "tol": AT_BOUND_TOL, "entries": entries,
        "provenance": provenance({"models": {n: list(e["models"]) for n, e in
                                             entries.items()}})})
    print(json.dumps({n: {p: m["summary"]["at_bound"] for p, m in e["models"].items()}
                      for n, e in entries.items()}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
