"""``fohflc tune --objective nominal|scenarios-mean|scenarios-worst`` (issue 18): the robust
``ScenarioSetObjective`` from the command line, recorded in tune.json and gains.json."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from fohflc.cli import main
from fohflc_gym.deployment import Deployment
from fohflc_gym.objective import ControllerObjective, ScenarioSetObjective
from fohflc_gym.scenarios import SCENARIOS, get_scenario

DURATION, CDT, NOISE = 0.05, 1e-3, (1e-3, 1e-2)
BASE = ["tune", "--controller", "pid", "--tuner", "random", "--budget", "30", "--duration",
        str(DURATION), "--timing", "sampled", "--control-dt", str(CDT), "--sensor-noise",
        str(NOISE[0]), str(NOISE[1]), "--quiet"]


def _short(names):
    return [get_scenario(n).replace(duration=DURATION) for n in names]


@pytest.mark.parametrize("objective, aggregate, design, seeds", [
    ("nominal", None, None, None),
    ("scenarios-mean", "mean", ["nominal", "dist-both", "m2+5%"], 2),
    ("scenarios-worst", "max", ["nominal", "dist-both", "m2+5%"], 2),
    ("scenarios-mean", "mean", None, None),  # the defaults: all 16, one noise seed
])
def test_each_objective_from_the_command_line(tmp_path, objective, aggregate, design, seeds):
    out = tmp_path / "run"
    extra = []
    if objective != "nominal":
        extra = ["--objective", objective]
        if design:
            extra += ["--design-scenarios", *design]
        if seeds:
            extra += ["--noise-seeds", str(seeds), "--noise-seed", "3"]
    assert main([*BASE, *extra, "--out", str(out)]) == 0
    tune = json.loads((out / "tune.json").read_text())
    gains = json.loads((out / "gains.json").read_text())
    x = np.asarray(tune["result"]["x"])[None, :]
    dep = Deployment(sensor_noise=NOISE)
    kw = dict(timing="sampled", control_dt=CDT, torque_limit=20.0)
    assert tune["config"]["objective"] == objective
    assert gains["config"]["objective"]["objective"] == objective
    if objective == "nominal":
        direct = ControllerObjective("pid", _short(["nominal"])[0], deployment=dep, **kw)(x)
        assert tune["config"]["early_stop"] is True
        assert "design_scenarios" not in tune["config"]
    else:
        names = design or list(SCENARIOS)
        noise_seeds = list(range(3, 3 + seeds)) if seeds else [0]
        for rec in (tune["config"], gains["config"]["objective"], tune["objective"],
                    tune["provenance"]["conditions"]):
            assert rec["design_scenarios"] == names
            assert rec["noise_seeds"] == noise_seeds
            assert rec["aggregate"] == aggregate
        assert tune["config"]["early_stop"] is False  # no bounds for a robust objective
        assert gains["config"]["early_stop"] is False
        assert tune["result"]["n_bound"] == 0
        assert gains["config"]["deployment"]["noise_seed"] == noise_seeds
        f = ScenarioSetObjective("pid", scenarios=_short(names), aggregate=aggregate,
                                 noise_seeds=noise_seeds, deployment=dep, **kw)
        direct = f(x)
        parts = tune["objective"]["parts"]
        assert [(p["scenario"], p["noise_seed"]) for p in parts] == [
            (n, s) for n in names for s in noise_seeds]
        values = [p["value"] for p in parts]
        agg = np.mean(values) if aggregate == "mean" else np.max(values)
        assert agg == pytest.approx(tune["best"]["cof"], rel=1e-12)
    assert tune["best"]["cof"] == pytest.approx(float(direct[0]), rel=1e-12)
    assert gains["cof"] == tune["best"]["cof"] == tune["result"]["fun"]


@pytest.mark.parametrize("extra, match", [
    (["--objective", "scenarios-median"], "--objective"),
    (["--objective", "scenarios-mean", "--noise-seeds", "0"],
     r"--noise-seeds must be an integer >= 1"),
    (["--design-scenarios", "nominal", "dist-both"], r"--design-scenarios belongs to --objective"),
    (["--noise-seeds", "2"], r"--noise-seeds belongs to --objective"),
    (["--objective", "scenarios-worst", "--design-scenarios", "nominal", "bogus"],
     r"--design-scenarios takes names among"),
    (["--objective", "scenarios-worst", "--design-scenarios", "nominal", "nominal"],
     r"--design-scenarios lists a scenario twice"),
    (["--objective", "scenarios-mean", "--scenario", "dist-both"],
     r"--scenario is the nominal objective's"),
])
def test_bad_objective_input_names_the_flag(tmp_path, capsys, extra, match):
    out = tmp_path / "run"
    try:
        rc = main([*BASE, *extra, "--out", str(out)])
    except SystemExit as exc:  # argparse's own refusal (an unknown choice)
        rc = exc.code
    assert rc == 2
    assert re.search(match, capsys.readouterr().err)
    assert not out.exists()  # refused before any work


def test_noise_seeds_need_noise(tmp_path, capsys):
    out = tmp_path / "run"
    i = BASE.index("--sensor-noise")
    argv = BASE[:i] + BASE[i + 3:]
    assert main([*argv, "--objective", "scenarios-mean", "--noise-seeds", "3", "--out",
                 str(out)]) == 2
    assert "--noise-seeds 3 needs sensor noise" in capsys.readouterr().err
    assert not out.exists()
