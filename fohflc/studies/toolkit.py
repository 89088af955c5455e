"""What the studies share: their output folder, their budgets, their scenarios.

One owner for each job that every study does the same way:

- `StudyFolder`: the output folder of a study -- refuse a folder that already holds results
  unless ``--resume`` or ``--overwrite``; refuse, before any work, a folder written by another
  study or (on ``--resume``) by another configuration, naming the fields that differ; hold the
  folder's lock (`tuners.checkpoint.RunLock`) while the study runs in it; clear the study's
  checkpoints on ``--overwrite``;
- `parse_budget`: ``--budget`` -- a name of `BUDGETS` (one meaning in every study) or a number
  of evaluations;
- `resolve_scenarios`: ``--scenarios`` -- ``all`` or names, through the scenarios' owner
  (`fohflc_gym.scenarios.resolve_scenarios`);
- `study_scenario`, `period_label`: the scenarios the tuning studies run (the 16 and the
  design set's constant-payload ones) and how a control period is named in their files.

A study module imports these from here, never another study's private names.
"""

from __future__ import annotations

import json
import reprlib
import shutil
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from tuners.checkpoint import RunLock

__all__ = ["BASELINES", "BUDGETS", "CONTROLLERS", "EVAL_NOISE_OFFSET", "LEARNED", "LEARNED_DT",
           "StudyFolder", "baselines", "config_differences", "parse_budget", "period_label",
           "recorded_study", "resolve_kinds", "resolve_scenarios", "study_scenario"]

#: The controller kinds the tuning studies tune by default (deployment, robustness): their
#: documented list, which their committed folders were run with (``--kinds all``: every
#: registered kind, `fohflc_gym.control.KINDS`).
CONTROLLERS = ("fohflc", "iohflc", "pid", "ctc", "pd-gravity")


def baselines() -> tuple[str, ...]:
    """The baselines a control engineer expects: the registered kinds that declare themselves
    model-based baselines (`fohflc_gym.control.base.ControllerKind.baseline`), then NMPC.

    Returns
    -------
    tuple of str
        Entry names, the kinds in registration order.
    """
    from fohflc_gym.control import KINDS

    return (*(k for k, v in KINDS.items() if v.baseline), "nmpc")


#: `baselines` of the shipped kinds (``ctc``, ``pd-gravity``, ``nmpc``).
BASELINES = baselines()


def resolve_kinds(values: Iterable[str] | None, default: Iterable[str] = CONTROLLERS,
                  flag: str = "--kinds") -> list[str]:
    """``--kinds``: names of registered kinds, or ``all`` (every registered kind).

    Parameters
    ----------
    values : iterable of str or None
        What the user gave (None: ``default``).
    default : iterable of str
        The study's documented list.
    flag : str
        The option's name in the error.

    Returns
    -------
    list of str
        The kinds, without repeats, in registration order.

    Raises
    ------
    ValueError
        A name that is no registered kind, or none at all.
    """
    from fohflc_gym.control import KINDS

    given = list(dict.fromkeys(default if values is None else values))
    if given == ["all"]:
        return list(KINDS)
    bad = [v for v in given if v not in KINDS]
    if bad or not given:
        raise ValueError(f"{flag} must name some of {list(KINDS)} or be 'all', got "
                         f"{bad or given}")
    return [k for k in KINDS if k in given]
#: The shipped learned policies the studies evaluate, and the period they act at [s].
LEARNED = ("sac", "ppo", "residual-sac")
LEARNED_DT = 1e-2
#: Evaluation noise seed = this + tuning seed: a controller is not judged on the noise it was
#: tuned on.
EVAL_NOISE_OFFSET = 1000

#: ``--budget`` names, evaluations per tune, the same in every study that takes a budget:
#: ``quick`` a first look (500), ``paper`` the paper's cuckoo search (25 nests x 100
#: iterations = 5025).
BUDGETS = {"quick": 500, "paper": 5025}


