"""The RL analysis: learning curves and profiles with seeds as units, the equal-steps read-off,
and the held-out evaluation of a deployment study's entries (``fohflc study score --heldout``).

The interval tests are built so that a per-episode bootstrap (episodes resampled as if
independent) would fail them: the runs differ a lot, the episodes of one run hardly at all.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

from agents.rl import curves
from fohflc_gym import stats


def _per_episode_iqm_ci(a: np.ndarray, reps: int = 2000) -> tuple[float, float]:
    """What the tests must not match: every episode resampled on its own."""
    v = a.ravel()
    rng = np.random.default_rng(0)
    b = stats.STATISTICS["iqm"](v[rng.integers(0, v.size, size=(reps, v.size))])
    return float(np.percentile(b, 2.5)), float(np.percentile(b, 97.5))


def _runs_apart(n_runs=8, n_evals=3, n_episodes=50) -> np.ndarray:
    """Runs far apart (offsets 0..1), episodes of a run within 1e-3 of each other."""
    rng = np.random.default_rng(1)
    off = np.linspace(0.0, 1.0, n_runs)[:, None, None]
    return 1.0 + off + 1e-3 * rng.standard_normal((n_runs, n_evals, n_episodes))


def test_curve_band_resamples_runs_whole_not_episodes():
    a = _runs_apart()
    band = curves.curve_band(a, reps=2000)
    width = band["high"] - band["low"]
    # eight run means spread over 1.0: the IQM over runs is uncertain by a good part of it
    assert np.all(width > 0.25)
    lo, hi = _per_episode_iqm_ci(a[:, 0, :])
    assert hi - lo < 0.1  # a per-episode bootstrap is several times narrower: it would fail
    assert np.all(band["low"] <= band["point"]) and np.all(band["point"] <= band["high"])
    # one run's episodes shuffled among its own episodes: the band does not move
    b = a.copy()
    b[0] = b[0][:, ::-1]
    np.testing.assert_array_equal(curves.curve_band(b, reps=2000)["low"], band["low"])


def test_performance_profile_band_resamples_seeds_as_units():
    # two seeds always good (COF 0.1), two always bad (1.0), 100 episodes each
    s = np.concatenate([np.full((2, 100), 0.1), np.full((2, 100), 1.0)])
    pr = curves.performance_profile(s, [0.05, 0.5, 2.0], reps=5000)
    np.testing.assert_allclose(pr["point"], [0.0, 0.5, 1.0])
    # four units: all four drawn from one side has chance 1/8, so the band is [0, 1]; pooled
    # episodes (400 of them) would give about [0.45, 0.55]
    assert pr["low"][1] == 0.0 and pr["high"][1] == 1.0
    assert pr["low"][0] == pr["high"][0] == 0.0 and pr["low"][2] == pr["high"][2] == 1.0
    # monotone in tau, band and all
    taus = curves.profile_taus(s, n=30)
    full = curves.performance_profile(s, taus, reps=500)
    for k in ("point", "low", "high"):
        assert np.all(np.diff(full[k]) >= 0)


def test_classical_budget_is_cuckoo_paper_budget_times_episode_steps():
    from fohflc.studies.toolkit import parse_budget
    from fohflc_gym.scenarios import get_scenario
    from tuners.cuckoo import CuckooSearch

    assert curves.CLASSICAL_BUDGET_STEPS == 2_010_000
    assert CuckooSearch.budget_for(100) == curves.CLASSICAL_BUDGET_EVALUATIONS
    assert parse_budget("paper") == curves.CLASSICAL_BUDGET_EVALUATIONS
    assert round(get_scenario("nominal").duration / 0.01) == curves.EPISODE_STEPS


def test_equal_steps_reads_the_last_evaluation_not_past_the_budget():
    t = np.arange(1, 81) * 50_000  # 50k .. 4M
    factor = np.array([1.0, 2.0, 3.0, 4.0, 5.0])
    cof = factor[:, None, None] * (1e6 / t)[None, :, None] * np.ones((1, 1, 3))
    r = curves.equal_steps(t, cof, reps=500)
    assert r["budget"] == 2_010_000 and r["step"] == 2_000_000 and r["reached"]
    np.testing.assert_allclose(r["per_run"], factor * 0.5)
    assert r["point"] == pytest.approx(stats.iqm(factor * 0.5))
    assert r["low"] <= r["point"] <= r["high"]
    # on an evaluation exactly at the budget, that one
    assert curves.equal_steps(np.arange(1, 401) * 10_000, cof[:, :1].repeat(400, 1),
                              reps=200)["step"] == 2_010_000
    # a curve that stops short is read at its end and says so
    short = curves.equal_steps(t[:4], cof[:, :4], reps=200)
    assert short["step"] == 200_000 and not short["reached"]
    with pytest.raises(ValueError, match="first evaluation"):
        curves.equal_steps(t, cof, steps=10_000)
    with pytest.raises(ValueError, match="steps must be a positive integer"):
        curves.read_index(t, 0)


def _write_run(folder: Path, t, cof) -> Path:
    (folder / "eval").mkdir(parents=True)
    np.savez(folder / "eval" / "evaluations.npz", timesteps=np.asarray(t),
             results=-np.asarray(cof, dtype=np.float32),
             ep_lengths=np.full(np.shape(cof), 400))
    return folder


def test_curves_cli_reads_run_folders_and_refuses_to_overwrite(tmp_path, capsys):
    t = np.arange(1, 6) * 500_000
    for s in range(3):
        _write_run(tmp_path / f"ppo-seed{s}", t, np.full((5, 2), 0.1 * (s + 1)))
    _write_run(tmp_path / "odd", t[:4], np.full((4, 2), 0.1))
    out = tmp_path / "out"
    assert curves.main([f"ppo={tmp_path}/ppo-seed*", "--reps", "200", "--out", str(out)]) == 0
    rec = json.loads((out / "curves.json").read_text())
    e = rec["entries"]["ppo"]
    assert e["n_runs"] == 3 and e["at_budget"]["step"] == 2_000_000
    np.testing.assert_allclose(e["at_budget"]["per_run"], [0.1, 0.2, 0.3], rtol=1e-6)
    assert (out / "curves.png").stat().st_size > 0
    assert "2,000,000" in (out / "curves.md").read_text()
    with pytest.raises(ValueError, match="--overwrite"):
        curves.main([f"ppo={tmp_path}/ppo-seed*", "--out", str(out)])
    with pytest.raises(ValueError, match="other steps"):
        curves.learning_curves([tmp_path / "ppo-seed0", tmp_path / "odd"])
    with pytest.raises(ValueError, match="NAME=GLOB"):
        curves.parse_runs(["ppo"])
    with pytest.raises(ValueError, match="nothing matches"):
        curves.parse_runs([f"ppo={tmp_path}/none*"])


def test_curves_name_each_entrys_evaluation_set_and_refuse_a_mixed_entry(tmp_path):
    t = np.arange(1, 4) * 50_000
    for s, v in enumerate(["heldout-noise", "heldout-noise", "family-noise"]):
        f = _write_run(tmp_path / f"run{s}", t, np.full((3, 16), 0.1))
        (f / "train.json").write_text(json.dumps({"validation": {"set": v, "episodes": []}}))
    old = _write_run(tmp_path / "old", t, np.full((3, 16), 0.1))
    (old / "train.json").write_text(json.dumps({"validation": None}))
    assert curves.evaluation_set(tmp_path / "run2" / "eval" / "evaluations.npz") == \
        "family-noise"
    assert curves.evaluation_set(old) == "nominal"
    rep = curves.curves_report({"a": [tmp_path / "run0", tmp_path / "run1"]}, reps=200)
    assert rep["a"]["evaluation_set"] == "heldout-noise"
    assert "| a | 2 | heldout-noise | 16 |" in curves.curves_markdown(rep, 100_000)
    with pytest.raises(ValueError, match="different sets"):
        curves.curves_report({"a": [tmp_path / "run0", tmp_path / "run2"]}, reps=200)


def test_entry_styles_give_the_registry_colour_to_suffixed_entries():
    from fohflc_gym.plots import controller_colors

    st = curves.entry_styles(["ppo", "ppo-industrial", "residual-sac-industrial", "pid"])
    reg = controller_colors(["ppo", "residual-sac", "pid"])
    assert st["ppo"][0] == st["ppo-industrial"][0] == reg["ppo"]
    assert st["ppo"][1] != st["ppo-industrial"][1]
    assert st["residual-sac-industrial"][0] == reg["residual-sac"] and st["pid"][0] == reg["pid"]


def test_a_predict_policy_starts_where_x0_says():
    """``evaluate`` of a policy with only ``predict`` takes ``x0`` as the compiled laws do."""
    from agents.gains import policy_from_gains
    from fohflc_gym.deployment import Deployment
    from fohflc_gym.evaluate import evaluate
    from fohflc_gym.scenarios import heldout_family

    c = heldout_family()[0]
    sc = c.scenario.replace(duration=0.3)
    pol = policy_from_gains("pid", control_dt=0.01)

    class Only:  # hides the compiled law: run through the env
        control_dt = 0.01

        def predict(self, obs, state=None, episode_start=None, deterministic=True):
            return pol.predict(obs, state, episode_start, deterministic)

        def reset(self):
            pol.reset()

    dep = Deployment.from_profile("industrial", 0.01, c.noise_seed)
    env_run = evaluate(Only(), sc, timing="sampled", deployment=dep, x0=c.x0)
    engine = evaluate(pol, sc, timing="sampled", deployment=dep, x0=c.x0)  # the compiled law
    at_rest = evaluate(Only(), sc, timing="sampled", deployment=dep)
    assert env_run.cof != at_rest.cof
    assert env_run.cof == pytest.approx(engine.cof, rel=1e-6)


# -- the held-out evaluation of a deployment study ----------------------------------------------

STUDY = ["study", "deployment", "--budget", "25", "--seeds", "2", "--periods", "1e-2",
         "--scenarios", "nominal", "dist-link2", "--duration", "0.05", "--reps", "200",
         "--kinds", "fohflc", "pd-gravity", "--no-nmpc", "--no-rl", "--quiet"]


@pytest.fixture(scope="module")
def study(tmp_path_factory) -> Path:
    from fohflc.cli import main

    out = tmp_path_factory.mktemp("heldout") / "dep"
    assert main([*STUDY, "--out", str(out)]) == 0
    return out


def _digests(folder: Path) -> dict[str, str]:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def _leaks(rows: list[dict], run_seeds=range(2)) -> list[tuple[str, int]]:
    """(scenario, noise seed) pairs of held-out rows that tuning, training, checkpoint
    validation or the judged episodes use."""
    from fohflc_gym.scenarios import (
        SCENARIOS,
        SEED_BLOCK,
        TRAINING_EVAL_NOISE_OFFSET,
        judged_pairs,
        validation_pairs,
    )

    used = judged_pairs() | set(validation_pairs("heldout-noise", 1000)) \
        | set(validation_pairs("family-noise", 1000))
    training = {TRAINING_EVAL_NOISE_OFFSET + s for s in range(SEED_BLOCK)}
    seeds = {n for _, n in used} | training  # nor their noise under another scenario
    out = []
    for r in rows:
        pair = (r["scenario"], r["noise_seed"])
        if pair in used or r["noise_seed"] < SEED_BLOCK or r["noise_seed"] in seeds \
                or r["scenario"] in SCENARIOS or not any(r["x0"]):
            out.append(pair)
    return out


def test_heldout_evaluation_uses_no_judged_or_training_pair(study, tmp_path, capsys):
    from fohflc.cli import main

    before = _digests(study)
    out = tmp_path / "held"
    assert main(["study", "score", "--study", str(study), "--heldout", "--heldout-noise-seeds",
                 "2", "--out", str(out), "--quiet"]) == 0
    assert _digests(study) == before  # the reused study is only read
    rec = json.loads((out / "heldout.json").read_text())
    assert rec["study"] == "heldout" and rec["reused"]["verified"]["cells"] == 4
    assert set(rec["entries"]) == {"fohflc", "pd-gravity"}
    rows = [r for us in rec["entries"].values() for u in us for r in u["rows"]]
    assert len(rows) == 2 * 2 * 16
    assert _leaks(rows) == []
    units = rec["entries"]["pd-gravity"]
    assert [u["unit"] for u in units] == [0, 1]
    assert len({r["noise_seed"] for r in units[0]["rows"]}) == 16
    # the same episodes for every unit
    assert [(r["scenario"], r["noise_seed"]) for r in units[0]["rows"]] == \
        [(r["scenario"], r["noise_seed"]) for r in units[1]["rows"]]
    s = rec["summary"]["pd-gravity"]
    assert s["units"] == 2 and s["in_distribution"]["episodes_per_unit"] == [2, 2]
    st = json.loads((study / "study.json").read_text())
    ind = [np.mean([r["cof"] for r in c["rows"]]) for c in st["cells"]["pd-gravity-0.01"]]
    np.testing.assert_allclose(s["in_distribution"]["unit_mean_cof"], ind)
    assert "pd-gravity" in (out / "heldout.md").read_text() and (out / "profiles.png").is_file()
    assert len((out / "heldout.csv").read_text().splitlines()) == 1 + 64
    capsys.readouterr()
    assert main(["study", "score", "--study", str(study), "--heldout", "--out", str(out),
                 "--quiet"]) == 2
    assert "--overwrite" in capsys.readouterr().err


def test_a_newcomer_with_a_cells_gains_gets_that_cells_rows_held_out(study, tmp_path):
    from fohflc.cli import main

    st = json.loads((study / "study.json").read_text())
    cell = st["cells"]["pd-gravity-0.01"][0]
    g = tmp_path / "pdg.json"
    g.write_text(json.dumps({"kind": "pd-gravity", "params": cell["tune"]["params"]}))
    out = tmp_path / "held"
    assert main(["study", "score", "--study", str(study), "--heldout", "--heldout-noise-seeds",
                 "1", "--add", f"mine={g}", "--out", str(out), "--quiet"]) == 0
    rec = json.loads((out / "heldout.json").read_text())
    mine, own = rec["entries"]["mine"], rec["entries"]["pd-gravity"]
    assert len(mine) == 1 and mine[0]["rows"] == own[0]["rows"]  # bit for bit
    assert rec["summary"]["mine"]["in_distribution"]["unit_mean_cof"][0] == \
        rec["summary"]["pd-gravity"]["in_distribution"]["unit_mean_cof"][0]


@pytest.mark.filterwarnings("ignore:.*no weights_sha256")
def test_the_committed_heldout_folder_is_rebuilt_from_its_models_and_gains():
    """A tuned unit and a learned one of ``docs/results/rl/heldout-industrial``, run again on
    their first held-out episodes, give the committed rows bit for bit (float64 throughout)."""
    from fohflc.studies.score import heldout_rows, heldout_units, load_study
    from fohflc_gym.scenarios import heldout_family

    root = Path(__file__).resolve().parents[1]
    folder = root / "docs" / "results" / "rl" / "heldout-industrial"
    rec = json.loads((folder / "heldout.json").read_text())
    st = load_study(root / "docs" / "results" / "deployment" / "paper-industrial")
    units = heldout_units(st, 0.01)
    assert set(units) == set(rec["entries"])
    assert [len(units[n]) for n in ("pd-gravity", "ppo-industrial", "ppo")] == [5, 5, 1]
    assert len(units["ppo"][0]["in_rows"]) == 5 * 16  # one model: its noise draws pooled
    cases = heldout_family(rec["config"]["heldout_noise_seeds"])[:2]
    for name in ("pd-gravity", "ppo-industrial"):
        again = heldout_rows(units[name][0], cases, st["config"], 0.01)
        assert again == rec["entries"][name][0]["rows"][:2]


def test_the_leak_check_catches_a_judged_or_training_pair():
    row = {"scenario": "heldout-via-a-heavy-none", "noise_seed": 30_001, "x0": [0.05, 0, 0, 0]}
    assert _leaks([row]) == []
    assert _leaks([{**row, "scenario": "nominal", "noise_seed": 1001}]) == [("nominal", 1001)]
    assert _leaks([{**row, "noise_seed": 10_003}]) == [(row["scenario"], 10_003)]
    assert _leaks([{**row, "noise_seed": 20_004}]) == [(row["scenario"], 20_004)]
    assert _leaks([{**row, "noise_seed": 3}]) == [(row["scenario"], 3)]
    assert _leaks([{**row, "x0": [0, 0, 0, 0]}]) == [(row["scenario"], 30_001)]


def test_heldout_refuses_a_period_the_study_lacks(study, tmp_path, capsys):
    from fohflc.cli import main

    assert main(["study", "score", "--study", str(study), "--heldout", "--heldout-period",
                 "0.001", "--out", str(tmp_path / "x"), "--quiet"]) == 2
    assert "--heldout-period" in capsys.readouterr().err
    assert main(["study", "score", "--study", str(study), "--heldout", "--heldout-noise-seeds",
                 "0", "--out", str(tmp_path / "y"), "--quiet"]) == 2
    assert "n_noise_seeds" in capsys.readouterr().err
    assert not (tmp_path / "x").exists() and not (tmp_path / "y").exists()
