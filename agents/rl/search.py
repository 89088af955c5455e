r"""Hyperparameter search for the RL baselines, scored on the validation set, never on a test.

The classical kinds are re-tuned for every period and profile; this gives the learned ones the
same courtesy. Each trial trains one agent (`agents.rl.train.train`) with hyperparameters an
Optuna sampler draws, selects its checkpoint on the validation episodes
(`fohflc_gym.scenarios.validation_pairs`: none is a judged (scenario, noise seed) pair, none
shares a trajectory or noise seed with the held-out family) and is scored by its best mean
validation COF. Optuna's median pruner stops a trial whose evaluation is worse than the median
of earlier trials at the same step, as the RL Zoo's ``--optimize`` does::

    fohflc search-rl --algo ppo --profile industrial --trials 16 --timesteps 500000 \
        --out runs/search-ppo
    fohflc train-rl --algo ppo --hyperparams runs/search-ppo/best.yml ...

Writes into ``out``: ``study.journal`` (Optuna's journal, JSON lines: the resumable state),
``trials/trial-NNNN/`` (each trial's `train` folder), ``search.json`` (every trial: its
hyperparameters, state, score, steps and wall time), ``search.md`` (the table),
``search.png`` (scores per trial and the best so far) and ``best.yml`` (the best trial's
settings in the project's YAML form, for ``--hyperparams``). A residual search records its base
controller's own score on the validation episodes (``base_validation``,
`agents.rl.train.base_validation_cof`): the bar a correction has to clear.

The search spaces (`SAMPLERS`, named ``<algo>`` or ``<algo>-<variant>``: adding one is a
function and an entry) follow the Zoo's ``rl_zoo3.hyperparams_opt`` samplers, with one change:
mini-batches start at 32 (the Zoo's comment; its code starts at 4), since a mini-batch of 4 with
20 epochs costs about a hundred times a trial's budget in gradient steps. ``--space sac-capped``
is the Zoo's SAC space with its compute per env step capped at the shipped settings' order:
mini-batches up to 256 (the shipped value and SB3's default) and networks up to [256, 256]; the
Zoo's full space reaches 2,048 x [400, 300], whose trials here ran at 8 env steps/s
(docs/results/rl/search-residual-sac/). The observation map, the
reward scale, the training conditions and, for a residual agent, the correction bound stay as
shipped. A trial whose training fails (non-finite losses) is recorded as failed with its
error, not raised: a diverging training is a result.

``workers > 1`` runs that many spawned worker processes (`tuners.executors.map_jobs`) that
share the journal, as Optuna's distributed optimisation does, each with its own sampler seed
(`WORKER_SEED_STRIDE`): each asks for a trial while fewer
than ``trials`` are finished or running, so up to ``workers - 1`` trials more than ``trials`` may
run when workers ask at the same moment; which settings TPE draws then depends on the order in
which trials finish (every trial records what it ran). Each worker trains with
``cores // workers`` torch threads.

A stop loses at most the running trials: ``--resume`` reopens the journal, checks the recorded
settings, verifies every finished trial against its folder's ``train.json`` (its score to the
bit) and runs the interrupted trial again with the same hyperparameters before sampling new
ones. Optuna's sampler state is not in the journal, so a resumed search samples differently
from an uninterrupted one (every trial records what it ran).
"""

from __future__ import annotations

import dataclasses
import json
import math
import shutil
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from agents.rl.config import ENV_ID, RESIDUAL_ENV_ID, Hyperparams, check_algo, load_hyperparams
from fohflc_gym.provenance import command_line, prepare_out, provenance, write_json

#: What a resumed search must share with the recorded one.
RECORDED = ("algo", "space", "residual", "residual_gains", "timesteps", "eval_freq",
            "n_eval_episodes", "validation", "deployment", "seed", "hyperparams")

#: Files of the search itself (the trials' folders are under ``trials/``).
FILES = ("study.journal", "search.json", "search.md", "search.png", "best.yml")

#: Training seed of trial ``n``: ``TRIAL_SEED_BASE + n``, apart from the seeds 0-99 that the
#: headline runs train with.
TRIAL_SEED_BASE = 100

#: Worker ``w`` of a parallel search samples with seed ``seed + WORKER_SEED_STRIDE * w``.
WORKER_SEED_STRIDE = 1000