def parse_budget(value: Any, minimum: int = 25, *, why: str = "one batch of 25 nests",
                 flag: str = "--budget") -> int:
    """``--budget``: a name of `BUDGETS` or an integer number of evaluations ``>= minimum``.

    Parameters
    ----------
    value : str or int
        What the user gave.
    minimum : int
        The smallest budget the study can run.
    why : str
        Why that is the minimum (named in the error).
    flag : str
        The option's name in the error.

    Returns
    -------
    int
        The budget in objective evaluations.

    Raises
    ------
    ValueError
        Neither a name of `BUDGETS` nor an integer ``>= minimum``.
    """
    budget = BUDGETS.get(value) if isinstance(value, str) else value
    if budget is None or isinstance(budget, bool):
        try:
            budget = int(value)
        except (TypeError, ValueError):
            budget = None
    if budget is None or int(budget) != budget or budget < minimum:
        names = ", ".join(f"{k} ({v})" for k, v in BUDGETS.items())
        raise ValueError(f"{flag} must be {names} or an integer >= {minimum} ({why}), got "
                         f"{value!r}")
    return int(budget)


def resolve_scenarios(names: str | Iterable[str], flag: str = "--scenarios") -> list[str]:
    """``--scenarios``: ``all`` (the paper's 16, in their order) or names of them.

    Parameters
    ----------
    names : str or iterable of str
        ``["all"]``, names, or a comma-separated string.
    flag : str
        The option's name in the error.

    Returns
    -------
    list of str
        Scenario names, each once (`fohflc_gym.scenarios.resolve_scenarios`).

    Raises
    ------
    ValueError
        An unknown name or none, naming ``flag``.
    """
    from fohflc_gym.scenarios import resolve_scenarios as parse

    try:
        return parse(names if isinstance(names, str) else list(names))
    except ValueError as exc:
        raise ValueError(f"{flag}: {exc}") from None


def period_label(period: float | None) -> str:
    """A control period [s] as the studies' file and table names write it (``continuous``
    for None)."""
    return "continuous" if period is None else f"{period:g}"


def design_scenario(name: str):
    """A scenario of a robust design set: one of the 16, or ``payload-heaviest`` /
    ``payload-lightest`` (nominal with a constant payload at Fig. 2's first / last level)."""
    from fohflc_gym.payload import STAIRCASE_LEVELS, PayloadSchedule
    from fohflc_gym.scenarios import get_scenario

    levels = {"payload-heaviest": STAIRCASE_LEVELS[0], "payload-lightest": STAIRCASE_LEVELS[-1]}
    if name in levels:
        return get_scenario("nominal").replace(
            name=name, payload=PayloadSchedule.constant(levels[name]), table="design set")
    return get_scenario(name)


def study_scenario(name: str, duration: float | None = None):
    """`design_scenario` ``name``, shortened to ``duration`` [s] if given."""
    sc = design_scenario(name)
    return sc if duration is None else sc.replace(duration=duration)


# -- the output folder ---------------------------------------------------------------------------

#: A study's record file -> the study that writes it, for the records that do not name their
#: study (``study.json`` does: its ``"study"`` field).
RECORDS = {"state.json": "reproduce", "front.json": "pareto"}


