"""One table format for classical and learned policies over the 16 scenarios, and a comparison.

``evaluate_policies(["sac", "residual-sac", "fohflc", "pid"], "all", out)`` evaluates every policy
on every scenario at the agents' ``control_dt`` and writes into ``out``:

| file | what |
|---|---|
| ``<label>.csv``, ``.md`` | per scenario: IAE per link, COF, peak torque per link, diverged |
| ``comparison.csv``, ``comparison.md`` | COF side by side, the winner per scenario, win counts |
| ``intervals.md`` | several models of one kind (seeds): IQM, intervals, P(improvement) |
| ``evaluation.json`` | everything above, the configuration and versions |
| ``plots/<scenario>.png`` | tracking, torques, path and errors of the policies compared |

Like with like: every policy in the comparison acts through a zero-order hold at the same
``control_dt`` with the env's torque clip. Learned policies are stepped through
``TwoLinkArm-v0``; classical ones run in `fohflc_gym.evaluate.evaluate` with
``timing="sampled"``, which is operation for operation the same loop (checked in
``tests/test_rl.py``), with gains tuned at that ``control_dt`` (``--gains tuned``). For reference
each classical controller is also run in ``continuous`` timing with the paper's gains (Table 4;
PID's hand-set default), the setting those gains were made for; reference columns are shown but
take no part in picking winners.
"""

from __future__ import annotations

import csv
import re
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from agents import POLICIES
from agents.gains import DEFAULT_AGENT_CONTROL_DT, classical_policy, read_gains
from fohflc_gym import validation as check
from fohflc_gym.policy import Policy
from fohflc_gym.provenance import display_path, prepare_out, provenance, write_json
from fohflc_gym.scenarios import get_scenario, resolve_scenarios
from fohflc_gym.validation import DEFAULT_TORQUE_LIMIT

if TYPE_CHECKING:
    from agents.rl.policies import LearnedPolicy

__all__ = ["COLUMNS", "PLOTS", "Entry", "EvaluationReport", "check_policy_spec", "comparison",
           "evaluate_policies", "is_model_spec", "labels_of", "parse_scenarios", "resolve",
           "run_entry", "write_comparison", "write_table"]

#: The columns of the per-policy tables (a subset of `fohflc_gym.evaluate.ROW_FIELDS`).
COLUMNS = ("scenario", "iae1", "iae2", "cof", "peak_torque1", "peak_torque2", "diverged")
PLOTS = ("none", "nominal", "all")


@dataclass
class Entry:
    """One column of the comparison.

    Attributes
    ----------
    label : str
        Name in tables and plots.
    policy : Policy
        The policy object.
    timing : str
        ``"sampled"`` (at the comparison's control_dt) or ``"continuous"``.
    reference : bool
        A reference column (not competing for wins).
    description : str
        What it is (gains, timing, file).
    gains_file : str, optional
        The gains file of a classical entry (``--gains tuned``'s pick or a ``gains_files``
        one), as a record holds it.
    """

    label: str
    policy: Policy
    timing: str
    reference: bool = False
    description: str = ""
    rows: list[dict[str, Any]] = field(default_factory=list)
    gains_file: str | None = None


def is_model_spec(spec: str) -> bool:
    """Tell a learned model from a classical kind.

    Parameters
    ----------
    spec : str
        A policy spec.

    Returns
    -------
    bool
        True for a learned model (a shipped name or a path), False for a classical kind.
    """
    return spec not in POLICIES


def check_policy_spec(spec: str) -> None:
    """Refuse a policy spec that is neither a classical kind, a shipped model nor a zip file.

    Parameters
    ----------
    spec : str
        A registered controller kind, a shipped model name or a model ``.zip`` path.

    Raises
    ------
    ValueError
        A name that is none of these (naming the valid ones), or a path that is no file.
    """
    from agents.rl.policies import SHIPPED

    if not is_model_spec(spec) or spec in SHIPPED:
        return
    if not spec.endswith(".zip") and not Path(spec).exists():
        raise ValueError(f"unknown policy {spec!r}: a controller kind {list(POLICIES)}, a "
                         f"shipped model {list(SHIPPED)} or the path of a model .zip")
    check.existing_file("policy file", spec)


