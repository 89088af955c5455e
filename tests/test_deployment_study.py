"""`fohflc study deployment` end to end on a tiny configuration: outputs, resume, refusals."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from fohflc.cli import main  # noqa: E402

ARGS = ["study", "deployment", "--budget", "27", "--seeds", "2", "--periods", "1e-3", "1e-2",
        "--scenarios", "nominal", "dist-link2", "--duration", "0.05", "--reps", "500", "--quiet"]


def test_study_end_to_end(tmp_path, capsys):
    out = tmp_path / "dep"
    assert main([*ARGS, "--out", str(out)]) == 0
    study = json.loads((out / "study.json").read_text())
    s = study["summary"]
    assert set(s) == {"continuous", "0.001", "0.01"}
    from fohflc.studies.toolkit import CONTROLLERS, baselines

    classical = set(CONTROLLERS)  # the documented default of --kinds
    assert set(s["0.01"]["controllers"]) == classical | {"nmpc", "fohflc (GL)", "sac", "ppo",
                                                         "residual-sac"}
    assert set(s["0.001"]["controllers"]) == classical | {"nmpc", "fohflc (GL)"}
    assert set(s["continuous"]["controllers"]) == classical
    assert s["continuous"]["fohflc_vs_best_baseline"]["baseline"] in baselines()[:-1]
    assert s["0.01"]["fohflc_vs_best_baseline"]["baseline"] in baselines()
    for e in s.values():
        assert e["winner"] in classical | {"nmpc"}
        for c in e["controllers"].values():
            p, lo, hi = c["nominal_iqm"]
            assert lo <= p <= hi and len(c["nominal_values"]) == 2
    cell = json.loads((out / "cells" / "pid-0.001-seed1.json").read_text())
    assert cell["config"]["deployment"]["delay"] == 1e-3  # one control period
    assert cell["config"]["deployment"]["noise_seed"] == 1 and cell["tune"]["nfev"] == 27
    assert [r["scenario"] for r in cell["rows"]] == ["nominal", "dist-link2"]
    md = (out / "report.md").read_text()
    assert "## Who wins at each period" in md and "Table 4 analogue" in md
    assert "## NMPC solve times" in md and "## FOHFLC against the best baseline" in md
    # every sampled cell's conditioning, saved beside it; continuous cells are not measured
    c = s["0.001"]["controllers"]["pid"]
    assert len(c["conditioning_per_seed"]) == 2 and c["conditioning"] >= 0
    assert s["continuous"]["controllers"]["pid"]["conditioning"] is None
    cond = json.loads((out / "cells" / "pid-0.001-seed1.cond.json").read_text())
    assert len(cond["cofs"]) == 8 and cond["cofs"][0] == cell["rows"][0]["cof"]
    assert "Conditioning: the spread" in md
    # the learned entries' too: their network weights moved by 0..7 ulp, on the nominal scenario
    lc = s["0.01"]["controllers"]["ppo"]
    assert len(lc["conditioning_per_seed"]) == 2 and lc["conditioning"] >= 0
    lcond = json.loads((out / "cells" / "ppo-0.01-noise1.cond.json").read_text())
    lcell = json.loads((out / "cells" / "ppo-0.01-noise1.json").read_text())
    assert len(lcond["cofs"]) == 8 and lcond["cofs"][0] == lcell["rows"][0]["cof"]
    assert s["0.01"]["controllers"]["nmpc"]["conditioning"] is None  # not measured
    # and the report's note says which of them this run measured
    assert "the learned policies' over their float64 network weights" in md
    assert "NMPC's is not measured (`--nmpc-conditioning`)" in md
    nmpc = json.loads((out / "cells" / "nmpc-0.01-noise1.json").read_text())
    assert nmpc["config"]["noise_seed"] == 1001 and len(nmpc["solve_time"]) == 2
    assert all(t["n"] == 5 and t["failures"] == 0 for t in nmpc["solve_time"])  # 0.05 s / 10 ms
    assert (out / "cof_vs_period.png").stat().st_size > 10_000
    # (3 timings x 5 kinds + nmpc at 2 periods) x 2 seeds x 2 scenarios
    assert len((out / "cof.csv").read_text().splitlines()) == 1 + (3 * 5 + 2) * 2 * 2
    # a second run refuses, a resumed one reuses every cell and gives the same summary
    capsys.readouterr()
    assert main([*ARGS, "--out", str(out)]) == 2
    assert "pass --resume" in capsys.readouterr().err
    assert main([*ARGS, "--out", str(out), "--resume"]) == 0
    assert json.loads((out / "study.json").read_text())["summary"] == s
    # an edited cell is caught by its re-evaluation
    cell["rows"][0]["cof"] *= 0.5
    (out / "cells" / "pid-0.001-seed1.json").write_text(json.dumps(cell))
    assert main([*ARGS, "--out", str(out), "--resume"]) == 2
    assert "does not match a re-evaluation" in capsys.readouterr().err
    # another configuration is refused, not mixed in
    assert main([*ARGS, "--out", str(out), "--resume", "--profile", "hobby"]) == 2
    assert "another configuration" in capsys.readouterr().err


@pytest.mark.parametrize("extra,match", [
    (["--budget", "10"], "--budget must be quick (500), paper (5025) or an integer >= 25"),
    (["--periods", "1e-3", "--budget", "30"], "include it in --periods or pass --no-rl"),
    (["--periods", "1.5e-4", "--no-rl"], "control_dt must be a whole multiple"),
    (["--scenarios", "moon"], "--scenarios: scenario must be a Scenario or one of"),
])
def test_bad_options_fail_before_any_work(tmp_path, capsys, extra, match):
    out = tmp_path / "bad"
    assert main(["study", "deployment", "--quiet", "--out", str(out), *extra]) == 2
    assert match in capsys.readouterr().err
    assert not (out / "cells").exists()


def test_an_ideal_profile_study_resumes(tmp_path):
    """Its slew limit is inf, written to the cells as "inf": the check on reuse must compare
    like with like (it refused every cell as "from another configuration")."""
    args = ["study", "deployment", "--budget", "25", "--seeds", "1", "--periods", "1e-3",
            "--scenarios", "nominal", "--duration", "0.03", "--reps", "100", "--quiet",
            "--no-rl", "--no-nmpc", "--profile", "ideal", "--out", str(tmp_path / "ideal")]
    assert main(args) == 0
    assert main([*args, "--resume"]) == 0


def test_ulp_perturbation_and_the_conditioning_rule():
    import numpy as np

    from fohflc.studies.deployment import _stressed, ulp_perturbed

    x = np.array([1.0, 300.0, 0.5])
    y = ulp_perturbed(x, 3)
    assert y[0] == np.nextafter(np.nextafter(np.nextafter(1.0, 2), 2), 2)
    assert y[1] < 300.0 and 300.0 - y[1] == 3 * np.spacing(np.nextafter(300.0, 0))
    assert np.array_equal(ulp_perturbed(x, 0), x)
    cofs = np.array([[1.0, 2.0], [3.0, 4.0]])
    up = _stressed(cofs, {"conditioning_per_seed": [0.1, 2.5]}, 1.0)
    down = _stressed(cofs, {"conditioning_per_seed": [0.1, 2.5]}, -1.0)
    np.testing.assert_allclose(up, [[1.1, 2.2], [10.5, 14.0]])
    np.testing.assert_allclose(down, [[0.9, 1.8], [0.0, 0.0]])  # never below 0
    assert _stressed(cofs, {"conditioning_per_seed": None}, 1.0) is cofs


def test_learned_policies_effort_and_variation_come_from_the_env(tmp_path):
    """The study reads them from the env's info; the numbers are those it recomputed from the
    episode's torques before (sum tau^2 * control_dt, sum |diff tau|) to 1e-12."""
    import gymnasium as gym
    import numpy as np

    from agents.rl.config import ENV_ID
    from agents.rl.policies import load_learned
    from fohflc.studies import deployment as D
    from fohflc_gym.episode import rollout

    cfg = {"profile": "industrial", "duration": 0.3, "scenarios": ["nominal", "dist-link2"]}
    (tmp_path / "cells").mkdir()
    rec = D.run_learned("sac", 0, cfg, tmp_path)
    dep = D.deployment_for("industrial", D.LEARNED_DT, D.EVAL_NOISE_OFFSET)
    pol = load_learned("sac")
    for row, name in zip(rec["rows"], cfg["scenarios"], strict=True):
        env = gym.make(ENV_ID, scenario=D._scenario(name, 0.3), control_dt=D.LEARNED_DT,
                       torque_rate_limit=dep.torque_rate_limit,
                       encoder_resolution=dep.encoder_resolution,
                       sensor_noise=dep.sensor_noise, delay=dep.delay)
        ep = rollout(pol, env, seed=dep.noise_seed)
        assert not ep.diverged
        tau = ep.tau[:-1]
        assert row["effort"] == ep.info["effort"]
        assert row["torque_variation"] == ep.info["torque_variation"]
        np.testing.assert_allclose(row["effort"], np.sum(tau ** 2) * D.LEARNED_DT, rtol=1e-12)
        np.testing.assert_allclose(row["torque_variation"],
                                   np.abs(np.diff(np.vstack([np.zeros(2), tau]), axis=0)).sum(),
                                   rtol=1e-12)