def _pow2(trial, name: str, low: int, high: int) -> int:
    return 2 ** trial.suggest_int(f"{name}_pow", low, high)


def _one_minus(trial, name: str, low: float, high: float) -> float:
    return 1.0 - trial.suggest_float(f"one_minus_{name}", low, high, log=True)


def sample_ppo(trial, hp: Hyperparams) -> dict[str, Any]:
    """Draw PPO's hyperparameters (the Zoo's ``sample_ppo_params`` ranges, batch from 32).

    Parameters
    ----------
    trial : optuna.Trial
        The trial to draw with.
    hp : Hyperparams
        The settings drawn over (unused: PPO's ranges do not depend on them).

    Returns
    -------
    dict
        ``{"algo_kwargs": {...}, "policy_kwargs": {...}}``, merged over the shipped settings.
    """
    arch = trial.suggest_categorical("net_arch", ["tiny", "small", "medium"])
    return {"algo_kwargs": {
        "batch_size": _pow2(trial, "batch_size", 5, 10),
        "n_steps": _pow2(trial, "n_steps", 5, 12),
        "gamma": _one_minus(trial, "gamma", 1e-4, 0.03),
        "gae_lambda": _one_minus(trial, "gae_lambda", 1e-4, 0.1),
        "learning_rate": trial.suggest_float("learning_rate", 1e-5, 2e-3, log=True),
        "ent_coef": trial.suggest_float("ent_coef", 1e-8, 0.1, log=True),
        "clip_range": trial.suggest_categorical("clip_range", [0.1, 0.2, 0.3, 0.4]),
        "n_epochs": trial.suggest_categorical("n_epochs", [1, 5, 10, 20]),
        "max_grad_norm": trial.suggest_float("max_grad_norm", 0.3, 2.0),
    }, "policy_kwargs": {
        "net_arch": {"tiny": [64], "small": [64, 64], "medium": [256, 256]}[arch],
        "activation_fn": trial.suggest_categorical("activation_fn", ["tanh", "relu"]),
    }}


def _sac_space(trial, max_batch_pow: int, archs: dict[str, list[int]]) -> dict[str, Any]:
    train_freq = trial.suggest_int("train_freq", 1, 10)
    arch = trial.suggest_categorical("net_arch", list(archs))
    return {"algo_kwargs": {
        "gamma": _one_minus(trial, "gamma", 1e-4, 0.03),
        "batch_size": _pow2(trial, "batch_size", 5, max_batch_pow),
        "learning_rate": trial.suggest_float("learning_rate", 1e-5, 2e-3, log=True),
        "train_freq": train_freq, "gradient_steps": train_freq,
        "tau": trial.suggest_float("tau", 1e-3, 0.08, log=True),
    }, "policy_kwargs": {"net_arch": archs[arch]}}


def sample_sac(trial, hp: Hyperparams) -> dict[str, Any]:
    """Draw SAC's hyperparameters (the Zoo's ``sample_sac_params`` ranges, batch from 32).

    Parameters
    ----------
    trial : optuna.Trial
        The trial to draw with.
    hp : Hyperparams
        The settings drawn over (unused).

    Returns
    -------
    dict
        ``{"algo_kwargs": {...}, "policy_kwargs": {...}}``; ``gradient_steps`` equals
        ``train_freq`` (one update per env step, the Zoo's choice for one env).
    """
    return _sac_space(trial, 11, {"small": [64, 64], "medium": [256, 256], "big": [400, 300]})


def sample_sac_capped(trial, hp: Hyperparams) -> dict[str, Any]:
    """Draw SAC's hyperparameters with the compute per env step capped (``sac-capped``).

    The Zoo's SAC ranges (`sample_sac`) with mini-batches 32-256 and networks [64, 64] or
    [256, 256]: one update per env step of at most 256 samples through [256, 256] layers, the
    shipped settings' batch on the Zoo's middle network. Why: a trial of the full space's
    2,048 x [256, 256] took 15-32 times a shipped-settings trial's wall time (docs/rl.md).

    Parameters
    ----------
    trial : optuna.Trial
        The trial to draw with.
    hp : Hyperparams
        The settings drawn over (unused).

    Returns
    -------
    dict
        As `sample_sac`.
    """
    return _sac_space(trial, 8, {"small": [64, 64], "medium": [256, 256]})