def parse_scenarios(scenarios: str | list[str] | tuple[str, ...]) -> list[str]:
    """Turn ``"all"``, one name, a comma-separated string or a list of names into names.

    The same as `fohflc_gym.scenarios.resolve_scenarios`, its owner.

    Parameters
    ----------
    scenarios : str, list of str or tuple of str
        The scenarios asked for.

    Returns
    -------
    list of str
        The scenario names, each once, in order (``"all"``: the 16 scenarios).

    Raises
    ------
    ValueError
        For an unknown scenario, or none at all.
    """
    return resolve_scenarios(scenarios)


def _label(spec: str) -> str:
    """Return a column's default name.

    A shipped or classical name as is, a zip's stem, or for an ``EvalCallback`` best model
    (``runs/sac_200k/best_model.zip``) its folder's name.
    """
    p = Path(spec)
    if p.suffix != ".zip":
        return spec
    if p.stem == "best_model":
        parent = p.resolve().parent.name
        return parent or p.stem
    return p.stem


def labels_of(policies: list[str], labels: list[str] | tuple[str, ...] | None = None,
              continuous_reference: bool = True) -> list[str]:
    """Return the column labels `resolve` will give, computed without loading anything.

    Parameters
    ----------
    policies : list of str
        The policy specs.
    labels : list of str or tuple of str, optional
        Names of the learned policies' columns, in the order of the learned policies (the
        rest take their default names).
    continuous_reference : bool, default True
        Add a ``"<kind> (continuous)"`` label per classical controller, after the others.

    Returns
    -------
    list of str
        The labels, in the order of the entries.

    Raises
    ------
    ValueError
        For more labels than learned policies, or labels that are not distinct.
    """
    learned = [p for p in policies if is_model_spec(p)]
    labels = list(labels or ())
    if len(labels) > len(learned):
        raise ValueError(f"--label: {len(labels)} labels for {len(learned)} learned "
                         f"polic{'y' if len(learned) == 1 else 'ies'}")
    given = dict(enumerate(labels))
    out, refs, k = [], [], 0
    for spec in policies:
        if is_model_spec(spec):
            out.append(given.get(k) or _label(spec))
            k += 1
        else:
            out.append(spec)
            if continuous_reference:
                refs.append(f"{spec} (continuous)")
    if len(set(out)) != len(out):
        raise ValueError(f"policies must be distinct, got labels {out}; name them with --label")
    return out + refs


