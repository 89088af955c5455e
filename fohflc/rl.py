"""``fohflc train-rl`` and ``fohflc evaluate``: register them with `add_subcommands`.

::

    from fohflc.rl import add_subcommands
    sub = parser.add_subparsers(dest="command", required=True)
    add_subcommands(sub)
    args = parser.parse_args(argv)
    return args.func(args)          # an int exit code; ValueError for bad input

Both handlers raise `ValueError` for bad input (unknown algorithm, non-positive timesteps,
a policy file that does not exist or was trained for other spaces); ``fohflc``'s ``main`` turns
it into exit code 2. Registering them needs no ``rl`` extra: without it (stable-baselines3,
torch, pyyaml) both commands are listed and fail with one line naming ``pip install -e ".[rl]"``.
"""

from __future__ import annotations

import argparse
import math
import sys

from agents import POLICIES
from agents.rl.config import ALGOS, RESIDUAL_BASES
from fohflc._options import (
    add_control_dt,
    add_deployment_arguments,
    add_output_arguments,
    add_progress,
    add_torque_limit,
    deployment_spec,
)

#: What the rl extra brings; the commands check for them before any work.
RL_EXTRA_MODULES = ("stable_baselines3", "torch", "yaml")
RL_EXTRA_HINT = 'pip install -e ".[rl]"'


def count(text: str) -> int:
    """argparse type: a whole number, also written ``2e5`` or ``200_000`` (range checked by the
    handlers, which name the parameter)."""
    try:
        return int(text.replace("_", ""))
    except ValueError:
        pass
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a whole number: {text!r}") from None
    if not math.isfinite(v) or v != int(v):
        raise argparse.ArgumentTypeError(f"not a whole number: {text!r}")
    return int(v)


def _require_rl_extra() -> None:
    """ValueError (exit code 2) with the install hint if the ``rl`` extra is missing."""
    import importlib.util

    missing = [m for m in RL_EXTRA_MODULES if importlib.util.find_spec(m) is None]
    if missing:
        raise ValueError(f"this command needs the rl extra ({', '.join(missing)} missing): "
                         f"{RL_EXTRA_HINT}")


def cmd_train_rl(args: argparse.Namespace) -> int:
    """Handler of ``fohflc train-rl``."""
    from agents.rl.config import check_algo

    check_algo(args.algo)
    _require_rl_extra()
    if args.timesteps is not None and args.timesteps <= 0:
        raise ValueError(f"--timesteps must be a positive number of env steps, got "
                         f"{args.timesteps}")
    for flag, v, lo in (("--seed", args.seed, 0), ("--n-envs", args.n_envs, 1),
                        ("--eval-freq", args.eval_freq, 1),
                        ("--n-eval-episodes", args.n_eval_episodes, 1),
                        ("--checkpoint-freq", args.checkpoint_freq, 1),
                        ("--verbose", args.verbose, 0)):
        if v is not None and v < lo:
            raise ValueError(f"{flag} must be a whole number >= {lo}, got {v}")
    from agents.rl.train import describe_conditions, run_files, train
    from fohflc_gym.provenance import command_line, prepare_out

    if getattr(args, "noise_seed", 0):
        raise ValueError("--noise-seed does not apply to train-rl: the training arms draw their "
                         "sensor noise from --seed (one SeedSequence child per arm)")
    deployment = deployment_spec(args)
    scenarios = _scenario_names(args.scenarios)
    randomize = _randomize(args.randomize)
    if deployment is not None or scenarios is not None or randomize is not None:
        from agents.rl.config import load_hyperparams
        from agents.rl.train import check_training_conditions

        hp = load_hyperparams(args.algo, args.hyperparams, residual=args.residual is not None)
        check_training_conditions(hp, args.vec_env, deployment, scenarios, randomize)
    validation = getattr(args, "validation", None)
    if validation is not None:
        from fohflc_gym.scenarios import validation_pairs

        validation_pairs(validation, 16 if args.n_eval_episodes is None else args.n_eval_episodes)
    prepare_out(args.out, run_files(args.algo), args.overwrite)  # before any work starts
    if args.residual is not None and args.residual_gains is None:
        print(_residual_base_line(args))  # the base's gains came from a default: which file
    argv = getattr(args, "cli_argv", None)  # fohflc.cli.main's own argv, also in-process
    command = command_line(["fohflc", *argv]) if argv else None
    res = train(args.algo, timesteps=args.timesteps, seed=args.seed, out=args.out,
                residual=args.residual, residual_gains=args.residual_gains,
                hyperparams=args.hyperparams, vec_env=args.vec_env, n_envs=args.n_envs,
                eval_freq=args.eval_freq, n_eval_episodes=args.n_eval_episodes,
                checkpoint_freq=args.checkpoint_freq, tensorboard=not args.no_tensorboard,
                progress_bar=not args.quiet, verbose=args.verbose,
                command=command, overwrite=args.overwrite, deployment=deployment,
                scenarios=scenarios, randomize=randomize, validation=validation)
    r = res.record
    kind = f"residual {args.algo.upper()} on {args.residual}" if args.residual else \
        args.algo.upper()
    asked = "" if r["timesteps"] == r["timesteps_requested"] else \
        f" (asked {r['timesteps_requested']}; SB3 trains whole rollouts)"
    print(f"{kind}: {r['timesteps']} steps{asked} in {r['wall_time_s']:.1f} s "
          f"({r['steps_per_s']} steps/s, {100 * r['env_time_share']:.1f} % in the env); "
          f"best eval COF ({'validation: ' + validation if validation else 'nominal'}) = "
          f"{res.best_cof:.5g}")
    if r.get("trained_under"):
        print(f"trained under {describe_conditions(r['trained_under'])}")
    print(f"wrote {res.model_path}, {res.best_model_path}, {res.out / 'train.json'}")
    return 0