def test_the_robust_variant_tunes_on_the_design_set_and_judges_on_the_others(tmp_path, capsys):
    """``--objective scenarios-mean``: each sampled cell minimises the mean COF over the design
    set (the heaviest and lightest constant payload and a disturbance), is evaluated on the
    scenarios outside it, has no continuous cells, and a nominal cell's config is unchanged."""
    from fohflc.studies.toolkit import design_scenario
    from fohflc_gym.deployment import Deployment
    from fohflc_gym.evaluate import evaluate_batch

    out = tmp_path / "robust"
    args = ["study", "deployment", "--budget", "25", "--seeds", "1", "--periods", "1e-2",
            "--scenarios", "nominal", "dist-both", "m1+5%", "--duration", "0.05", "--reps",
            "100", "--quiet", "--no-rl", "--no-nmpc", "--objective", "scenarios-mean",
            "--out", str(out)]
    assert main(args) == 0
    study = json.loads((out / "study.json").read_text())
    assert set(study["summary"]) == {"0.01"}  # no continuous cells
    cell = json.loads((out / "cells" / "pid-0.01-seed0.json").read_text())
    cfg = cell["config"]
    assert cfg["objective"] == "scenarios-mean"
    assert cfg["design_scenarios"] == ["payload-heaviest", "payload-lightest", "dist-both"]
    assert [r["scenario"] for r in cell["rows"]] == ["nominal", "m1+5%"]  # dist-both designed on
    # the tuning value is the mean of the design set's COFs at the tuned gains (noise seed 0)
    heavy = design_scenario("payload-heaviest")
    assert heavy.payload.values == (0.56699,) and design_scenario("payload-lightest").payload \
        .values == (0.14174,)
    x = np.array(cell["tune"]["x"])[None, :]
    cofs = [evaluate_batch("pid", x, design_scenario(n).replace(duration=0.05), "sampled", 1e-2,
                           torque_limit=20.0,
                           deployment=Deployment.from_profile("industrial", 1e-2, 0)).cof[0]
            for n in cfg["design_scenarios"]]
    assert cell["tune"]["fun"] == pytest.approx(np.mean(cofs), rel=1e-12)
    assert "Tuned robustly" in (out / "report.md").read_text()
    assert main([*args, "--resume"]) == 0
    # the nominal variant's cells do not name an objective (committed runs stay valid)
    nominal = tmp_path / "nominal"
    assert main([*args[:-4], "--out", str(nominal)]) == 0
    assert "objective" not in json.loads(
        (nominal / "cells" / "pid-0.01-seed0.json").read_text())["config"]
    capsys.readouterr()
    assert main([*args[:-2], "--design-scenarios", "moon", "--out", str(tmp_path / "x")]) == 2
    assert "--design-scenarios takes distinct names" in capsys.readouterr().err
    assert main([*args[:-4], "--design-scenarios", "dist-both", "--out",
                 str(tmp_path / "y")]) == 2
    assert "belongs to --objective scenarios-mean" in capsys.readouterr().err