def resolve(policies: list[str], control_dt: float | None = None, gains: str = "tuned",
            gains_files: list[str] | tuple[str, ...] = (), continuous_reference: bool = True,
            torque_limit: float = DEFAULT_TORQUE_LIMIT, precision: str = "float64",
            trust_pickle: bool = False,
            labels: list[str] | tuple[str, ...] | None = None,
            trust_edited_record: bool = False,
            deployment=None) -> tuple[list[Entry], float]:
    """Turn policy specs into comparison entries and fix the common ``control_dt``.

    Parameters
    ----------
    policies : list of str
        ``fohflc``, ``iohflc``, ``pid``, shipped model names or ``.zip`` paths.
    control_dt : float, optional
        The env step [s]; default: the learned policies' (which must agree), or
        0.01 s.
    gains : str, default "tuned"
        Classical gains: ``"tuned"`` (tuned at control_dt, shipped) or ``"paper"``.
    gains_files : list of str or tuple of str, default ()
        Gains JSON files overriding ``gains`` for their kind.
    continuous_reference : bool, default True
        Add each classical controller in continuous timing with the
        paper's gains.
    torque_limit : float, default DEFAULT_TORQUE_LIMIT
        The env's torque clip [N m].
    precision : str, default "float64"
        Learned policies' evaluation, ``"float64"`` (bit-reproducible) or
        ``"torch"`` (SB3's float32 predict).
    trust_pickle : bool, default False
        Allow zips without a fohflc-gym record (unpickles them).
    labels : list of str or tuple of str, optional
        Names of the learned policies' columns, in order (default: their names,
        file stems, or a best model's folder).
    trust_edited_record : bool, default False
        Load records that do not match their SHA-256 digest, with a warning
        (`agents.rl.policies.load_learned`).
    deployment : str, dict or Deployment, optional
        The conditions the sampled entries are judged under (None: ideal): ``"tuned"``
        gains are the file tuned at ``control_dt`` under their profile
        (`agents.gains.tuned_gains_path`), and a gains file tuned under other conditions is
        used with a `agents.gains.GainsConditionsWarning`.

    Returns
    -------
    entries : list of Entry
        The compared entries, the continuous references last.
    control_dt : float
        The common env step [s].

    Raises
    ------
    ValueError
        For no policy, unknown gains or policies, learned policies of different
        ``control_dt`` or another torque limit, labels that are not distinct, or
        ``"tuned"`` gains of a kind with no file tuned under the judging profile.
    """
    import warnings

    from agents.gains import (
        GainsConditionsWarning,
        conditions_mismatch,
        gains_conditions,
        profile_of,
        tuned_gains_path,
    )
    from fohflc_gym.deployment import Deployment

    if not policies:
        raise ValueError("give at least one policy")
    if gains not in ("tuned", "paper"):
        raise ValueError(f"gains must be 'tuned' or 'paper', got {gains!r}")
    files: dict[str, str] = {}
    for f in gains_files:
        kind, _ = read_gains(f)
        files[kind] = f
    all_labels = labels_of(policies, labels, continuous_reference)
    learned: list[LearnedPolicy] = []
    for spec, label in zip(policies, all_labels, strict=False):
        if is_model_spec(spec):
            from agents.rl.policies import load_learned  # the rl extra: learned entries only

            learned.append(load_learned(spec, label, control_dt, precision=precision,
                                        trust_pickle=trust_pickle,
                                        trust_edited_record=trust_edited_record))
    dts = {round(p.control_dt, 12) for p in learned}
    if len(dts) > 1:
        raise ValueError(f"the learned policies were trained at different control_dt "
                         f"({sorted(dts)} s); compare policies of one control_dt at a time")
    if control_dt is None:
        control_dt = learned[0].control_dt if learned else DEFAULT_AGENT_CONTROL_DT
    control_dt = check.real("control_dt", control_dt, low=0.0, unit="s")
    for p in learned:
        if not np.isclose(p.torque_limit, torque_limit):
            raise ValueError(f"{p.name} was trained with torque_limit = {p.torque_limit:g} N m, "
                             f"the comparison uses {torque_limit:g} N m")
    dep = Deployment.resolve(deployment, control_dt)
    entries: list[Entry] = []
    refs: list[Entry] = []
    it = iter(learned)
    for spec in policies:
        if is_model_spec(spec):
            p = next(it)
            tr = p.meta.get("train", {})
            steps = tr.get("num_timesteps", tr.get("timesteps", "?"))
            desc = f"{p.kind} ({steps} steps, {p.precision})"
            if p.base is not None:
                desc += f" on {p.base.kind}, correction +-{p.residual_scale:g} N m"
            under = p.meta.get("trained_under")
            if under:
                from agents.rl.train import describe_conditions

                desc += f", trained under {describe_conditions(under)}"
            entries.append(Entry(p.name, p, "sampled", description=desc))
            continue
        if spec not in POLICIES:
            raise ValueError(f"unknown policy {spec!r}")
        g = files.get(spec, gains)
        path = None
        if g == "tuned":  # the file tuned at this period under the judging profile
            profile = profile_of(dep, control_dt)
            path = tuned_gains_path(spec, control_dt, profile)
            what = f"gains tuned at {control_dt:g} s" + (
                "" if profile == "ideal" else f" under the {profile} profile") + \
                f" ({display_path(path)})"
        elif g != "paper":
            path = Path(g)
        ctrl = classical_policy(spec, control_dt, g if path is None else path, torque_limit)
        if path is None:
            what = "paper gains"
        elif g != "tuned":
            what = f"gains from {g}"
        if path is not None:
            rec = gains_conditions(path)
            off = conditions_mismatch(rec, "sampled", control_dt, dep, torque_limit)
            if off is not None:
                warnings.warn(f"gains file {display_path(path)} ({spec}): {off}",
                              GainsConditionsWarning, stacklevel=2)
            elif rec is None and not dep.ideal:
                warnings.warn(f"gains file {display_path(path)} ({spec}) records no conditions "
                              f"it was tuned under; judged under {_describe(dep)}",
                              GainsConditionsWarning, stacklevel=2)
        entries.append(Entry(spec, ctrl, "sampled", description=f"{what}, sampled",
                             gains_file=None if path is None else display_path(path)))
        if continuous_reference:
            ref = classical_policy(spec, None, "paper", torque_limit)
            refs.append(Entry(f"{spec} (continuous)", ref, "continuous", reference=True,
                              description=("paper gains (Table 4), continuous timing"
                                           if ref.controller_kind().paper_params is not None else
                                           "the kind's hand-set default gains (the paper "
                                           "gives none), continuous timing")))
    labels = [e.label for e in entries]
    if len(set(labels)) != len(labels):
        raise ValueError(f"policies must be distinct, got {labels}")
    return entries + refs, float(control_dt)


