"""Gains files carry the conditions they were tuned under (``tuned_under``); ``evaluate`` and
``simulate`` say when they judge gains under others, and ``--gains tuned`` picks the file whose
kind, period and profile match, or refuses with the list of those there are."""

from __future__ import annotations

import json
import math
import warnings

import pytest

from agents.evaluation import evaluate_policies
from agents.gains import (
    MODELS_DIR,
    GainsConditionsWarning,
    conditions_mismatch,
    gains_conditions,
    profile_of,
    tuned_gains_files,
    tuned_gains_path,
    tuned_under,
)
from fohflc.cli import main
from fohflc_gym.deployment import Deployment

COMMITTED = MODELS_DIR.parents[1] / "docs" / "results"


def _same_conditions(rec, profile, dt):
    dep = {k: v for k, v in rec["deployment"].items() if k != "noise_seed"}
    want = {k: v for k, v in Deployment.from_profile(profile, dt).to_dict().items()
            if k != "noise_seed"}
    # json_safe writes an infinite slew limit as "inf"
    return {k: (float(v) if isinstance(v, str) else v) for k, v in dep.items()} == want


def test_every_shipped_and_committed_gains_file_records_the_truth():
    files = dict(tuned_gains_files())
    shipped = [p for p in files if p.parent == MODELS_DIR]
    committed = [p for p in files if p.parent != MODELS_DIR]
    assert len(shipped) >= 5 and len(committed) >= 7
    for path, rec in files.items():
        data = json.loads(path.read_text())
        assert rec is not None and rec == data["tuned_under"], path
        assert rec["timing"] == "sampled" and rec["torque_limit"] == 20.0, path
        if path in shipped:  # agents.rl.tuning's own record of the run
            assert rec["profile"] == "ideal" and rec["control_dt"] == data["config"]["control_dt"]
            assert data["config"]["timing"] == "sampled"
            assert data["config"]["torque_limit"] == rec["torque_limit"]
        elif "provenance" in data:  # fohflc tune's provenance of the run
            c = data["provenance"]["conditions"]
            assert rec["deployment"] == c["deployment"] and rec["control_dt"] == c["control_dt"]
            assert rec["profile"] == "industrial"
        else:  # the base FOHFLC of the industrial RL runs: a deployment study cell
            cell = json.loads((COMMITTED / data["source"].split(" ")[0]
                               .removeprefix("docs/results/")).read_text())["config"]
            assert rec["profile"] == cell["profile"] == "industrial"
            assert rec["deployment"] == cell["deployment"] and rec["control_dt"] == cell["period"]
        assert _same_conditions(rec, rec["profile"], rec["control_dt"]), path


def test_profile_of_names_conditions_however_given():
    dt = 0.01
    assert profile_of(None, dt) == profile_of(Deployment(), None) == "ideal"
    fields = Deployment.from_profile("industrial", dt, noise_seed=4).to_dict()
    fields["sensor_noise"] = tuple(fields["sensor_noise"])
    assert profile_of(Deployment(**fields), dt) == "industrial"  # field by field, no label
    assert profile_of(Deployment(**fields), 0.001) is None       # its delay is ten periods there
    assert profile_of(Deployment(**{**fields, "delay": 0.0}), dt) is None


def test_a_mismatch_is_named_and_the_noise_seed_is_not_one():
    ind = tuned_under("sampled", 0.01, Deployment.from_profile("industrial", 0.01, noise_seed=3))
    same = Deployment.from_profile("industrial", 0.01, noise_seed=9)
    assert conditions_mismatch(ind, "sampled", 0.01, same) is None
    off = conditions_mismatch(ind, "sampled", 0.01, None)
    assert off == ("tuned under the industrial profile, sampled at 0.01 s, torque limit 20 N m; "
                   "judged under ideal sensing, sampled at 0.01 s, torque limit 20 N m")
    assert "0.001 s" in conditions_mismatch(ind, "sampled", 0.001,
                                            Deployment.from_profile("industrial", 0.001))
    assert "torque limit 10 N m" in conditions_mismatch(ind, "sampled", 0.01, same, 10.0)
    assert conditions_mismatch(None, "sampled", 0.01, same) is None  # unknown: no verdict


def test_tuned_gains_path_matches_kind_period_and_profile():
    assert tuned_gains_path("fohflc", 0.01) == MODELS_DIR / "fohflc_tuned_dt0.01.json"
    assert tuned_gains_path("fohflc", 0.01, "industrial").name == \
        "base-fohflc-industrial-0.01.json"
    for dt in (0.01, 0.001, 0.0001):
        assert tuned_gains_path("ctc", dt, "industrial").name == f"ctc-industrial-{dt:g}.json"
    with pytest.raises(ValueError, match=r"no pid gains tuned at control_dt = 0.01 s under the "
                                         r"industrial profile .*there are: "
                                         r"agents/models/pid_tuned_dt0.01.json \(ideal sensing"):
        tuned_gains_path("pid", 0.01, "industrial")
    with pytest.raises(ValueError, match="under these conditions of your own"):
        tuned_gains_path("fohflc", 0.01, None)