def cmd_search_rl(args: argparse.Namespace) -> int:
    """Handler of ``fohflc search-rl``."""
    _require_rl_extra()
    from agents.rl.search import search
    from fohflc_gym.provenance import command_line

    argv = getattr(args, "cli_argv", None)
    record = search(args.algo, args.trials, args.timesteps, args.out, residual=args.residual,
                    residual_gains=args.residual_gains, hyperparams=args.hyperparams,
                    deployment=deployment_spec(args), validation=args.validation,
                    n_eval_episodes=args.n_eval_episodes, eval_freq=args.eval_freq,
                    seed=args.seed, resume=args.resume, overwrite=args.overwrite,
                    progress_bar=not args.quiet,
                    command=command_line(["fohflc", *argv]) if argv else None,
                    space=args.space, workers=args.workers)
    best = record["best"]
    states = [r["state"] for r in record["trials"]]
    print(f"{len(states)} trials ({states.count('COMPLETE')} complete, "
          f"{states.count('PRUNED')} pruned, {states.count('FAIL')} failed), "
          f"{record['env_steps_trained']:,} env steps in {record['wall_time_s']:.0f} s")
    if best is not None:
        print(f"best: trial {best['number']}, validation COF {best['best_cof']:.5g}; "
              f"wrote {args.out}/best.yml")
    print(f"wrote {args.out}/search.json, search.md, search.png")
    return 0


def _residual_base_line(args: argparse.Namespace) -> str:
    """One line naming the gains of ``--residual``'s base when ``--residual-gains`` is not
    given: the YAML's ``env_kwargs.base_gains``, else ``tuned``, and for ``tuned`` the file
    (`agents.gains.tuned_gains_path`: the one tuned at the env's period under ideal sensing)."""
    from agents.gains import describe_tuned_under, gains_conditions, tuned_gains_path
    from agents.rl.config import load_hyperparams
    from agents.rl.train import env_kwargs_of
    from fohflc_gym.provenance import display_path

    hp = load_hyperparams(args.algo, args.hyperparams, residual=True)
    word = hp.residual_gains or "tuned"
    source = "the hyperparameters' env_kwargs.base_gains" if hp.residual_gains else "the default"
    head = f"--residual {args.residual}: base gains {word!r} ({source}; --residual-gains sets them)"
    if word == "tuned":
        dt = env_kwargs_of(hp)["control_dt"]
        path = tuned_gains_path(args.residual, dt)  # or a refusal listing the files there are
        return (f"{head}: {display_path(path)} (tuned under "
                f"{describe_tuned_under(gains_conditions(path))})")
    if word == "paper":
        return f"{head}: the paper's Table 4 (the kind's default where the paper gives none)"
    return f"{head}: {word}"


def _scenario_names(names: list[str] | None) -> list[str] | str | None:
    """``--scenarios``: None, ``all`` or names of the 16 (ValueError naming the flag)."""
    from fohflc_gym.scenarios import SCENARIOS

    if not names:
        return None
    if names == ["all"]:
        return "all"
    bad = [n for n in names if n not in SCENARIOS]
    if bad:
        raise ValueError(f"--scenarios takes 'all' or names among {list(SCENARIOS)}, got {bad}")
    return list(names)