def sample_td3(trial, hp: Hyperparams) -> dict[str, Any]:
    """Draw TD3's hyperparameters (the Zoo's ``sample_td3_params`` ranges, batch from 32).

    The exploration noise's standard deviation is drawn in [0, 1] normalised action units,
    as the Zoo draws it: SB3 adds the noise to the action scaled to [-1, 1], so it is that
    fraction of the action's bound (`Hyperparams.action_bound`: 20 N m, or the residual's
    5 N m).

    Parameters
    ----------
    trial : optuna.Trial
        The trial to draw with.
    hp : Hyperparams
        The settings drawn over.

    Returns
    -------
    dict
        ``{"algo_kwargs": ..., "policy_kwargs": ..., "fields": {"noise_type", "noise_std"}}``.
    """
    train_freq = trial.suggest_int("train_freq", 1, 10)
    noise = trial.suggest_categorical("noise_type", ["ornstein-uhlenbeck", "normal", "none"])
    frac = trial.suggest_float("noise_std_fraction", 0.0, 1.0)  # of the bound
    arch = trial.suggest_categorical("net_arch", ["small", "medium", "big"])
    return {"algo_kwargs": {
        "gamma": _one_minus(trial, "gamma", 1e-4, 0.03),
        "batch_size": _pow2(trial, "batch_size", 5, 11),
        "learning_rate": trial.suggest_float("learning_rate", 1e-5, 2e-3, log=True),
        "train_freq": train_freq, "gradient_steps": train_freq,
    }, "policy_kwargs": {
        "net_arch": {"small": [64, 64], "medium": [256, 256], "big": [400, 300]}[arch],
    }, "fields": {"noise_type": None if noise == "none" else noise,
                  "noise_std": frac}}


#: The search spaces, ``sampler(trial, hp) -> overrides``, by name: ``<algo>`` is the
#: algorithm's default space, ``<algo>-<variant>`` another space of the same algorithm.
SAMPLERS: dict[str, Callable[[Any, Hyperparams], dict[str, Any]]] = {
    "ppo": sample_ppo, "sac": sample_sac, "sac-capped": sample_sac_capped, "td3": sample_td3}


def space_algo(space: str) -> str:
    """Return the algorithm a search space named ``<algo>[-<variant>]`` belongs to.

    Parameters
    ----------
    space : str
        A `SAMPLERS` name.

    Returns
    -------
    str
        The part before the first ``-``.
    """
    return space.partition("-")[0]


def apply_overrides(hp: Hyperparams, overrides: dict[str, Any]) -> Hyperparams:
    """Return ``hp`` with a sampler's overrides merged in (``hp`` is not changed).

    Parameters
    ----------
    hp : Hyperparams
        The shipped settings.
    overrides : dict
        ``{"algo_kwargs": {...}, "policy_kwargs": {...}, "fields": {...}}`` (any may be
        missing; ``fields`` are `Hyperparams` fields such as ``noise_std``).

    Returns
    -------
    Hyperparams
        A copy with the algorithm's and the policy's keyword arguments updated.
    """
    return dataclasses.replace(
        hp, algo_kwargs={**hp.algo_kwargs, **overrides.get("algo_kwargs", {})},
        policy_kwargs={**hp.policy_kwargs, **overrides.get("policy_kwargs", {})},
        **overrides.get("fields", {}))


def write_hyperparams(path: Path, hp: Hyperparams, residual: bool) -> None:
    """Write ``hp`` as a YAML file `agents.rl.config.load_hyperparams` reads back.

    Parameters
    ----------
    path : Path
        The file.
    hp : Hyperparams
        The settings.
    residual : bool
        Write the residual section too (the same settings), so ``--residual`` reads them.
    """
    import yaml

    section = hp.to_dict()
    doc = {ENV_ID: section, **({RESIDUAL_ENV_ID: section} if residual else {})}
    path.write_text(yaml.safe_dump(doc, sort_keys=False))


def _settings(algo, space, residual, residual_gains, timesteps, eval_freq, n_eval_episodes,
              validation, deployment, seed, hyperparams) -> dict[str, Any]:
    from fohflc_gym.provenance import display_path

    # through JSON, so that a resume compares like with like (tuples become lists)
    return json.loads(json.dumps({"algo": algo, "space": space, "residual": residual,
            "residual_gains": None if residual_gains is None else str(residual_gains),
            "timesteps": int(timesteps), "eval_freq": int(eval_freq),
            "n_eval_episodes": int(n_eval_episodes), "validation": validation,
            "deployment": deployment, "seed": int(seed),
            "hyperparams": None if hyperparams is None else display_path(Path(hyperparams))}))


