"""The RL hyperparameter search (``fohflc search-rl``): scored on validation episodes only,
resumable from its journal, every finished trial checked against its folder before a resume
trusts it, the best settings written where ``train-rl --hyperparams`` reads them.

Tiny budgets: SAC trials of 300 env steps (fewer than its 2,000 random steps, so no gradient
step) and one 10-episode evaluation each, a few seconds a trial.
"""

from __future__ import annotations

import json

import pytest

pytest.importorskip("stable_baselines3")
pytest.importorskip("optuna")

from agents.rl import search as rs  # noqa: E402
from agents.rl.config import load_hyperparams  # noqa: E402
from fohflc_gym.scenarios import heldout_family, judged_pairs  # noqa: E402

KW = dict(timesteps=300, eval_freq=300, n_eval_episodes=10, progress_bar=False,
          deployment="industrial", validation="family-noise")


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    out = tmp_path_factory.mktemp("search") / "sac"
    record = rs.search("sac", 2, out=out, **KW)
    return out, record


def test_search_writes_its_records_and_the_best_settings(finished):
    out, record = finished
    for f in rs.FILES:
        assert (out / f).is_file(), f
    assert [t["state"] for t in record["trials"]] == ["COMPLETE", "COMPLETE"]
    best = record["best"]
    assert best["best_cof"] == min(t["best_cof"] for t in record["trials"])
    # best.yml is read back by train-rl --hyperparams as the best trial's settings
    hp = load_hyperparams("sac", out / "best.yml")
    for k, v in best["hyperparams"].items():
        got = hp.policy_kwargs.get(k) if k in ("net_arch", "activation_fn") else \
            hp.algo_kwargs.get(k)
        assert got == v, k
    # the trials sampled different settings, and trained with seeds apart from the headline runs
    a, b = (t["hyperparams"] for t in record["trials"])
    assert a != b
    seeds = [json.loads((out / t["folder"] / "train.json").read_text())["seed"]
             for t in record["trials"]]
    assert seeds == [rs.TRIAL_SEED_BASE, rs.TRIAL_SEED_BASE + 1]


def test_trials_are_scored_on_validation_episodes_never_judged_or_held_out(finished):
    out, record = finished
    judged = judged_pairs()
    held_seeds = {case.noise_seed for case in heldout_family()}
    for t in record["trials"]:
        rec = json.loads((out / t["folder"] / "train.json").read_text())
        episodes = {(n, s) for n, s in rec["validation"]["episodes"]}
        assert len(episodes) == KW["n_eval_episodes"]
        assert not episodes & judged
        assert not {s for _, s in episodes} & held_seeds
        # the score is the best evaluation's mean COF, as train.json records it
        assert t["best_cof"] == rec["best_eval_cof"]


def test_resume_runs_only_the_missing_trials(finished, tmp_path):
    import shutil

    out = tmp_path / "sac"
    shutil.copytree(finished[0], out)
    record = rs.search("sac", 3, out=out, resume=True, **KW)
    assert [t["number"] for t in record["trials"]] == [0, 1, 2]
    # the first two are the recorded ones, untouched
    assert record["trials"][:2] == finished[1]["trials"]


def test_resume_reruns_an_interrupted_trial_with_its_settings(finished, tmp_path):
    import shutil

    out = tmp_path / "sac"
    shutil.copytree(finished[0], out)
    # a stop in the middle of trial 2: asked from the journal, never told
    study = rs._open_study(out, 0, KW["timesteps"], KW["eval_freq"], create=False)
    t = study.ask()
    rs.SAMPLERS["sac"](t, load_hyperparams("sac"))
    params = dict(t.params)
    (out / "trials" / "trial-0002").mkdir(parents=True)
    record = rs.search("sac", 3, out=out, resume=True, **KW)
    states = {r["number"]: r["state"] for r in record["trials"]}
    assert states[2] == "FAIL"
    assert states[3] == "COMPLETE"
    retry = record["trials"][3]
    assert retry["params"] == params and retry["retry_of"] == 2


def test_resume_refuses_a_tampered_trial_and_other_settings(finished, tmp_path):
    import shutil

    out = tmp_path / "sac"
    shutil.copytree(finished[0], out)
    with pytest.raises(ValueError, match="other settings.*timesteps"):
        rs.search("sac", 3, out=out, resume=True, **{**KW, "timesteps": 400})
    path = out / "trials" / "trial-0001" / "train.json"
    rec = json.loads(path.read_text())
    rec["best_eval_cof"] *= 0.5
    path.write_text(json.dumps(rec))
    with pytest.raises(ValueError, match="trial 1's train.json records best COF"):
        rs.search("sac", 3, out=out, resume=True, **KW)