def _randomize(items: list[str] | None) -> dict[str, tuple[float, float]] | None:
    """``--randomize KEY=LO:HI ...`` -> ``{key: (lo, hi)}`` (ValueError naming the flag)."""
    from fohflc_gym.envs.two_link_arm_vector import RANDOMIZE_KEYS

    if not items:
        return None
    out: dict[str, tuple[float, float]] = {}
    for item in items:
        key, sep, rng = item.partition("=")
        lo, colon, hi = rng.partition(":")
        try:
            pair = (float(lo), float(hi))
        except ValueError:
            pair = None
        if not sep or not colon or pair is None or key not in RANDOMIZE_KEYS or key in out:
            raise ValueError(f"--randomize takes KEY=LO:HI with KEY among {list(RANDOMIZE_KEYS)}, "
                             f"each once, and LO <= HI factors, got {item!r}")
        out[key] = pair
    return out


def cmd_evaluate(args: argparse.Namespace) -> int:
    """Handler of ``fohflc evaluate``."""
    from agents.evaluation import evaluate_policies, is_model_spec

    if any(is_model_spec(p) for p in args.policy):  # classical controllers need no RL library
        _require_rl_extra()

    import warnings

    from agents.gains import GainsConditionsWarning

    with warnings.catch_warnings():
        # gains tuned under other conditions: one line each, as they are found (before the run)
        warnings.simplefilter("always", GainsConditionsWarning)
        shown = warnings.showwarning

        def show(message, category, filename, lineno, file=None, line=None):
            if issubclass(category, GainsConditionsWarning):
                print(f"fohflc evaluate: warning: {message}", file=sys.stderr)
            else:
                shown(message, category, filename, lineno, file, line)

        warnings.showwarning = show
        rep = evaluate_policies(args.policy, args.scenarios, args.out,
                                control_dt=args.control_dt,
                                gains=args.gains, gains_files=args.gains_file or (),
                                continuous_reference=not args.no_reference, plots=args.plots,
                                torque_limit=args.torque_limit, progress=not args.quiet,
                                precision=args.precision, trust_pickle=args.trust_pickle,
                                trust_edited_record=args.trust_record,
                                labels=args.label, overwrite=args.overwrite,
                                deployment=deployment_spec(args))
    from fohflc_gym.provenance import display_path

    given = {display_path(f) for f in args.gains_file or ()}
    for e in rep.entries:
        if e.gains_file and args.gains == "tuned" and e.gains_file not in given:
            print(f"--gains tuned: {e.label} from {e.gains_file}")
    print((rep.out / "comparison.md").read_text())
    if (rep.out / "intervals.md").exists():
        print((rep.out / "intervals.md").read_text())
    print(f"wrote {len(rep.entries)} tables, comparison.md/.csv, evaluation.json and plots "
          f"to {rep.out}")
    return 0


