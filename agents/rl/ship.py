"""Ship a trained run's best model as a named policy (``sac``, ``ppo``, ``residual-sac``).

Copies ``RUN/best_model.zip`` (a format-2 zip written by ``fohflc train-rl``: nothing to
re-package) to ``agents/models/`` and rewrites the policy's record in ``shipped.json`` from the
run's own files — its ``train.json`` (command, seed, timesteps, wall time), its
``eval/evaluations.npz`` (the step of the best model) — a float64 evaluation of the copied zip
on the nominal scenario, and, given ``--spread FILE``, the torch float32 spread measured by
``benchmarks/policy_spread.py`` for the shipped names::

    python -m agents.rl.ship residual-sac runs/rl_seeds/rsac_s2 --spread benchmarks/results/x.json

Refuses a run whose record is not format 2 or whose algorithm or residual base differ from the
name's, and replaces nothing without ``--overwrite``. ``shipped.json`` is written by
`agents.rl.record.write_shipped`: each entry carries the SHA-256 of its zip (``file_sha256``)
and of its own content (``record_sha256``), which `agents.rl.policies.load_learned` checks.
"""

from __future__ import annotations

import argparse
import json
import shutil
import time
from pathlib import Path

import numpy as np

from agents.rl.policies import MODELS_DIR, SHIPPED, inspect_model, load_learned
from agents.rl.record import SHIPPED_RECORDS, read_shipped, write_shipped

KIND = {"sac": ("sac", None), "ppo": ("ppo", None), "residual-sac": ("sac", "fohflc")}


def nominal_cof(zip_path: Path) -> tuple[float, list[float]]:
    """Evaluate a model zip in float64 on the nominal scenario at its control_dt.

    Parameters
    ----------
    zip_path : Path
        The model zip.

    Returns
    -------
    cof : float
        Its COF.
    iae : list of float
        Its IAE of each joint [rad s].
    """
    import gymnasium as gym

    import fohflc_gym  # noqa: F401
    from agents.rl.config import ENV_ID
    from fohflc_gym.episode import rollout

    pol = load_learned(zip_path)
    env = gym.make(ENV_ID, control_dt=pol.control_dt, torque_limit=pol.torque_limit)
    try:
        ep = rollout(pol, env, seed=0)
    finally:
        env.close()
    return float(ep.info["cof"]), [float(v) for v in ep.info["iae"]]