def test_learned_models_enter_as_one_entry_with_a_model_per_training_seed(tmp_path, capsys):
    """``--learned-models NAME=GLOB``: each matching zip is one training seed of the entry,
    evaluated like the shipped policies (its SHA-256 in the cell's configuration)."""
    import shutil
    from pathlib import Path

    import agents

    shipped = Path(agents.__file__).parent / "models" / "ppo.zip"
    for s in (0, 1):
        (tmp_path / f"ppo-seed{s}").mkdir()
        shutil.copy(shipped, tmp_path / f"ppo-seed{s}" / "best_model.zip")
    out = tmp_path / "dep"
    args = ["study", "deployment", "--budget", "25", "--seeds", "1", "--periods", "1e-2",
            "--scenarios", "nominal", "--duration", "0.05", "--reps", "100", "--quiet",
            "--no-nmpc", "--out", str(out)]
    spec = f"ppo-industrial={tmp_path}/ppo-seed*/best_model.zip"
    assert main([*args, "--learned-models", spec]) == 0
    study = json.loads((out / "study.json").read_text())
    recs = study["learned"]["ppo-industrial"]
    assert len(recs) == 2 and "ppo-industrial" in study["summary"]["0.01"]["controllers"]
    assert recs[0]["config"]["model_sha256"] == recs[1]["config"]["model_sha256"]
    # the same model with the same evaluation noise as the shipped PPO: the same rows
    assert recs[0]["rows"] == study["learned"]["ppo"][0]["rows"]
    assert recs[1]["config"]["noise_seed"] == recs[0]["config"]["noise_seed"] + 1
    # conditioned like the shipped one (the same weights, the same noise: the same COFs)
    assert recs[0]["conditioning"]["cofs"] == study["learned"]["ppo"][0]["conditioning"]["cofs"]
    capsys.readouterr()
    for bad, match in ((["--learned-models", "ppo=x.zip"], "is taken"),
                       (["--learned-models", "nothing"], "takes NAME=GLOB"),
                       (["--learned-models", f"a={tmp_path}/none*.zip"], "no .zip file matches"),
                       (["--learned-models", spec, "--no-rl"], "drop --no-rl")):
        assert main([*args[:-1], str(tmp_path / "bad"), *bad]) == 2
        assert match in capsys.readouterr().err