def run_cells(fn: Callable, jobs: dict, budget: int, bar, executor: str | None = None,
              label: Callable[[Any], str] = str) -> dict:
    """Run a study's independent cells (a tune and its judgement each), in order or spread out.

    Parameters
    ----------
    fn : callable
        The cell, ``fn(*args, progress)``: a module-level function (it is pickled to the
        workers), which writes its own record and checkpoint into the study folder and returns
        the record.
    jobs : dict
        Key -> the arguments of ``fn`` without ``progress``.
    budget : int
        Evaluations per cell, the progress bar's unit.
    bar : tqdm
        The progress bar: per evaluation in-process, per finished cell on an executor.
    executor : str, optional
        ``None``/``"none"``: in-process, one cell after the other; else a spec of
        `tuners.executors.make_executor` (``processes:N``, ``dask-local:N``, a Dask scheduler
        address): whole cells on its workers, which must see the study folder.
    label : callable
        A key's text for the progress bar.

    Returns
    -------
    dict
        Key -> record, in the order of ``jobs`` whatever order the cells finished in, so the
        study is the same either way (each record depends only on its arguments).
    """
    done: dict = {}
    if executor in (None, "none"):
        for key, args in jobs.items():
            base = bar.n
            bar.set_postfix_str(label(key))

            def progress(pr, base=base):
                bar.update(base + pr.n_evals - bar.n)

            done[key] = fn(*args, progress)
            bar.update(base + budget - bar.n)
        return done
    from tuners.executors import make_executor, map_jobs

    ex, close = make_executor(executor)
    try:
        for key, rec in map_jobs(fn, {k: (*a, None) for k, a in jobs.items()}, ex):
            done[key] = rec
            bar.update(budget)
            bar.set_postfix_str(f"{label(key)} done")
    finally:
        close()
    return {k: done[k] for k in jobs}


def recorded_study(out: Path) -> tuple[str, Path] | None:
    """The study whose record ``out`` holds, and that record's path; None if it holds none."""
    path = out / "study.json"
    if path.is_file():
        try:
            name = json.loads(path.read_text()).get("study")
        except (ValueError, AttributeError):
            name = None
        return str(name or "unknown"), path
    for file, name in RECORDS.items():
        if (out / file).is_file():
            return name, out / file
    return None


def learned_cell(path: Path, config: dict, model: str | None) -> tuple[dict, dict | None]:
    """The configuration of a learned entry's cell and its saved record, if one matches.

    Parameters
    ----------
    path : Path
        The cell's JSON file.
    config : dict
        The cell's settings; the model's display path and SHA-256 are added when ``model``
        is given, so another zip at the same path is never mistaken for it.
    model : str or None
        The zip of an entry trained elsewhere; None for a shipped policy.

    Returns
    -------
    config : dict
        ``config`` with the model's identity.
    record : dict or None
        The record at ``path`` (None if there is none yet).

    Raises
    ------
    ValueError
        ``path`` holds a record of another configuration.
    """
    from fohflc_gym.provenance import json_safe

    if model is not None:
        from agents.rl.record import file_digest
        from fohflc_gym.provenance import display_path

        config = {**config, "model": display_path(model), "model_sha256": file_digest(model)}
    if not path.exists():
        return config, None
    rec = json.loads(path.read_text())
    if rec.get("config") != json_safe(config):
        raise ValueError(f"{path} is from another configuration of the study; pass "
                         "--overwrite to start afresh")
    return config, rec


_short = reprlib.Repr()
_short.maxstring = _short.maxother = 40
_short.maxlist = _short.maxdict = 4


def config_differences(new: Mapping[str, Any], old: Mapping[str, Any],
                       keys: Iterable[str] | None = None) -> list[str]:
    """The fields in which configuration ``new`` differs from the recorded ``old``, each as
    ``name value (recorded: value)`` with long values shortened.

    Parameters
    ----------
    new : mapping
        The configuration asked for (compared after `fohflc_gym.provenance.json_safe`, as it is
        recorded).
    old : mapping
        The recorded one.
    keys : iterable of str, optional
        The fields compared (default: those of ``new``); a field missing on one side counts
        as absent.

    Returns
    -------
    list of str
    """
    from fohflc_gym.provenance import json_safe

    missing = object()
    out = []
    for k in (list(new) if keys is None else keys):
        a = json_safe(new[k]) if k in new else missing
        b = old.get(k, missing)
        if a != b:
            def show(v):
                return "absent" if v is missing else _short.repr(v)
            out.append(f"{k} {show(a)} (recorded: {show(b)})")
    return out