def ship(name: str, run: str | Path, spread: str | Path | None = None,
         overwrite: bool = False) -> dict:
    """Copy ``run``'s best model to the shipped ``name`` and rewrite its record.

    The module docstring says what the record holds and what is refused.

    Parameters
    ----------
    name : str
        The shipped name (``"sac"``, ``"ppo"``, ``"residual-sac"``).
    run : str or Path
        A run folder written by ``fohflc train-rl``.
    spread : str or Path, optional
        The JSON of ``benchmarks/policy_spread.py`` with the torch float32 spread of ``name``.
    overwrite : bool, default False
        Replace the shipped zip and record (required: without it nothing is replaced).

    Returns
    -------
    dict
        The new record of ``name``, with its digests.

    Raises
    ------
    ValueError
        For an unknown name, a run without ``best_model.zip`` or a fohflc-gym record, a record
        that is not format 2 or of another algorithm or residual base, or no ``overwrite``.
    """
    if name not in SHIPPED:
        raise ValueError(f"name must be one of {list(SHIPPED)}, got {name!r}")
    run = Path(run)
    src = run / "best_model.zip"
    if not src.is_file():
        raise ValueError(f"{src} does not exist (a folder written by fohflc train-rl)")
    meta = inspect_model(src).meta
    if meta is None:
        raise ValueError(f"{src} has no fohflc-gym record")
    algo, base = KIND[name]
    got_base = (meta.get("residual") or {}).get("base")
    if meta.get("format") != 2 or meta.get("algo") != algo or got_base != base:
        raise ValueError(f"{src} is a format-{meta.get('format')} {meta.get('algo')} model "
                         f"(residual base {got_base}); {name!r} needs a format-2 {algo} model "
                         f"with residual base {base}")
    dst = MODELS_DIR / SHIPPED[name]
    records_path = MODELS_DIR / SHIPPED_RECORDS
    records = read_shipped(records_path)  # checked against their digests before any change
    if not overwrite:
        raise ValueError(f"shipping {run} as {name} replaces {dst}; pass --overwrite")
    train = json.loads((run / "train.json").read_text())
    ev = np.load(run / "eval" / "evaluations.npz")
    best_step = int(ev["timesteps"][int(np.argmax(ev["results"].mean(axis=1)))])
    shutil.copyfile(src, dst)
    cof, iae = nominal_cof(dst)
    rec = {
        "file": SHIPPED[name], "command": train["command"], "seed": train["seed"],
        "timesteps": train["timesteps"], "best_model_at_step": best_step,
        "wall_time_s": train["wall_time_s"], "steps_per_s": train.get("steps_per_s"),
        "env_time_share": train.get("env_time_share"), "best_eval_cof": train["best_eval_cof"],
        "cof_nominal": cof, "iae_nominal": iae, "precision": "float64",
        "residual": meta.get("residual"), "versions": train.get("versions"),
        "date": time.strftime("%Y-%m-%dT%H:%M:%S"), "copied_from_run": str(run),
        "copied_from": "best_model.zip of the run folder (EvalCallback's best), format 2 as "
                       "written by fohflc train-rl",
        "best_eval_cof_note": "best_eval_cof is EvalCallback's torch float32 figure on the "
                              "training machine",
    }
    if spread is not None:
        s = json.loads(Path(spread).read_text())["summary"][name]
        t = s["torch_nominal_all"]
        f = s.get("float64_nominal_perturbed")
        # Another CPU's float32 kernels are a last-bit change; how far the closed loop carries
        # one is what the float64 runs with 1e-12 observation noise measure, so the known
        # range spans them too (only this machine was measured).
        lo = min(t["min"], train["best_eval_cof"], *([f["min"]] if f else []))
        hi = max(t["max"], train["best_eval_cof"], *([f["max"]] if f else []))
        rec["torch_float32"] = {
            "cof_nominal_at_training": train["best_eval_cof"], "nominal_min": lo,
            "nominal_max": hi, "nominal_rel_spread": (hi - lo) / hi,
            "this_machine": {"min": t["min"], "max": t["max"], "rel_spread": t["rel_spread"],
                             "variants": t["n"], "distinct_values": t["distinct"]},
            "measured_by": f"python benchmarks/policy_spread.py --scenarios nominal ({spread})",
            "note": "SB3's own float32 predict (precision='torch', or plain SB3 load + "
                    "evaluate_policy): a different CPU or BLAS setting gives another value in "
                    "about this range; nominal_min/max span this machine's torch variants and "
                    "the float64 runs with 1e-12 observation noise"}
        if f:
            rec["float64_obs_perturbation_1e-12"] = {
                "nominal_min": f["min"], "nominal_max": f["max"],
                "nominal_rel_spread": f["rel_spread"], "runs": f"{f['n']} perturbation seeds"}
    records[name] = rec
    # with each entry's digests: of the zip (file_sha256) and of the entry (record_sha256)
    return write_shipped(records_path, records, [name])[name]


def main(argv: list[str] | None = None) -> int:
    """Run the command line (``python -m agents.rl.ship``).

    Parameters
    ----------
    argv : list of str, optional
        The arguments; None: ``sys.argv[1:]``.

    Returns
    -------
    int
        The exit status, 0.
    """
    p = argparse.ArgumentParser(prog="python -m agents.rl.ship", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("name", choices=list(SHIPPED))
    p.add_argument("run", help="a run folder of fohflc train-rl")
    p.add_argument("--spread", default=None, help="policy_spread.py's JSON for the torch spread")
    p.add_argument("--overwrite", action="store_true")
    a = p.parse_args(argv)
    rec = ship(a.name, a.run, a.spread, a.overwrite)
    print(f"shipped {a.run} as {a.name}: nominal COF (float64) {rec['cof_nominal']:.6g}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