def test_nmpc_conditioning_is_opt_in_and_starts_from_the_cell_itself(tmp_path):
    """``--nmpc-conditioning``: NMPC's cost weights moved by 0..7 ulp on the nominal scenario;
    the unmoved run is the cell's own nominal row, bit for bit."""
    out = tmp_path / "dep"
    args = ["study", "deployment", "--budget", "25", "--seeds", "1", "--periods", "1e-2",
            "--scenarios", "nominal", "--duration", "0.05", "--reps", "100", "--quiet",
            "--no-rl", "--out", str(out)]
    assert main(args) == 0
    s = json.loads((out / "study.json").read_text())["summary"]["0.01"]
    assert s["controllers"]["nmpc"]["conditioning"] is None
    assert not (out / "cells" / "nmpc-0.01-noise0.cond.json").exists()
    assert main([*args, "--resume", "--nmpc-conditioning"]) == 0
    s = json.loads((out / "study.json").read_text())["summary"]["0.01"]
    assert s["controllers"]["nmpc"]["conditioning"] >= 0
    cond = json.loads((out / "cells" / "nmpc-0.01-noise0.cond.json").read_text())
    cell = json.loads((out / "cells" / "nmpc-0.01-noise0.json").read_text())
    assert len(cond["cofs"]) == 8 and cond["cofs"][0] == cell["rows"][0]["cof"]
    md = (out / "report.md").read_text()
    assert "NMPC's over its cost weights moved the same way" in md
    assert "the learned policies' is not measured" in md  # --no-rl: none in this run


def _committed(study):
    root = Path(__file__).resolve().parents[1] / "docs" / "results"
    for path in sorted(root.rglob("study.json")):
        rec = json.loads(path.read_text())
        if rec.get("study") == study:
            yield path.parent, rec["config"]