def _policy_record(policy: Policy) -> dict[str, Any]:
    """Record what an entry's policy is.

    A classical one's parameters, a learned one's file, precision and record (without its
    normalisation statistics).
    """
    if hasattr(policy, "params"):
        return {"params": policy.params.to_dict()}
    learned = cast("LearnedPolicy", policy)  # `resolve`: the entries without params are learned
    return {"file": display_path(learned.path) if learned.path else None,
            "precision": learned.precision,
            "meta": {k: v for k, v in learned.meta.items() if k not in ("normalize",)}}


def run_entry(entry: Entry, scenario: str, control_dt: float, torque_limit: float,
              series: bool = False, deployment=None):
    """Evaluate one entry on one scenario.

    Every entry runs through `fohflc_gym.evaluate.evaluate`, the one episode runner: a
    classical one in its timing, a learned one (any ``predict`` policy) as one episode of
    ``TwoLinkArm-v0`` reset with the deployment's ``noise_seed``, which draws the noise the
    sampled evaluator draws. ``deployment`` (a `fohflc_gym.deployment.Deployment`, None:
    ideal) applies to the sampled entries; continuous references stay ideal.

    Parameters
    ----------
    entry : Entry
        The entry.
    scenario : str
        The scenario's name.
    control_dt : float
        The env step [s] (for a continuous entry, the series' sample period).
    torque_limit : float
        The torque clip [N m].
    series : bool, default False
        Return the episode's time series too.
    deployment : Deployment, optional
        Sensor and actuator conditions of a sampled entry (None: ideal).

    Returns
    -------
    row : dict of str to Any
        The result row, `fohflc_gym.evaluate.EvalResult.row`.
    episode : Episode or None
        The time series if ``series``, else None.
    """
    from fohflc_gym.deployment import Deployment
    from fohflc_gym.episode import Episode
    from fohflc_gym.evaluate import evaluate

    dep = Deployment.coerce(deployment)
    ep: Episode | None = None
    if entry.timing == "sampled":
        res = evaluate(entry.policy, scenario, timing="sampled", control_dt=control_dt,
                       torque_limit=torque_limit, return_series=series, deployment=dep)
    else:
        res = evaluate(entry.policy, scenario, timing="continuous", torque_limit=torque_limit,
                       return_series=series, series_dt=control_dt if series else None)
    if series:
        ep = res.episode if res.episode is not None else Episode.from_result(res, scenario)
    return res.row(scenario), ep