class StudyFolder:
    """The output folder of one run of a study: checked, locked and prepared before any work.

    `open` refuses (`ValueError`, one line, nothing created or changed):

    - a folder that holds any of ``files`` or ``folders`` without ``resume`` or ``overwrite``
      (or both given);
    - a folder whose record (``study.json``'s ``"study"``, or a `RECORDS` file) is another
      study's, whatever the flags (replacing another study's results is never what was meant);
    - on ``resume``, a record of another configuration: `config_differences` names the
      fields, all but ``extendable`` ones (fields a resumed run may change, e.g. more seeds);
      or one made with a kind or tuner of the user's (``--kind-module``, ``--tuner-module``,
      an entry point) whose code this run lacks or has changed
      (`fohflc_gym.provenance.check_extensions`);
    - a folder another process is running a study in (its lock: `tuners.checkpoint.RunLock`,
      the file ``<out>.lock`` beside it), unless ``shared``.

    It then creates the folder, removes ``folders`` on ``overwrite`` (the whole folder if
    ``whole``) and creates those of ``create``. Use as a context manager (the lock is released
    on leaving).

    Parameters
    ----------
    out : path
        The folder.
    study : str
        The study's name as its record writes it (``study.json``'s ``"study"``).
    files : iterable of str
        The files the study writes into ``out``.
    folders : iterable of str
        Its checkpoint folders in ``out``.
    resume, overwrite : bool
        The user's ``--resume`` / ``--overwrite``.
    config : mapping, optional
        The configuration of this run, compared on ``resume`` with the record's.
    keys : iterable of str, optional
        The fields compared (default: those of ``config``).
    extendable : iterable of str
        Fields of ``config`` a resumed run may change.
    record : str
        The study's record file in ``out``.
    config_of : callable, optional
        The recorded configuration from the record's content (default: its ``"config"``).
    shared : bool
        Several processes may fill the folder side by side (they lock their runs
        themselves, `run_lock`): no folder lock.
    whole : bool
        The folder is the study's alone: any content counts as a previous run and
        ``overwrite`` empties it.
    foreign : iterable of str
        Other studies whose record may sit in ``out`` (a study that writes beside another).
    resumable : bool
        The command has ``--resume`` (else a refusal advises ``--overwrite`` alone).
    create : iterable of str, optional
        The folders of ``folders`` to create (default: all).
    """

    def __init__(self, out: str | Path, study: str, files: Iterable[str] = (),
                 folders: Iterable[str] = (), *, resume: bool = False, overwrite: bool = False,
                 config: Mapping[str, Any] | None = None, keys: Iterable[str] | None = None,
                 extendable: Iterable[str] = (), record: str = "study.json",
                 config_of: Callable[[dict], Mapping[str, Any] | None] | None = None,
                 shared: bool = False, whole: bool = False, foreign: Iterable[str] = (),
                 resumable: bool = True, create: Iterable[str] | None = None) -> None:
        self.out = Path(out)
        self.study, self.files, self.folders = study, tuple(files), tuple(folders)
        self.resume, self.overwrite = bool(resume), bool(overwrite)
        self.config = None if config is None else dict(config)
        self.keys = None if keys is None else tuple(keys)
        self.extendable = set(extendable)
        self.record = record
        self.config_of = config_of or (lambda rec: rec.get("config"))
        self.shared, self.whole, self.foreign = shared, whole, set(foreign)
        self.resumable = resumable
        self.create = self.folders if create is None else tuple(create)
        self._lock: RunLock | None = None
        #: the record of the previous run, on resume (None: a fresh folder)
        self.previous: dict | None = None

    def holds(self) -> bool:
        """Whether the folder holds results of a previous run of this kind."""
        if not self.out.is_dir():
            return False
        if self.whole:
            return any(self.out.iterdir())
        return any((self.out / f).exists() for f in (*self.files, *self.folders))

    def check(self) -> None:
        """Every refusal of `open`, without creating, locking or changing anything.

        Raises
        ------
        ValueError
            See the class docstring.
        """
        if self.resume and self.overwrite:
            raise ValueError("pass at most one of --resume and --overwrite")
        if self.out.exists() and not self.out.is_dir():
            raise ValueError(f"--out {self.out} is a file, not a folder")
        found = recorded_study(self.out) if self.out.is_dir() else None
        if found is not None and found[0] != self.study and found[0] not in self.foreign:
            raise ValueError(f"--out {self.out} holds results of the {found[0]} study "
                             f"({found[1].name}), not of {self.study}; choose another --out")
        if self.holds() and not (self.resume or self.overwrite):
            if not self.resumable:  # a command without --resume must not advise it
                held = sorted(f for f in (*self.files, *self.folders)
                              if (self.out / f).exists())
                raise ValueError(f"--out {self.out} already holds {', '.join(held)}; pass "
                                 "--overwrite to replace them, or choose another folder")
            raise ValueError(f"--out {self.out} already holds a study; pass --resume to "
                             "continue it or --overwrite to start afresh")
        path = self.out / self.record
        if self.resume and self.config is not None and path.is_file():
            try:
                rec = json.loads(path.read_text())
                old = self.config_of(rec)
            except (ValueError, AttributeError, KeyError, TypeError):
                old = None
            if not isinstance(old, Mapping):
                raise ValueError(f"--resume: {path} is not a readable record of the "
                                 f"{self.study} study; pass --overwrite to start afresh")
            keys = [k for k in dict.fromkeys(self.keys or self.config)
                    if k not in self.extendable]
            diff = config_differences(self.config, old, keys)
            if diff:
                raise ValueError(f"--resume: {self.out} holds another configuration of the "
                                 f"{self.study} study: {'; '.join(diff)}; pass the same "
                                 "options, or --overwrite to start afresh, or another --out")
            from fohflc_gym.provenance import check_extensions

            # a kind or tuner of the user's file: the same code, or a refusal naming it
            check_extensions(rec.get("provenance") if isinstance(rec, dict) else None, str(path))
            self.previous = rec

    def open(self) -> Path:
        """`check`, take the folder's lock (unless ``shared``), prepare the folder; returns it.

        Raises
        ------
        ValueError
            See the class docstring.
        """
        from fohflc_gym.provenance import prepare_out
        from tuners.checkpoint import RunLock, RunLocked

        self.check()
        if not self.shared:
            lock = RunLock(self.out, f"the {self.study} study in {self.out}")
            try:
                lock.acquire()
            except RunLocked as exc:
                raise ValueError(f"--out: {exc}; wait for it, or delete the lock file if "
                                 "that process is gone") from None
            self._lock = lock
        try:
            if self.overwrite and self.whole and self.out.is_dir():
                shutil.rmtree(self.out)
            out = prepare_out(self.out, self.files, overwrite=True)
            for d in self.folders:
                if self.overwrite and (out / d).is_dir():
                    shutil.rmtree(out / d)
            for d in self.create:
                (out / d).mkdir(exist_ok=True)
        except BaseException:
            self.close()
            raise
        return out

    def close(self) -> None:
        """Release the folder's lock (if held)."""
        if self._lock is not None:
            self._lock.release()
            self._lock = None

    def __enter__(self) -> Path:
        return self.open()

    def __exit__(self, *exc) -> None:
        self.close()

    def run_lock(self, folder: str | Path, what: str):
        """The lock of one run inside a shared folder (`tuners.checkpoint.RunLock`).

        Parameters
        ----------
        folder : path
            The run's checkpoint folder (the lock is the file ``<folder>.lock``).
        what : str
            How errors name the run.
        """
        from tuners.checkpoint import RunLock

        return RunLock(folder, what)