def test_resume_refuses_trials_its_search_space_now_maps_elsewhere(finished, tmp_path,
                                                                   monkeypatch):
    """A finished trial's draw, put through this version's sampler, must give the settings
    it was trained with: a search space whose meaning changed (as TD3's noise did) is refused
    by name before any trial runs."""
    import shutil

    out = tmp_path / "sac"
    shutil.copytree(finished[0], out)
    sample = rs.SAMPLERS["sac"]

    def halved_lr(trial, hp):
        o = sample(trial, hp)
        o["algo_kwargs"]["learning_rate"] *= 0.5
        return o

    monkeypatch.setitem(rs.SAMPLERS, "sac", halved_lr)
    before = (out / "study.journal").read_bytes()
    with pytest.raises(ValueError, match="trial 0 was trained with learning_rate="):
        rs.search("sac", 3, out=out, resume=True, **KW)
    assert (out / "study.journal").read_bytes() == before
    assert not (out / "trials" / "trial-0002").exists()


def test_bad_arguments_are_refused_before_any_work(tmp_path):
    out = tmp_path / "x"
    with pytest.raises(ValueError, match="unknown algorithm 'a2c'; choose one of"):
        rs.search("a2c", 2, out=out, **KW)
    with pytest.raises(ValueError, match="n_eval_episodes must be an integer >= 10"):
        rs.search("sac", 2, out=out, **{**KW, "n_eval_episodes": 3})
    with pytest.raises(ValueError, match="eval_freq .* must not exceed timesteps"):
        rs.search("sac", 2, out=out, **{**KW, "eval_freq": 1000})
    with pytest.raises(ValueError, match="validation must be one of"):
        rs.search("sac", 2, out=out, **{**KW, "validation": "judged"})
    with pytest.raises(ValueError, match="holds no search"):
        rs.search("sac", 2, out=out, resume=True, **KW)
    assert not out.exists()


def test_an_existing_search_is_not_overwritten(finished):
    out, _ = finished
    before = (out / "search.json").read_bytes()
    with pytest.raises(ValueError, match="--overwrite"):
        rs.search("sac", 2, out=out, **KW)
    assert (out / "search.json").read_bytes() == before


@pytest.mark.parametrize("space", sorted(rs.SAMPLERS))
@pytest.mark.parametrize("residual", [False, True])
def test_every_sampled_setting_is_an_argument_of_the_algorithm(space, residual):
    import inspect

    import optuna

    from agents.rl.config import algo_class

    algo = rs.space_algo(space)
    hp = load_hyperparams(algo, residual=residual)
    study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=1))
    accepted = set(inspect.signature(algo_class(algo).__init__).parameters)
    for _ in range(20):
        t = study.ask()
        drawn = rs.apply_overrides(hp, rs.SAMPLERS[space](t, hp))
        assert set(drawn.algo_kwargs) <= accepted
        assert drawn.policy_kwargs["net_arch"] and all(w > 0 for w in
                                                       drawn.policy_kwargs["net_arch"])
        if algo == "td3":
            # the exploration noise is drawn in normalised units: a fraction of the bound
            assert 0.0 <= drawn.noise_std <= 1.0
            assert hp.action_bound == (5.0 if residual else 20.0)
        # the settings that are not searched stay as shipped
        assert drawn.obs_asinh_scale == hp.obs_asinh_scale
        assert drawn.reward_scale == hp.reward_scale
        assert drawn.residual_scale == hp.residual_scale
        study.tell(t, 0.0)


def _draws(space: str, n: int = 200) -> list[dict]:
    import optuna

    hp = load_hyperparams(rs.space_algo(space))
    study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=3))
    out = []
    for _ in range(n):
        t = study.ask()
        out.append({**rs.SAMPLERS[space](t, hp), "params": dict(t.params)})
        study.tell(t, 0.0)
    return out


def test_the_capped_sac_space_is_the_zoo_space_within_its_compute_cap():
    """sac-capped: mini-batches 32-256 and networks up to [256, 256], every other range the
    Zoo's; the full space does reach past the cap (so the cap is what differs)."""
    capped, full = _draws("sac-capped"), _draws("sac")
    batches = {d["algo_kwargs"]["batch_size"] for d in capped}
    nets = {tuple(d["policy_kwargs"]["net_arch"]) for d in capped}
    assert batches == {32, 64, 128, 256}
    assert nets == {(64, 64), (256, 256)}
    assert max(d["algo_kwargs"]["batch_size"] for d in full) > 256
    assert (400, 300) in {tuple(d["policy_kwargs"]["net_arch"]) for d in full}
    assert {k for d in capped for k in d["params"]} == {k for d in full for k in d["params"]}
    for k in ("learning_rate", "tau"):
        assert min(d["algo_kwargs"][k] for d in capped) >= min(
            1e-5 if k == "learning_rate" else 1e-3, 0)
        assert max(d["algo_kwargs"][k] for d in capped) <= (2e-3 if k == "learning_rate"
                                                             else 0.08)