def _fmt(v: Any) -> str:
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def _slug(label: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", label).strip("_")


def write_table(rows: list[dict[str, Any]], path_stem: Path, title: str) -> None:
    """Write the per-policy table as CSV and Markdown (same columns for every policy).

    Parameters
    ----------
    rows : list of dict of str to Any
        One result row per scenario.
    path_stem : Path
        The files' path without suffix (``.csv`` and ``.md`` are written).
    title : str
        The Markdown table's heading.
    """
    with open(path_stem.with_suffix(".csv"), "w", newline="") as fh:
        # rows carry every field of the one row type; the table shows its columns
        w = csv.DictWriter(fh, fieldnames=COLUMNS, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)
    head = ["scenario", "IAE1 [rad s]", "IAE2 [rad s]", "COF", "peak tau1 [N m]",
            "peak tau2 [N m]", "diverged"]
    lines = [f"### {title}", "", "| " + " | ".join(head) + " |",
             "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(_fmt(r[c]) for c in COLUMNS) + " |" for r in rows]
    path_stem.with_suffix(".md").write_text("\n".join(lines) + "\n")


def comparison(entries: list[Entry], scenarios: list[str]) -> dict[str, Any]:
    """Compare the entries' COFs per scenario.

    The winner of a scenario is the lowest COF among the non-reference entries; a diverged
    run never wins.

    Parameters
    ----------
    entries : list of Entry
        The evaluated entries (rows filled, in the order of ``scenarios``).
    scenarios : list of str
        The scenario names.

    Returns
    -------
    dict of str to Any
        ``{"rows": [{"scenario", <label>: COF, ..., "winner"}], "wins": {label: n}}``; wins
        are counted only when more than one entry competes.
    """
    competing = [e for e in entries if not e.reference]
    rows, wins = [], {e.label: 0 for e in competing}
    for i, sc in enumerate(scenarios):
        cofs = {e.label: e.rows[i]["cof"] for e in entries}
        ok = [e for e in competing if not e.rows[i]["diverged"]]
        winner = min(ok, key=lambda e: e.rows[i]["cof"]).label if ok else None
        if winner is not None and len(competing) > 1:
            wins[winner] += 1
        rows.append({"scenario": sc, **cofs, "winner": winner})
    return {"rows": rows, "wins": wins}


def write_comparison(cmp: dict[str, Any], entries: list[Entry], out: Path,
                     control_dt: float, notes: list[str] | tuple[str, ...] = ()) -> None:
    """Write ``comparison.csv`` and ``comparison.md`` (bold winners, wins, the columns).

    Parameters
    ----------
    cmp : dict of str to Any
        What `comparison` returns.
    entries : list of Entry
        The entries, in column order.
    out : Path
        The output folder.
    control_dt : float
        The common env step [s], for the heading.
    notes : list of str or tuple of str, default ()
        Paragraphs appended to the Markdown.
    """
    labels = [e.label for e in entries]
    with open(out / "comparison.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=["scenario", *labels, "winner"])
        w.writeheader()
        w.writerows(cmp["rows"])
    lines = [f"### COF per scenario (control_dt = {control_dt:g} s; lower is better; "
             "bold = winner)", "",
             "| scenario | " + " | ".join(labels) + " |", "|" + "---|" * (len(labels) + 1)]
    for r in cmp["rows"]:
        cells = []
        for e in entries:
            s = _fmt(r[e.label])
            cells.append(f"**{s}**" if r["winner"] == e.label else s)
        lines.append(f"| {r['scenario']} | " + " | ".join(cells) + " |")
    wins = [str(cmp["wins"][e.label]) if not e.reference else "–" for e in entries]
    lines.append("| **wins** | " + " | ".join(wins) + " |")
    lines += ["", "Columns:"]
    lines += [f"- `{e.label}`: {e.description}" + (" (reference, not competing)"
                                                    if e.reference else "") for e in entries]
    if notes:
        lines += ["", *notes]
    (out / "comparison.md").write_text("\n".join(lines) + "\n")


def _describe(dep) -> str:
    """Describe the non-ideal conditions of a Deployment in words, with units."""
    parts = []
    if dep.encoder_resolution:
        parts.append(f"encoder {dep.encoder_resolution:.3g} rad")
    if dep.noisy:
        parts.append(f"noise ({dep.sensor_noise[0]:g} rad, {dep.sensor_noise[1]:g} rad/s), "
                     f"seed {dep.noise_seed}")
    if dep.delay:
        parts.append(f"delay {dep.delay:g} s")
    if np.isfinite(dep.torque_rate_limit):
        parts.append(f"slew {dep.torque_rate_limit:g} N m/s")
    return ", ".join(parts)


@dataclass
class EvaluationReport:
    """What `evaluate_policies` computed and wrote.

    Attributes
    ----------
    entries : list of Entry
        The compared entries, with their per-scenario rows.
    scenarios : list of str
        Scenario names in order.
    control_dt : float
        The common env step [s].
    comparison : dict of str to Any
        ``{"rows": [...], "wins": {label: n}}``.
    out : Path
        The output folder.
    """

    entries: list[Entry]
    scenarios: list[str]
    control_dt: float
    comparison: dict[str, Any]
    out: Path

    def table(self, label: str) -> list[dict[str, Any]]:
        """Return the rows of the entry labelled ``label``.

        Parameters
        ----------
        label : str
            The entry's label.

        Returns
        -------
        list of dict of str to Any
            Its result rows, one per scenario.
        """
        return next(e.rows for e in self.entries if e.label == label)


def evaluate_policies(policies: list[str], scenarios: str | list[str] = "all",
                      out: str | Path = "runs/evaluate", control_dt: float | None = None,
                      gains: str = "tuned", gains_files: list[str] | tuple[str, ...] = (),
                      continuous_reference: bool = True, plots: str = "nominal",
                      torque_limit: float = DEFAULT_TORQUE_LIMIT,
                      progress: bool = True, precision: str = "float64",
                      trust_pickle: bool = False,
                      labels: list[str] | tuple[str, ...] | None = None,
                      overwrite: bool = False, deployment=None,
                      trust_edited_record: bool = False) -> EvaluationReport:
    """Evaluate policies on scenarios and write tables, a comparison and plots (module docstring).

    Parameters
    ----------
    policies : list of str
        ``fohflc``, ``iohflc``, ``pid``, ``sac``, ``ppo``, ``residual-sac`` or ``.zip``
        paths.
    scenarios : str or list of str, default "all"
        ``"all"`` or scenario names.
    out : str or Path, default "runs/evaluate"
        Output folder.
    control_dt : float, optional
        Common env step [s] (default: the learned policies', else 0.01).
    gains : str, default "tuned"
        Classical gains, ``"tuned"`` or ``"paper"``.
    gains_files : list of str or tuple of str, default ()
        Gains JSON files, one per kind at most, overriding ``gains``.
    continuous_reference : bool, default True
        Add the classical controllers in continuous timing.
    plots : str, default "nominal"
        ``"nominal"`` (default), ``"all"`` scenarios or ``"none"``.
    torque_limit : float, default DEFAULT_TORQUE_LIMIT
        The env's torque clip [N m].
    progress : bool, default True
        Show a progress bar.
    precision : str, default "float64"
        ``"float64"`` (default: the same COF on every CPU) or ``"torch"``.
    trust_pickle : bool, default False
        Allow model zips without a fohflc-gym record (unpickles them).
    labels : list of str or tuple of str, optional
        Column names of the learned policies, in order.
    overwrite : bool, default False
        Replace the results of an earlier evaluation in ``out``.
    deployment : str, dict or Deployment, optional
        Sensor and actuator conditions of every sampled policy: None (ideal),
        a profile name (``"industrial"``, ``"hobby"``, ``"ideal"``), a dict of
        `fohflc_gym.deployment.Deployment` fields with an optional ``"profile"`` they
        override, or a ``Deployment``; a profile's delay is counted in control periods of the
        comparison's ``control_dt``. The continuous references stay ideal.
    trust_edited_record : bool, default False
        Load model records that do not match their SHA-256 digest (edited after they were
        written), with a warning; by default they are refused (`agents.rl.record`).

    Returns
    -------
    EvaluationReport
        The entries with their rows, the scenarios, the common ``control_dt`` [s], the
        comparison and the output folder.

    Raises
    ------
    ValueError
        For an argument out of range (named), or a policy or folder that cannot be used.
    """
    if plots not in PLOTS:
        raise ValueError(f"plots must be one of {PLOTS}, got {plots!r}")
    # a finite limit: the learned policies' action bound is the env's clip
    torque_limit = check.real("torque_limit", torque_limit, low=0.0, unit="N m")
    if control_dt is not None:
        control_dt = check.real("control_dt", control_dt, low=0.0, unit="s")
    from fohflc_gym.deployment import Deployment

    if deployment is not None and not isinstance(deployment, (str, dict, Deployment)):
        raise ValueError(f"deployment must be None, a profile name, a dict or a Deployment, "
                         f"got {type(deployment).__name__}")
    # the conditions checked before any work (a profile's delay is fixed with control_dt)
    Deployment.resolve(deployment, 1.0 if control_dt is None else control_dt)
    names = parse_scenarios(scenarios)
    policies = list(policies)
    cols = labels_of(policies, labels, continuous_reference)
    files = ["evaluation.json", "comparison.csv", "comparison.md", "intervals.md"]
    files += [f"{_slug(c)}{ext}" for c in cols for ext in (".csv", ".md")]
    files += [f"plots/{sc}.png" for sc in names
              if plots == "all" or (plots == "nominal" and sc == "nominal")]
    for spec in policies:  # a missing file or a folder: refused before the output folder
        check_policy_spec(spec)
    out = prepare_out(out, files, overwrite)
    entries, control_dt = resolve(policies, control_dt, gains, list(gains_files),
                                  continuous_reference, torque_limit, precision, trust_pickle,
                                  labels, trust_edited_record=trust_edited_record,
                                  deployment=deployment)
    dep = Deployment.resolve(deployment, control_dt)
    dep.delay_samples(control_dt)  # a delay of whole control periods, before any work
    profile = dep.profile
    if not dep.ideal:
        for e in entries:
            if e.reference:
                e.description += " (ideal sensing: conditions need samples)"
    (out / "plots").mkdir(parents=True, exist_ok=True)
    from tqdm.auto import tqdm

    from fohflc_gym.plots import plot_episodes

    t0 = time.perf_counter()
    bar = tqdm(total=len(names) * len(entries), desc="evaluate", disable=not progress,
               mininterval=1.0)
    for sc in names:
        want_plot = plots == "all" or (plots == "nominal" and sc == "nominal")
        episodes = {}
        for e in entries:
            row, ep = run_entry(e, sc, control_dt, torque_limit,
                                series=want_plot and not e.reference,
                                deployment=None if e.reference else dep)
            e.rows.append(row)
            if ep is not None:
                episodes[e.label] = ep
            bar.update()
        if episodes:
            plot_episodes(episodes, out / "plots" / f"{sc}.png",
                          get_scenario(sc).plant_params(),
                          title=f"{sc}, control_dt = {control_dt:g} s")
    bar.close()
    wall = time.perf_counter() - t0
    for e in entries:
        write_table(e.rows, out / _slug(e.label), f"{e.label}: {e.description}")
    cmp = comparison(entries, names)
    from agents.rl.intervals import intervals_markdown, seed_intervals  # numpy and scipy only

    iv = seed_intervals(entries, names)
    notes = [f"- `{u['label']}` ({u['kind']}) is not pooled with the other models of its kind "
             f"as a training seed: {u['reason']}; its column stands on its own."
             for u in iv["unpooled"]]
    conds = [] if dep.ideal else [
        f"Deployment conditions of every sampled column"
        f"{f' (profile {profile})' if profile else ''}: {_describe(dep)}.", ""]
    write_comparison(cmp, entries, out, control_dt,
                     conds + (["Models of one kind are pooled as seeds (intervals.md) only when "
                               "they share algorithm, hyperparameters and budget:", *notes]
                              if notes else []))
    if iv["groups"]:
        (out / "intervals.md").write_text(intervals_markdown(iv))
    elif (out / "intervals.md").exists():  # only reachable with overwrite: a stale table
        (out / "intervals.md").unlink()
    conditions = {"control_dt": control_dt, "torque_limit": torque_limit,
                  "precision": precision, "reset_seed": dep.noise_seed, "gains": gains,
                  "scenarios": names, "sim_dt": "env default", "deployment": dep.to_dict(),
                  "profile": profile}
    record = {
        "command": "evaluate", "control_dt": control_dt, "torque_limit": torque_limit,
        "precision": precision, "deployment": dep.to_dict(), "profile": profile,
        "gains": gains, "gains_files": list(gains_files), "scenarios": names,
        "policies": [{"label": e.label, "timing": e.timing, "reference": e.reference,
                      "description": e.description, "rows": e.rows,
                      **({"gains_file": e.gains_file} if e.gains_file else {}),
                      **_policy_record(e.policy)}
                     for e in entries],
        "comparison": cmp, "intervals": iv if iv["groups"] else None,
        "pooling": {"groups": {k: g["members"] for k, g in iv["groups"].items()},
                    "unpooled": iv["unpooled"]},
        "wall_time_s": round(wall, 2),
        "provenance": provenance(conditions),
    }
    write_json(out / "evaluation.json", record)
    return EvaluationReport(entries, names, control_dt, cmp, out)