def test_fohflc_tune_writes_the_record(tmp_path):
    out = tmp_path / "t"
    assert main(["tune", "--controller", "pid", "--budget", "60", "--set", "n_nests=10",
                 "--duration", "0.1", "--timing", "sampled", "--control-dt", "0.01",
                 "--profile", "industrial", "--quiet", "--out", str(out)]) == 0
    rec = json.loads((out / "gains.json").read_text())["tuned_under"]
    assert rec["profile"] == "industrial" and rec["control_dt"] == 0.01
    assert rec["timing"] == "sampled" and rec["torque_limit"] == 20.0
    assert _same_conditions(rec, "industrial", 0.01)
    assert gains_conditions(out / "gains.json") == rec


def test_gains_conditions_rebuilds_an_older_tune_file(tmp_path):
    """A gains file of ``fohflc tune`` written before the record: read from its provenance."""
    src = COMMITTED / "deployment" / "gains" / "ctc-industrial-0.001.json"
    data = json.loads(src.read_text())
    rec = data.pop("tuned_under")
    (tmp_path / "old.json").write_text(json.dumps(data))
    assert gains_conditions(tmp_path / "old.json") == rec


def test_evaluate_under_industrial_takes_the_industrial_files(tmp_path):
    with warnings.catch_warnings():
        warnings.simplefilter("error", GainsConditionsWarning)
        rep = evaluate_policies(["fohflc", "ctc"], ["nominal"], tmp_path / "e", control_dt=0.01,
                                continuous_reference=False, plots="none", progress=False,
                                deployment="industrial")
    got = {e.label: e.gains_file for e in rep.entries}
    assert got["fohflc"].endswith("docs/results/rl/industrial/base-fohflc-industrial-0.01.json")
    assert got["ctc"].endswith("docs/results/deployment/gains/ctc-industrial-0.01.json")
    cof = {e.label: e.rows[0]["cof"] for e in rep.entries}
    # the ideal-tuned shipped files score 1.82 and 9.22 here; the industrial ones near their
    # tuned COF (0.247, 0.118; another noise draw)
    assert cof["fohflc"] < 0.3 and cof["ctc"] < 0.15, cof
    record = json.loads((tmp_path / "e" / "evaluation.json").read_text())
    assert [p["gains_file"] for p in record["policies"]] == [got["fohflc"], got["ctc"]]


def test_evaluate_refuses_tuned_gains_with_no_match(tmp_path, capsys):
    rc = main(["evaluate", "--policy", "pid", "--scenarios", "nominal", "--plots", "none",
               "--no-reference", "--quiet", "--profile", "industrial",
               "--out", str(tmp_path / "e")])
    err = capsys.readouterr().err
    assert rc == 2 and "no pid gains tuned at control_dt = 0.01 s under the industrial" in err
    assert "pid_tuned_dt0.01.json (ideal sensing" in err


def test_evaluate_warns_once_when_a_gains_file_was_tuned_otherwise(tmp_path, capsys):
    shipped = str(MODELS_DIR / "pid_tuned_dt0.01.json")
    argv = ["evaluate", "--policy", "pid", "--scenarios", "nominal", "--plots", "none",
            "--no-reference", "--quiet", "--gains-file", shipped]
    assert main([*argv, "--out", str(tmp_path / "ideal")]) == 0
    assert "warning" not in capsys.readouterr().err  # the conditions it was tuned under
    assert main([*argv, "--profile", "industrial", "--out", str(tmp_path / "ind")]) == 0
    lines = [ln for ln in capsys.readouterr().err.splitlines() if "warning" in ln]
    assert len(lines) == 1 and lines[0].startswith("fohflc evaluate: warning: gains file ")
    assert "tuned under ideal sensing, sampled at 0.01 s" in lines[0]
    assert "judged under the industrial profile, sampled at 0.01 s" in lines[0]


def test_simulate_picks_and_warns(tmp_path, capsys):
    base = ["simulate", "--controller", "ctc", "--timing", "sampled", "--control-dt", "0.01",
            "--profile", "industrial"]
    assert main([*base, "--gains", "tuned", "--out", str(tmp_path / "a")]) == 0
    io = capsys.readouterr()
    assert "--gains tuned: " in io.out and "ctc-industrial-0.01.json" in io.out
    assert "warning" not in io.err
    rec = json.loads((tmp_path / "a" / "simulate.json").read_text())
    assert rec["config"]["gains_file"].endswith("ctc-industrial-0.01.json")
    assert main([*base, "--gains", str(MODELS_DIR / "ctc_tuned_dt0.01.json"),
                 "--out", str(tmp_path / "b")]) == 0
    lines = [ln for ln in capsys.readouterr().err.splitlines() if "warning" in ln]
    assert len(lines) == 1 and "judged under the industrial profile" in lines[0]
    assert math.isfinite(json.loads((tmp_path / "b" / "simulate.json").read_text())
                         ["metrics"]["cof"])


def test_agents_rl_tuning_writes_the_record(tmp_path):
    from agents.rl.tuning import tune_classical

    data = tune_classical("pid", 0.01, budget=30, out=tmp_path / "g.json")
    assert data["tuned_under"] == tuned_under("sampled", 0.01, None, 20.0)
    assert gains_conditions(tmp_path / "g.json")["profile"] == "ideal"