def add_subcommands(subparsers: argparse._SubParsersAction) -> None:
    """Register ``train-rl`` and ``evaluate`` on an argparse subparsers object.

    Parameters
    ----------
    subparsers
        the result of ``parser.add_subparsers(...)``
    """

    fmt = argparse.ArgumentDefaultsHelpFormatter
    t = subparsers.add_parser(
        "train-rl", formatter_class=fmt,
        help="train a SAC, TD3 or PPO agent (optionally residual) on TwoLinkArm-v0",
        description="Train a stable-baselines3 agent on fohflc_gym/TwoLinkArm-v0 with the "
                    "hyperparameters of agents/hyperparams/<algo>.yml (control_dt 0.01 s, "
                    "rewards x100 in training, the asinh observation map in the policy). "
                    "Writes into --out: <algo>.zip (final model), best_model.zip, "
                    "checkpoints/<algo>_<n>_steps.zip, eval/evaluations.npz, tb/ (TensorBoard, "
                    "if installed), config.yml and train.json; every zip carries its "
                    "fohflc-gym record.")
    t.add_argument("--algo", required=True, metavar="{" + ",".join(ALGOS) + "}",
                   help="algorithm")
    t.add_argument("--residual", choices=list(RESIDUAL_BASES), default=None,
                   help="learn a correction added to this controller's torque")
    t.add_argument("--residual-gains", default=None,
                   help="the base controller's gains: 'tuned' (shipped, tuned at the env's "
                        "control_dt), 'paper' or a gains JSON file (default: %(default)s = the "
                        "residual section's env_kwargs.base_gains, else 'tuned')")
    t.add_argument("--timesteps", type=count, default=None,
                   help="env steps (default: %(default)s = n_timesteps of the YAML); SB3 "
                        "trains whole rollouts, so it may train more (warned, and reported)")
    t.add_argument("--seed", type=count, default=0)
    add_output_arguments(t, "runs/rl",
                         overwrite="replace the model and records of an earlier run in --out")
    t.add_argument("--hyperparams", default=None,
                   help="YAML file (default: %(default)s = agents/hyperparams/<algo>.yml)")
    t.add_argument("--vec-env", choices=["auto", "native", "dummy"], default="auto",
                   help="training VecEnv: the project's native vector env through an SB3 "
                        "adapter, or SB3's DummyVecEnv (auto: native, the faster measured)")
    t.add_argument("--n-envs", type=count, default=None,
                   help="override the YAML's n_envs (default: %(default)s = the YAML's)")
    t.add_argument("--eval-freq", type=count, default=10_000,
                   help="env steps between evaluations on the nominal scenario")
    t.add_argument("--n-eval-episodes", type=count, default=None,
                   help="episodes per evaluation (default: 1; 16 with --validation, >= 10)")
    t.add_argument("--validation", choices=["heldout-noise", "family-noise"], default=None,
                   help="choose best_model.zip on a validation set of noisy episodes none of "
                        "which is judged: the nominal scenario under --n-eval-episodes noise "
                        "seeds, or the 16 scenarios in turn (default: the nominal "
                        "single-episode evaluation the committed runs used)")
    t.add_argument("--checkpoint-freq", type=count, default=50_000,
                   help="env steps between checkpoints")
    t.add_argument("--no-tensorboard", action="store_true", help="do not write TensorBoard logs")
    add_progress(t)
    t.add_argument("--verbose", type=count, default=0, help="SB3 verbosity (0, 1, 2)")
    d = add_deployment_arguments(t, "training conditions (recorded in the run's train.json "
                                    "and in every zip's record, trained_under)")
    d.add_argument("--scenarios", nargs="+", default=None, metavar="SCENARIO",
                   help="'all' or scenario names: each arm draws one per episode (default: "
                        "%(default)s = the YAML's scenario, nominal)")
    d.add_argument("--randomize", nargs="+", default=None, metavar="KEY=LO:HI",
                   help="domain randomisation: each arm draws a factor in [LO, HI] per episode "
                        "for each KEY among m1, m2, b11, b21 (> 0), payload, disturbance "
                        "(amplitude; >= 0), e.g. payload=0.5:1.5 m1=0.9:1.1")
    t.set_defaults(func=cmd_train_rl, argv=None)

    s = subparsers.add_parser(
        "search-rl", formatter_class=fmt,
        help="search PPO's, SAC's or TD3's hyperparameters (Optuna), each trial scored on "
             "the validation set",
        description="Search an RL algorithm's hyperparameters with Optuna (TPE sampler, median "
                    "pruner; the RL Zoo's search spaces, mini-batches from 32): each trial "
                    "trains one agent as fohflc train-rl does and is scored by its best mean "
                    "COF on validation episodes none of which is judged. Writes into --out: "
                    "study.journal (resumable), trials/trial-NNNN/, search.json, search.md, "
                    "search.png and best.yml (for train-rl --hyperparams).")
    s.add_argument("--algo", required=True, choices=["ppo", "sac", "td3"], help="algorithm")
    s.add_argument("--space", default=None,
                   help="search space (default: %(default)s = the algorithm's own, the Zoo's; "
                        "sac-capped: SAC's with mini-batches up to 256 and networks up to "
                        "[256, 256]); recorded, a resume must name the same")
    s.add_argument("--workers", type=count, default=1,
                   help="worker processes sharing the study's journal (each trains with "
                        "cores / workers threads)")
    s.add_argument("--residual", choices=list(RESIDUAL_BASES), default=None,
                   help="search a residual agent on this controller")
    s.add_argument("--residual-gains", default=None,
                   help="the base controller's gains (as train-rl)")
    s.add_argument("--trials", type=count, required=True,
                   help="trials in all (a resumed search runs until this many have finished)")
    s.add_argument("--timesteps", type=count, required=True, help="env steps per trial")
    s.add_argument("--eval-freq", type=count, default=None,
                   help="env steps between evaluations (default: %(default)s = a tenth of "
                        "--timesteps)")
    s.add_argument("--n-eval-episodes", type=count, default=16,
                   help="validation episodes per evaluation (>= 10)")
    s.add_argument("--validation", choices=["heldout-noise", "family-noise"],
                   default="family-noise", help="the validation set")
    s.add_argument("--hyperparams", default=None,
                   help="YAML the sampled values are merged over (default: %(default)s = "
                        "agents/hyperparams/<algo>.yml)")
    s.add_argument("--seed", type=count, default=0,
                   help="the sampler's seed (trial n trains with seed 100 + n)")
    s.add_argument("--resume", action="store_true",
                   help="continue the search in --out (same settings)")
    add_output_arguments(s, "runs/search-rl",
                         overwrite="delete an earlier search in --out and start again")
    add_progress(s)
    add_deployment_arguments(s, "training and validation conditions")
    s.set_defaults(func=cmd_search_rl, argv=None)

    e = subparsers.add_parser(
        "evaluate", formatter_class=fmt,
        help="evaluate classical and learned policies on the 16 scenarios",
        description="Evaluate policies on the paper's scenarios at one control_dt, under "
                    "the same deployment conditions (--profile, or the individual flags). "
                    "Writes into --out: <label>.csv and <label>.md per policy (IAE per link, "
                    "COF, peak torque, diverged), comparison.csv and comparison.md (COF side by "
                    "side, win counts), intervals.md (two or more seeds of one training "
                    "configuration), evaluation.json and plots/<scenario>.png. Zips written by "
                    "`fohflc train-rl` load without unpickling; other SB3 zips need "
                    "--trust-pickle and --control-dt (they record no control period).")
    e.add_argument("--policy", nargs="+", required=True, metavar="POLICY",
                   help=f"one or more of {', '.join(POLICIES)} (classical, gains per --gains), "
                        "sac, ppo, residual-sac (shipped models, loaded from the package folder "
                        "only) or PATH.zip (a model saved by `fohflc train-rl`, or with "
                        "--trust-pickle any SB3 SAC, TD3 or PPO zip for TwoLinkArm-v0)")
    from fohflc._options import add_kind_module

    add_kind_module(e)
    e.add_argument("--label", action="append", default=None, metavar="NAME",
                   help="column name of a learned policy (repeatable, in the order of the "
                        "learned policies; default: %(default)s = its name, file stem, or a "
                        "best_model.zip's folder)")
    e.add_argument("--precision", choices=["float64", "torch"], default="float64",
                   help="learned policies: float64 forward pass with a fixed summation order "
                        "(the same COF on every CPU) or SB3's own float32 predict")
    e.add_argument("--trust-pickle", action="store_true",
                   help="allow model zips without a fohflc-gym record: loading them unpickles "
                        "their data, which runs any code the file contains")
    e.add_argument("--trust-record", action="store_true",
                   help="load a model whose fohflc-gym record does not match its SHA-256 "
                        "digest (edited after it was written), or a shipped model that does "
                        "not match its shipped.json entry, with a warning instead of refusing "
                        "it")

    e.add_argument("--scenarios", nargs="+", default=["all"], metavar="SCENARIO",
                   help="'all' or scenario names")
    add_output_arguments(e, "runs/evaluate",
                         overwrite="replace the results of an earlier evaluation in --out")
    add_control_dt(e, "env step [s] (default: %(default)s = the one the learned policies' "
                      "records hold; 0.01 with classical controllers only; required for a "
                      "zip without a record)")
    e.add_argument("--gains", choices=["tuned", "paper"], default="tuned",
                   help="classical gains: 'tuned' (the shipped or committed file tuned at "
                        "control_dt under the profile of the run, named in the output; "
                        "refused, with the list of the files there are, when none is) or "
                        "the paper's")
    e.add_argument("--gains-file", action="append", default=None, metavar="FILE",
                   help="a gains JSON file {kind, params} for one classical controller "
                        "(repeatable)")
    e.add_argument("--no-reference", action="store_true",
                   help="omit the continuous-timing reference columns of the classical "
                        "controllers")
    e.add_argument("--plots", choices=["none", "nominal", "all"], default="nominal")
    add_torque_limit(e, "the env's torque clip [N m]; inf for none (default: %(default)s)")
    add_progress(e)
    add_deployment_arguments(e, "deployment conditions of every sampled policy "
                                "(fohflc_gym.deployment; the continuous references stay ideal)")
    e.set_defaults(func=cmd_evaluate)