def test_every_committed_study_folder_still_resumes(monkeypatch):
    """The options each committed folder was made with give back its recorded configuration:
    --resume on it is not refused (the check runs on the folder, nothing is written)."""
    import argparse

    from fohflc.studies import deployment as D
    from fohflc.studies import robustness as R
    from fohflc.studies import tuner_suite as T
    from fohflc.studies.toolkit import StudyFolder

    monkeypatch.chdir(Path(__file__).resolve().parents[1])  # the records' paths: repo-relative
    checked = 0
    for out, c in _committed("deployment"):
        robust = c.get("objective", "nominal") != "nominal"
        # one glob per learned entry: its models differ in the training seed alone
        models = [f"{n}={m[0].replace('seed0', 'seed*')}"
                  for n, m in c.get("learned_models", {}).items()]
        ns = argparse.Namespace(
            budget=c["budget"], profile=c["profile"], periods=c["periods"],
            seeds=len(c["seeds"]), scenarios=c["scenarios"] if robust else ["all"],
            duration=c["duration"], reps=c["reps"], no_rl=D.LEARNED_DT not in c["periods"],
            learned_models=models or None, objective=c.get("objective", "nominal"),
            design_scenarios=c.get("design_scenarios"))
        cfg, _ = D.check_args(ns)
        StudyFolder(out, "deployment", D.OUT_FILES, ("cells", "tuning"), resume=True,
                    config=cfg, keys=[*cfg, *D.OPTIONAL_FIELDS],
                    extendable=D.EXTENDABLE).check()
        checked += 1
    for out, c in _committed("robustness"):
        ns = argparse.Namespace(
            budget=c["budget"], seeds=len(c["seeds"]), timing=c["timing"],
            control_dt=c["control_dt"], kinds=c["kinds"], sweeps=c["sweeps"],
            duration=c["duration"], reps=c["reps"], no_rl=not c["learned"],
            no_nmpc=not c["nmpc"])
        if c.get("designs_from"):  # a fair study's designs: budget, seeds, duration are its
            ns = argparse.Namespace(**{**vars(ns), "budget": None, "seeds": None,
                                       "duration": None, "designs_from": c["designs_from"],
                                       "activity_budget": c["activity_budget"]})
        StudyFolder(out, "robustness", R.OUT_FILES, resume=True, config=R.check_args(ns),
                    extendable=R.EXTENDABLE).check()
        checked += 1
    import tuners

    for out, c in _committed("tuner-suite"):
        names = [t for t in c["tuners"] if t in tuners.available()]
        ns = argparse.Namespace(budget=c["budget"], seeds=len(c["seeds"]), tuners=names,
                                problems=c["problems"], duration=c["duration"])
        StudyFolder(out, "tuner-suite", T.OUT_FILES, resume=True, config=T._check(ns),
                    extendable=T.EXTENDABLE, shared=True).check()
        checked += 1
    assert checked >= 10


@pytest.mark.slow
def test_cells_on_a_local_dask_cluster_give_the_in_process_study(tmp_path):
    """`--executor dask-local:2`: whole cells on two worker processes, finishing in any
    order, each writing its own record into the folder; the cells, the summary and the report
    are those of the in-process run (wall times apart)."""
    pytest.importorskip("distributed")
    base = ["study", "deployment", "--budget", "25", "--seeds", "2", "--periods", "1e-3",
            "--scenarios", "nominal", "dist-link2", "--duration", "0.03", "--reps", "100",
            "--quiet", "--no-rl", "--no-nmpc"]
    assert main([*base, "--out", str(tmp_path / "inline")]) == 0
    assert main([*base, "--executor", "dask-local:2", "--out", str(tmp_path / "dask")]) == 0

    def cells(folder):
        out = {}
        for f in sorted((folder / "cells").glob("*.json")):
            rec = json.loads(f.read_text())
            rec.get("tune", {}).pop("wall_s", None)
            out[f.name] = rec
        return out

    inline, dask = cells(tmp_path / "inline"), cells(tmp_path / "dask")
    assert inline and inline == dask
    a = json.loads((tmp_path / "inline" / "study.json").read_text())
    b = json.loads((tmp_path / "dask" / "study.json").read_text())
    assert a["summary"] == b["summary"]
    assert (tmp_path / "inline" / "report.md").read_text() == \
        (tmp_path / "dask" / "report.md").read_text()
    # and a resume on the cluster reuses every cell (they are verified, not re-tuned)
    assert main([*base, "--executor", "dask-local:2", "--resume",
                 "--out", str(tmp_path / "dask")]) == 0
    assert cells(tmp_path / "dask") == dask
