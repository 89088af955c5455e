"""Studies: one-off numerical investigations, each runnable as ``fohflc study <name>`` and as
``python -m fohflc.studies.<module>``.

- `fohflc.studies.assumptions` (``fohflc study assumptions``): which reading of the
  paper's open points reproduces its Table 4;
- `fohflc.studies.step_growth` (``fohflc study step-growth``): IAE against the RK4 step,
  and the step at which each controller stops being accurate or stable;
- `fohflc.studies.deployment` (``fohflc study deployment``): the three controllers
  tuned and compared at digital control periods under sensor and actuator conditions;
- `fohflc.studies.design_compare` (``fohflc study design-compare``): a robust deployment
  run against the nominal-tuned one, on the scenarios outside the robust design set;
- `fohflc.studies.fair` (``fohflc study fair``): at each period and torque activity, every
  kind tuned for COF and activity in design spaces without arbitrary faces and judged with
  seed-unit statistics;
- `fohflc.studies.fidelity` (``fohflc study fidelity``): further readings of the paper
  against its link-2 figures;
- `fohflc.studies.pareto` (``fohflc study pareto``): the COF-versus-effort front of a
  controller by a sweep of effort weights;
- `fohflc.studies.robustness` (``fohflc study robustness``): every tuned controller
  under model errors well past the paper's +-5 % (payload, link masses and inertias,
  friction, disturbance), its degradation and where it breaks;
- `fohflc.studies.score` (``fohflc study score``): the scorecard -- your controller judged
  against a committed deployment study, the others reused (checked) and not tuned again;
- `fohflc.studies.tuner_suite` (``fohflc study tuner-suite``): every tuner on four
  controller-tuning problems, fixed-target ERT, anytime ECDFs, A12/Holm/Friedman;
- `fohflc.reproduce` (``fohflc study reproduce``, also ``fohflc reproduce``): the paper's
  Tables 4-6 and figures, tuned again.
"""

from __future__ import annotations

import argparse


def studies() -> dict:
    """``fohflc study <name>`` -> the study's module (``add_arguments``, ``run``; those under
    `fohflc.studies` also ``main``, for ``python -m``).

    Imported here, not at the package's import, so that ``python -m fohflc.studies.<module>``
    does not find its module already imported.
    """
    from fohflc import reproduce
    from fohflc.studies import (
        assumptions,
        deployment,
        design_compare,
        fair,
        fidelity,
        pareto,
        robustness,
        score,
        step_growth,
        tuner_suite,
    )

    return {"assumptions": assumptions, "step-growth": step_growth, "deployment": deployment,
            "design-compare": design_compare, "fair": fair, "fidelity": fidelity,
            "pareto": pareto,
            "robustness": robustness, "score": score, "tuner-suite": tuner_suite,
            "reproduce": reproduce}


#: What each study writes, for its ``--help`` (a study module may declare its own ``WRITES``).
WRITES = {
    "assumptions": "into --out: assumptions.json (with its provenance) and "
                   "assumptions_link2.png; with --markdown FILE, the report as Markdown; "
                   "refuses to replace them without --overwrite",
    "step-growth": "with --out FILE, the results and their provenance as JSON (else prints "
                   "only); refuses to replace it without --overwrite",
    "deployment": "into --out: study.json, report.md, cof.csv, cof_vs_period.png, and the "
                  "checkpoints cells/ (every finished cell) and tuning/ (every tune), for "
                  "--resume",
    "fidelity": "with --out FILE, the results as JSON (else prints only)",
    "pareto": "into --out: front.json, front.png and the checkpoints tuning/rho-<rho>/",
    "robustness": "into --out: study.json, report.md, cof.csv, robustness.png, and the "
                  "checkpoints cells/, tuning/ and sweeps/, for --resume",
}


def writes(name: str, module) -> str:
    """The files study ``name`` writes, in words (its module's ``WRITES``, else the table)."""
    return getattr(module, "WRITES", None) or WRITES.get(name, "see its module's docstring")


def _run_study(args: argparse.Namespace) -> int:
    return studies()[args.study].run(args)


def add_subcommands(subparsers) -> None:
    """Register ``study <name>`` for every study of `studies`."""
    found = studies()
    fmt = argparse.ArgumentDefaultsHelpFormatter
    p = subparsers.add_parser("study", help="run one of the project's studies",
                              formatter_class=fmt,
                              description="Run a study: " + "; ".join(
                                  f"{n}: {m.__doc__.splitlines()[0]}" for n, m in found.items()))
    sub = p.add_subparsers(dest="study", required=True, metavar="{" + ",".join(found) + "}")
    for name, module in found.items():
        desc = module.__doc__.split("\n\n")[0].rstrip()
        s = sub.add_parser(name, help=module.__doc__.splitlines()[0], formatter_class=fmt,
                           description=f"{desc} Writes {writes(name, module)}.".replace(
                               "%", "%%"))
        module.add_arguments(s)
        s.set_defaults(func=_run_study)