def _check_args(algo: str, space: str, trials: int, timesteps: int, eval_freq: int,
                n_eval_episodes: int, validation: str, workers: int) -> None:
    check_algo(algo)
    if algo not in SAMPLERS:
        raise ValueError(f"algo must be one of {tuple(SAMPLERS)} for a search (a search space "
                         f"is a function in agents.rl.search.SAMPLERS), got {algo!r}")
    if space not in SAMPLERS or space_algo(space) != algo:
        own = tuple(k for k in SAMPLERS if space_algo(k) == algo)
        raise ValueError(f"space must be one of {algo}'s search spaces {own}, got {space!r}")
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
    for name, v, low in (("trials", trials, 1), ("timesteps", timesteps, 1),
                         ("eval_freq", eval_freq, 1), ("n_eval_episodes", n_eval_episodes, 10)):
        if isinstance(v, bool) or not isinstance(v, int) or v < low:
            raise ValueError(f"{name} must be an integer >= {low}, got {v!r}")
    if eval_freq > timesteps:
        raise ValueError(f"eval_freq ({eval_freq}) must not exceed timesteps ({timesteps}): a "
                         "trial is scored on its evaluations")
    from fohflc_gym.scenarios import VALIDATION_SETS

    if validation not in VALIDATION_SETS:
        raise ValueError(f"validation must be one of {tuple(VALIDATION_SETS)}, got "
                         f"{validation!r}")


def _open_study(out: Path, seed: int, timesteps: int, eval_freq: int, create: bool):
    import optuna
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend

    storage = JournalStorage(JournalFileBackend(str(out / "study.journal")))
    sampler = optuna.samplers.TPESampler(seed=seed, n_startup_trials=5)
    # prune after a third of a trial's evaluations, against at least 5 earlier trials (the
    # Zoo's defaults in env steps)
    pruner = optuna.pruners.MedianPruner(n_startup_trials=5,
                                         n_warmup_steps=max(timesteps // 3, eval_freq))
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    if create:
        return optuna.create_study(study_name="search", storage=storage, sampler=sampler,
                                   pruner=pruner, direction="minimize")
    return optuna.load_study(study_name="search", storage=storage, sampler=sampler,
                             pruner=pruner)


def _trial_dir(out: Path, number: int) -> Path:
    return out / "trials" / f"trial-{number:04d}"


def _shown(algo: str, hp: Hyperparams) -> dict[str, Any]:
    """Return the settings a trial records (``hp.*`` user attributes), re-derived on resume."""
    return {**hp.algo_kwargs, "net_arch": hp.policy_kwargs.get("net_arch"),
            "activation_fn": hp.policy_kwargs.get("activation_fn"),
            **({"noise_type": hp.noise_type, "noise_std": hp.noise_std} if algo == "td3"
               else {})}


def _verify(study, out: Path, space: str, base: Hyperparams) -> None:
    """Check every finished trial before the search trusts it.

    Its folder must hold what the journal says, and this version's search space must map its
    draw to the settings it was trained with.
    """
    from optuna.trial import FixedTrial, TrialState

    for t in study.get_trials(deepcopy=False, states=(TrialState.COMPLETE, TrialState.PRUNED)):
        recorded = {k[3:]: v for k, v in t.user_attrs.items() if k.startswith("hp.")}
        now = json.loads(json.dumps(_shown(space_algo(space), apply_overrides(
            base, SAMPLERS[space](FixedTrial(t.params), base)))))
        changed = sorted(k for k in set(recorded) | set(now) if recorded.get(k) != now.get(k))
        if changed:
            k = changed[0]
            raise ValueError(f"{out}: trial {t.number} was trained with {k}={recorded.get(k)!r}, "
                             f"which this version's search space makes {now.get(k)!r} from "
                             f"the same draw ({', '.join(changed)} differ); the search cannot "
                             "be resumed (start again with --overwrite)")
    for t in study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)):
        path = _trial_dir(out, t.number) / "train.json"
        if not path.is_file():
            raise ValueError(f"{out}: trial {t.number} is recorded as complete but "
                             f"{path} is missing; the search cannot be resumed (start "
                             "again with --overwrite)")
        got = json.loads(path.read_text()).get("best_eval_cof")
        if got is None or float(got) != float(t.user_attrs.get("best_cof", math.nan)):
            raise ValueError(f"{out}: trial {t.number}'s train.json records best COF {got}, "
                             f"the journal {t.user_attrs.get('best_cof')}; the search cannot "
                             "be resumed (start again with --overwrite)")