def test_a_space_must_be_one_of_the_algorithms_and_workers_a_count(tmp_path):
    out = tmp_path / "x"
    with pytest.raises(ValueError, match="space must be one of ppo's search spaces"):
        rs.search("ppo", 2, out=out, space="sac-capped", **KW)
    with pytest.raises(ValueError, match="space must be one of sac's search spaces"):
        rs.search("sac", 2, out=out, space="sac-huge", **KW)
    with pytest.raises(ValueError, match="workers must be an integer >= 1"):
        rs.search("sac", 2, out=out, workers=0, **KW)
    assert not out.exists()


def test_resume_keeps_a_search_recorded_before_spaces_had_names(finished, tmp_path):
    """A search.json without "space" ran the algorithm's own space: it resumes with the
    default, and a resume naming another space is refused by name."""
    import shutil

    out = tmp_path / "sac"
    shutil.copytree(finished[0], out)
    path = out / "search.json"
    rec = json.loads(path.read_text())
    del rec["settings"]["space"]
    path.write_text(json.dumps(rec))
    with pytest.raises(ValueError, match="other settings \\(space\\)"):
        rs.search("sac", 2, out=out, resume=True, space="sac-capped", **KW)
    again = rs.search("sac", 2, out=out, resume=True, **KW)
    assert again["trials"] == finished[1]["trials"]
    assert again["settings"]["space"] == "sac"


def test_parallel_workers_share_one_study_and_draw_different_settings(tmp_path):
    """Two spawned workers on one journal: every trial finishes once, in its own folder with
    its own seed; the workers' start-up draws differ (one sampler seed each); a resume
    verifies them all and runs nothing more."""
    out = tmp_path / "par"
    record = rs.search("sac", 3, out=out, workers=2, space="sac-capped", **KW)
    trials = record["trials"]
    assert 3 <= len(trials) <= 4  # at most workers - 1 beyond trials
    assert {t["state"] for t in trials} == {"COMPLETE"}
    numbers = [t["number"] for t in trials]
    assert sorted(numbers) == list(range(len(trials)))
    draws = [json.dumps(t["params"], sort_keys=True) for t in trials]
    assert len(set(draws)) == len(draws)
    for t in trials:
        rec = json.loads((out / t["folder"] / "train.json").read_text())
        assert rec["seed"] == rs.TRIAL_SEED_BASE + t["number"]
        assert t["best_cof"] == rec["best_eval_cof"]
        assert t["hyperparams"]["batch_size"] <= 256
        assert load_hyperparams("sac", out / t["folder"] / "config.yml").algo_kwargs[
            "batch_size"] == t["hyperparams"]["batch_size"]
    again = rs.search("sac", 3, out=out, resume=True, space="sac-capped", **KW)
    assert again["trials"] == trials


def test_a_residual_search_records_its_base_alone_as_the_compiled_evaluator_scores_it(
        tmp_path):
    """The bar of a residual search is its base controller with a zero correction on the
    validation episodes; each episode equals the compiled evaluator's run of that controller
    under the same profile and noise seed (an independent path), and search.md states it."""
    from agents.gains import classical_policy
    from agents.rl.train import base_validation_cof
    from fohflc_gym.deployment import Deployment
    from fohflc_gym.evaluate import evaluate

    bar = base_validation_cof("sac", "fohflc", None, deployment="industrial",
                              validation="family-noise", n_eval_episodes=10)
    policy = classical_policy("fohflc", 0.01, "tuned", 20.0)
    for (name, seed), cof in zip(bar["episodes"], bar["cof"], strict=True):
        ref = evaluate(policy, name, timing="sampled", deployment=Deployment.from_profile(
            "industrial", control_dt=0.01, noise_seed=seed)).cof
        assert cof == pytest.approx(ref, rel=1e-6), (name, seed)
    out = tmp_path / "res"
    record = rs.search("sac", 1, out=out, residual="fohflc", **KW)
    assert record["base_validation"]["mean_cof"] == pytest.approx(bar["mean_cof"], rel=1e-12)
    assert f"{bar['mean_cof']:.4g} on the same episodes" in (out / "search.md").read_text()