def _requeue_interrupted(study, out: Path) -> int:
    """Fail the trials a stop left running and queue their hyperparameters again."""
    from optuna.trial import TrialState

    n = 0
    for t in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
        study.tell(t.number, state=TrialState.FAIL)
        study.enqueue_trial(t.params, user_attrs={"retry_of": t.number})
        shutil.rmtree(_trial_dir(out, t.number), ignore_errors=True)
        n += 1
    return n


def search(algo: str, trials: int, timesteps: int, out: str | Path,
           residual: str | None = None, residual_gains: Any = None,
           hyperparams: str | Path | None = None, deployment: Any = "industrial",
           validation: str = "family-noise", n_eval_episodes: int = 16,
           eval_freq: int | None = None, seed: int = 0, resume: bool = False,
           overwrite: bool = False, progress_bar: bool = True,
           command: str | None = None, space: str | None = None,
           workers: int = 1) -> dict[str, Any]:
    """Search an RL algorithm's hyperparameters, each trial scored on the validation set.

    Parameters
    ----------
    algo : str
        ``"ppo"``, ``"sac"`` or ``"td3"`` (`SAMPLERS`).
    trials : int
        Trials in all (a resumed search runs until this many have finished).
    timesteps : int
        Env steps per trial (the search's budget is ``trials * timesteps``, less what the
        pruner stops).
    out : str or Path
        The search's folder.
    residual : str, optional
        Search a residual agent on this controller kind (`agents.rl.train.train`).
    residual_gains : Any, optional
        The base controller's gains (as ``train``).
    hyperparams : str or Path, optional
        The YAML the sampled values are merged over (default: the shipped one).
    deployment : Any, default "industrial"
        Training and validation conditions (as ``train``).
    validation : str, default "family-noise"
        The validation set (`fohflc_gym.scenarios.validation_pairs`).
    n_eval_episodes : int, default 16
        Validation episodes per evaluation (>= 10).
    eval_freq : int, optional
        Env steps between evaluations (default: a tenth of ``timesteps``).
    seed : int, default 0
        The sampler's seed; trial ``n`` trains with seed ``TRIAL_SEED_BASE + n``.
    resume : bool, default False
        Continue the search in ``out`` (its settings must match).
    overwrite : bool, default False
        Start again in an ``out`` that holds a search (its trials are deleted).
    progress_bar : bool, default True
        Show a tqdm bar over the trials.
    command : str, optional
        The command line to record.
    space : str, optional
        The search space (a `SAMPLERS` name of ``algo``'s; default: ``algo``'s own, the
        Zoo's). Recorded: a resume must name the same one.
    workers : int, default 1
        Worker processes sharing the journal (see the module docstring).

    Returns
    -------
    dict
        The ``search.json`` record.

    Raises
    ------
    ValueError
        A bad argument (named), an ``out`` holding a search without ``resume`` or
        ``overwrite``, a resume whose settings differ or whose finished trials do not match
        their folders.
    """
    eval_freq = max(int(timesteps) // 10, 1) if eval_freq is None else eval_freq
    space = algo if space is None else space
    _check_args(algo, space, trials, timesteps, eval_freq, n_eval_episodes, validation,
                workers)
    if resume and overwrite:
        raise ValueError("resume and overwrite exclude each other: resume continues the search "
                         "in out, overwrite deletes it")
    base = load_hyperparams(algo, hyperparams, residual=residual is not None)
    settings = _settings(algo, space, residual, residual_gains, timesteps, eval_freq,
                         n_eval_episodes, validation, deployment, seed, hyperparams)
    out = Path(out)
    journal = out / "study.journal"
    if resume:
        if not journal.is_file():
            raise ValueError(f"--resume: {out} holds no search (no study.journal)")
        old = json.loads((out / "search.json").read_text())["settings"] \
            if (out / "search.json").is_file() else None
        if old is not None:
            # searches recorded before spaces had names ran the algorithm's own
            old.setdefault("space", old.get("algo"))
        if old is not None and old != settings:
            diff = sorted(k for k in RECORDED if old.get(k) != settings.get(k))
            raise ValueError(f"--resume: the search in {out} was run with other settings "
                             f"({', '.join(diff)}); pass the recorded ones")
        study = _open_study(out, seed, timesteps, eval_freq, create=False)
        _verify(study, out, space, base)
        _requeue_interrupted(study, out)
    else:
        prepare_out(out, FILES, overwrite)
        if overwrite:
            for f in FILES:
                (out / f).unlink(missing_ok=True)
            shutil.rmtree(out / "trials", ignore_errors=True)
        study = _open_study(out, seed, timesteps, eval_freq, create=True)
    command = command or command_line()
    reference = None
    if residual is not None:
        from agents.rl.train import base_validation_cof

        reference = base_validation_cof(algo, residual, residual_gains, base, deployment,
                                        validation, n_eval_episodes)
    record = _record(study, out, settings, base, command, reference)
    write_json(out / "search.json", record)  # the settings, before the first trial

    from optuna.trial import TrialState
    from tqdm.auto import tqdm

    def finished() -> int:
        return len(study.get_trials(deepcopy=False, states=(
            TrialState.COMPLETE, TrialState.PRUNED)))

    bar = tqdm(total=trials, initial=min(finished(), trials), unit="trial",
               desc=f"search-rl {algo}", disable=not progress_bar)
    if workers == 1:
        while finished() < trials:
            _run_trial(study, out, base, settings)
            bar.update(1)
            record = _record(study, out, settings, base, command, reference)
            _write_outputs(out, record, study, base, residual is not None)
    else:
        _run_workers(study, out, base, settings, trials, workers, bar,
                     lambda: _write_outputs(out, _record(study, out, settings, base, command,
                                                         reference),
                                            study, base, residual is not None))
    bar.close()
    record = _record(study, out, settings, base, command, reference)
    _write_outputs(out, record, study, base, residual is not None)
    return record


def _claimed(study) -> int:
    from optuna.trial import TrialState

    return len(study.get_trials(deepcopy=False, states=(
        TrialState.COMPLETE, TrialState.PRUNED, TrialState.RUNNING)))


def _worker(out: str, base: Hyperparams, settings: dict, trials: int, threads: int,
            index: int) -> int:
    """One worker process of a search: run trials until ``trials`` are claimed.

    Worker ``index`` samples with seed ``seed + WORKER_SEED_STRIDE * index``: with one seed
    the workers' random start-up trials would all draw the same settings.
    """
    import numba
    import torch

    torch.set_num_threads(threads)
    numba.set_num_threads(min(threads, numba.get_num_threads()))
    study = _open_study(Path(out), settings["seed"] + WORKER_SEED_STRIDE * index,
                        settings["timesteps"],
                        settings["eval_freq"], create=False)
    n = 0
    while _claimed(study) < trials:
        _run_trial(study, Path(out), base, settings)
        n += 1
    return n


def _run_workers(study, out: Path, base: Hyperparams, settings: dict, trials: int,
                 workers: int, bar, write_outputs: Callable[[], None]) -> None:
    import multiprocessing
    import os
    import threading
    from concurrent.futures import ProcessPoolExecutor

    from tuners.executors import map_jobs

    # spawned, not forked: the jobs are submitted from a thread of this process
    executor = ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"))
    threads = max(1, (os.cpu_count() or 1) // workers)
    jobs = {w: (str(out), base, settings, trials, threads, w) for w in range(workers)}
    errors: list[BaseException] = []

    def run() -> None:
        try:
            for _ in map_jobs(_worker, jobs, executor):
                pass
        except BaseException as e:  # noqa: BLE001 - re-raised in the caller's thread
            errors.append(e)

    def finished() -> int:
        return sum(t.state.name in ("COMPLETE", "PRUNED")
                   for t in study.get_trials(deepcopy=False))

    runner = threading.Thread(target=run, daemon=True)
    done = finished()
    runner.start()
    try:
        while runner.is_alive():
            runner.join(timeout=10.0)
            now = finished()
            if now != done:
                bar.update(min(now, trials) - min(done, trials))
                done = now
                write_outputs()
    finally:
        executor.shutdown(cancel_futures=True)
    if errors:
        raise errors[0]


def _run_trial(study, out: Path, base: Hyperparams, settings: dict) -> None:
    from optuna.trial import TrialState

    from agents.rl.train import train

    algo, space = settings["algo"], settings["space"]
    trial = study.ask()
    hp = apply_overrides(base, SAMPLERS[space](trial, base))
    for k, v in _shown(algo, hp).items():
        trial.set_user_attr(f"hp.{k}", v)
    folder = _trial_dir(out, trial.number)
    shutil.rmtree(folder, ignore_errors=True)
    pruned: dict[str, int | None] = {"at": None}

    def on_evaluation(steps: int, cof: float) -> bool:
        trial.report(cof if math.isfinite(cof) else 1e300, step=steps)
        if trial.should_prune():
            pruned["at"] = steps
            return False
        return True

    t0 = time.perf_counter()
    try:
        res = train(algo, timesteps=settings["timesteps"], seed=TRIAL_SEED_BASE + trial.number,
                    out=folder, residual=settings["residual"],
                    residual_gains=settings["residual_gains"], hyperparams=hp,
                    eval_freq=settings["eval_freq"],
                    n_eval_episodes=settings["n_eval_episodes"],
                    checkpoint_freq=settings["timesteps"], tensorboard=False,
                    progress_bar=False, deployment=settings["deployment"],
                    validation=settings["validation"], on_evaluation=on_evaluation,
                    command=f"search-rl trial {trial.number}")
    except (ValueError, RuntimeError, FloatingPointError) as e:
        # a training that blows up (non-finite losses or actions) is a result of its settings
        trial.set_user_attr("error", f"{type(e).__name__}: {e}"[:500])
        trial.set_user_attr("wall_time_s", round(time.perf_counter() - t0, 2))
        study.tell(trial, state=TrialState.FAIL)
        return
    trial.set_user_attr("best_cof", res.best_cof)
    trial.set_user_attr("timesteps", int(res.record["timesteps"]))
    trial.set_user_attr("wall_time_s", round(res.wall_time, 2))
    if pruned["at"] is not None:
        trial.set_user_attr("pruned_at", pruned["at"])
        study.tell(trial, state=TrialState.PRUNED)
        return
    value = res.best_cof if math.isfinite(res.best_cof) else float("inf")
    study.tell(trial, value)


def _record(study, out: Path, settings: dict, base: Hyperparams, command: str,
            reference: dict | None = None) -> dict:
    from optuna.trial import TrialState

    rows = []
    for t in study.get_trials(deepcopy=False):
        if t.state == TrialState.WAITING:
            continue
        rows.append({"number": t.number, "state": t.state.name, "params": t.params,
                     "hyperparams": {k[3:]: v for k, v in t.user_attrs.items()
                                     if k.startswith("hp.")},
                     "best_cof": t.user_attrs.get("best_cof"),
                     "timesteps": t.user_attrs.get("timesteps"),
                     "pruned_at": t.user_attrs.get("pruned_at"),
                     "wall_time_s": t.user_attrs.get("wall_time_s"),
                     "error": t.user_attrs.get("error"),
                     "retry_of": t.user_attrs.get("retry_of"),
                     "folder": _trial_dir(out, t.number).relative_to(out).as_posix()})
    complete = [r for r in rows if r["state"] == "COMPLETE"]
    best = min(complete, key=lambda r: r["best_cof"], default=None)
    steps = sum(r["timesteps"] or 0 for r in rows)
    return {"settings": settings, "base_hyperparams": base.source,
            "sampler": "optuna TPESampler(seed, n_startup_trials=5)",
            "pruner": "optuna MedianPruner(n_startup_trials=5, n_warmup_steps=timesteps // 3)",
            "score": "best mean validation COF over the trial's evaluations (lower is better)",
            "base_validation": reference,
            "trials": rows, "best": best, "env_steps_trained": steps,
            "wall_time_s": round(sum(r["wall_time_s"] or 0 for r in rows), 1),
            "provenance": {**provenance({"search": settings}), "command": command}}


def _write_outputs(out: Path, record: dict, study, base: Hyperparams, residual: bool) -> None:
    write_json(out / "search.json", record)
    (out / "search.md").write_text(search_table(record))
    plot_search(record, out / "search.png")
    best = record["best"]
    if best is not None:
        t = study.trials[best["number"]]
        hp = apply_overrides(base, SAMPLERS[record["settings"]["space"]](
            _FixedTrial(t.params), base))
        write_hyperparams(out / "best.yml", hp, residual)


class _FixedTrial:
    """A finished trial's parameters, replayed through a sampler.

    Optuna's ``FixedTrial`` would do, but warns about every ``*_pow`` name.
    """

    def __init__(self, params: dict[str, Any]):
        self.params = params

    def suggest_int(self, name, *a, **k):
        return int(self.params[name])

    def suggest_float(self, name, *a, **k):
        return float(self.params[name])

    def suggest_categorical(self, name, *a, **k):
        return self.params[name]


def search_table(record: dict) -> str:
    """Return the trials as a Markdown table, best first.

    Parameters
    ----------
    record : dict
        A ``search.json`` record.

    Returns
    -------
    str
        The settings, the budget spent and one row per trial.
    """
    s = record["settings"]
    rows = sorted(record["trials"], key=lambda r: (r["state"] != "COMPLETE",
                                                   r["best_cof"] if r["best_cof"] is not None
                                                   else math.inf))
    keys = sorted({k for r in rows for k in r["hyperparams"]})
    lines = [f"# Hyperparameter search: {s['algo'].upper()}"
             + (f" residual on {s['residual']}" if s["residual"] else ""),
             "",
             f"{len(rows)} trials of {s['timesteps']:,} env steps, `{s['deployment']}`, scored "
             f"by the best mean COF over {s['n_eval_episodes']} `{s['validation']}` validation "
             f"episodes (every {s['eval_freq']:,} steps); {record['env_steps_trained']:,} env "
             f"steps trained in {record['wall_time_s']:,.0f} s. {record['sampler']}, "
             f"{record['pruner']}." + (
                 f" The base {s['residual'].upper()} alone (a zero correction) scores "
                 f"{record['base_validation']['mean_cof']:.4g} on the same episodes."
                 if record.get("base_validation") else ""), "",
             "| trial | state | best validation COF | steps | wall [s] | " + " | ".join(keys)
             + " |", "|" + "---|" * (5 + len(keys))]
    for r in rows:
        cof = "" if r["best_cof"] is None else f"{r['best_cof']:.4g}"
        vals = [_fmt(r["hyperparams"].get(k)) for k in keys]
        lines.append(f"| {r['number']} | {r['state'].lower()} | {cof} | "
                     f"{r['timesteps'] or ''} | {r['wall_time_s'] or ''} | "
                     + " | ".join(vals) + " |")
    return "\n".join(lines) + "\n"


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.3g}"
    return "" if v is None else str(v)


def plot_search(record: dict, path: Path) -> None:
    """Plot each trial's best validation COF and the best so far (PNG, Agg backend).

    Parameters
    ----------
    record : dict
        A ``search.json`` record.
    path : Path
        The PNG file.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = [r for r in record["trials"] if r["best_cof"] is not None]
    fig, ax = plt.subplots(figsize=(6, 3.5))
    best, xs, ys = math.inf, [], []
    for state, marker in (("COMPLETE", "o"), ("PRUNED", "x")):
        pts = [(r["number"], r["best_cof"]) for r in rows if r["state"] == state]
        if pts:
            xs_, ys_ = zip(*pts, strict=True)
            ax.plot(xs_, ys_, marker, label=state.lower(),
                    color="C0" if marker == "o" else "C7")
    for r in sorted(rows, key=lambda r: r["number"]):
        if r["state"] == "COMPLETE":
            best = min(best, r["best_cof"])
            xs.append(r["number"])
            ys.append(best)
    if xs:
        ax.step(xs, ys, where="post", color="C3", label="best so far")
    if record.get("base_validation"):
        ax.axhline(record["base_validation"]["mean_cof"], color="k", ls="--", lw=0.8,
                   label=f"base {record['settings']['residual']} alone")
    ax.set_yscale("log")
    ax.set_xlabel("trial")
    ax.set_ylabel("best validation COF")
    ax.set_title(f"search-rl {record['settings']['algo']}", fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
