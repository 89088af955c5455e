"""Intervals across training seeds in `fohflc evaluate` (agents.rl.intervals)."""

from __future__ import annotations

import json
import shutil
from types import SimpleNamespace

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from agents.evaluation import Entry  # noqa: E402
from agents.rl.intervals import (  # noqa: E402
    intervals_markdown,
    pooling,
    seed_groups,
    seed_intervals,
)
from agents.rl.policies import MODELS_DIR  # noqa: E402

#: The record of a run of `fohflc train-rl`: models are seeds of one another only when their
#: training configurations (hyperparameters, budget, env) agree.
CONFIG = {"hyperparams": {"n_timesteps": 1000, "learning_rate": 3e-4},
          "train": {"timesteps_requested": 1000, "n_envs": 1}}


def learned(kind, base=None, meta=None):
    return SimpleNamespace(kind=kind, meta=CONFIG if meta is None else meta,
                           base=None if base is None else SimpleNamespace(kind=base))


def entry(label, policy, cofs, reference=False):
    e = Entry(label, policy, "sampled", reference=reference)
    e.rows = [{"scenario": f"s{i}", "cof": c} for i, c in enumerate(cofs)]
    return e


def test_groups_by_kind_and_base():
    es = [entry("a", learned("sac"), [1]), entry("b", learned("sac"), [2]),
          entry("c", learned("residual-sac", "fohflc"), [1]),
          entry("d", learned("residual-sac", "pid"), [1]),
          entry("e", learned("residual-sac", "pid"), [1]),
          entry("pid", object(), [1]), entry("ref", learned("sac"), [1], reference=True)]
    g = seed_groups(es)
    assert {k: [e.label for e in v] for k, v in g.items()} == {
        "sac": ["a", "b"], "residual-sac on pid": ["d", "e"]}


def test_models_are_pooled_only_with_one_training_configuration():
    other_lr = {**CONFIG, "hyperparams": {**CONFIG["hyperparams"], "learning_rate": 1e-3}}
    longer = {**CONFIG, "train": {**CONFIG["train"], "timesteps_requested": 5000}}
    es = [entry("a", learned("ppo"), [1]), entry("b", learned("ppo"), [2]),
          entry("lr", learned("ppo", meta=other_lr), [1]),
          entry("long", learned("ppo", meta=longer), [1]),
          entry("foreign", learned("ppo", meta={"algo": "ppo"}), [1]),
          # the seed, the command and the step of the best model are no part of it
          entry("c", learned("ppo", meta={**CONFIG, "train": {**CONFIG["train"], "seed": 7,
                                                              "num_timesteps": 900}}), [3])]
    pool = pooling(es)
    assert {k: [e.label for e in v] for k, v in pool["groups"].items()} == {
        "ppo": ["a", "b", "c"]}
    why = {u["label"]: u["reason"] for u in pool["unpooled"]}
    assert set(why) == {"lr", "long", "foreign"}
    assert "hyperparameters (learning_rate)" in why["lr"]
    assert "budget (5000 vs 1000 steps)" in why["long"]
    assert "no fohflc-gym record of its training configuration" in why["foreign"]
    # two configurations of two models each: two groups, named apart
    es += [entry("lr2", learned("ppo", meta=other_lr), [1])]
    assert list(seed_groups(es)) == ["ppo (config 1)", "ppo (config 2)"]


def test_intervals_by_hand():
    # three seeds of one kind on two scenarios against a controller with COF 1 and 4
    es = [entry("s0", learned("ppo"), [0.5, 5.0]), entry("s1", learned("ppo"), [2.0, 3.0]),
          entry("s2", learned("ppo"), [0.8, 2.0]), entry("pid", object(), [1.0, 4.0])]
    iv = seed_intervals(es, ["nominal", "dist"], reps=2_000)
    g = iv["groups"]["ppo"]
    assert g["members"] == ["s0", "s1", "s2"] and g["n_seeds"] == 3
    nom = g["per_scenario"][0]
    assert nom["values"] == [0.5, 2.0, 0.8] and nom["min"] == 0.5 and nom["max"] == 2.0
    assert nom["iqm"] == pytest.approx(np.mean([0.5, 2.0, 0.8]))  # 3 values: nothing trimmed
    assert nom["min"] <= nom["low"] <= nom["iqm"] <= nom["high"] <= nom["max"]
    a = g["against"]["pid"]
    # P(seed < pid): nominal 2 of 3, dist 2 of 3 -> 2/3
    assert a["poi"]["point"] == pytest.approx(2 / 3)
    assert a["wins"] == [1, 1, 2]
    assert a["wins_mean"]["point"] == pytest.approx(4 / 3)
    ratios = [0.5, 1.25, 2.0, 0.75, 0.8, 0.5]
    assert a["cof_ratio_iqm"]["point"] == pytest.approx(np.mean(sorted(ratios)[1:-1]))
    md = intervals_markdown(iv)
    assert "#### ppo: 3 seeds (s0, s1, s2)" in md and "| pid | 0.667 [" in md
    # reproducible: the bootstrap is seeded
    assert seed_intervals(es, ["nominal", "dist"], reps=2_000) == iv


def test_no_group_no_intervals():
    es = [entry("s0", learned("ppo"), [0.5]), entry("pid", object(), [1.0])]
    assert seed_intervals(es, ["nominal"], reps=200)["groups"] == {}


@pytest.mark.skipif(not (MODELS_DIR / "ppo.zip").is_file(), reason="no shipped ppo.zip")
def test_evaluate_writes_intervals_for_two_models_of_one_kind(tmp_path):
    for s in ("a", "b"):
        (tmp_path / s).mkdir()
        shutil.copy(MODELS_DIR / "ppo.zip", tmp_path / s / "ppo.zip")
    from fohflc.cli import main

    # from the command line, as the README's `fohflc evaluate` runs it
    assert main(["evaluate", "--policy", str(tmp_path / "a" / "ppo.zip"),
                 str(tmp_path / "b" / "ppo.zip"), "pid", "--scenarios", "nominal", "m1-5%",
                 "--out", str(tmp_path / "ev"), "--plots", "none", "--label", "ppo-a",
                 "--label", "ppo-b", "--no-reference", "--no-progress-bar"]) == 0
    md = (tmp_path / "ev" / "intervals.md").read_text()
    assert "#### ppo: 2 seeds (ppo-a, ppo-b)" in md
    data = json.loads((tmp_path / "ev" / "evaluation.json").read_text())
    g = data["intervals"]["groups"]["ppo"]
    cof = [r["cof"] for p in data["policies"] if p["label"] == "ppo-a" for r in p["rows"]]
    # the same weights twice: a zero-width interval at the model's COF
    assert [r["iqm"] for r in g["per_scenario"]] == pytest.approx(cof)
    assert all(r["low"] == r["high"] for r in g["per_scenario"])
    assert set(g["against"]) == {"pid"}


@pytest.mark.skipif(not (MODELS_DIR / "ppo.zip").is_file(), reason="no shipped ppo.zip")
def test_ship_copies_the_best_model_and_rewrites_its_record(tmp_path, monkeypatch):
    import numpy as np

    import agents.rl.ship as ship_mod

    models = tmp_path / "models"
    models.mkdir()
    shutil.copy(MODELS_DIR / "shipped.json", models / "shipped.json")
    monkeypatch.setattr(ship_mod, "MODELS_DIR", models)
    run = tmp_path / "run"
    (run / "eval").mkdir(parents=True)
    shutil.copy(MODELS_DIR / "ppo.zip", run / "best_model.zip")
    (run / "train.json").write_text(json.dumps({
        "command": "fohflc train-rl --algo ppo --seed 7 --out runs/x", "seed": 7,
        "timesteps": 1000, "wall_time_s": 1.0, "best_eval_cof": 0.0229}))
    np.savez(run / "eval" / "evaluations.npz", timesteps=np.array([500, 1000]),
             results=np.array([[-0.5], [-0.03]]))
    with pytest.raises(ValueError, match="pass --overwrite"):
        ship_mod.ship("ppo", run)
    with pytest.raises(ValueError, match="needs a format-2 sac model"):
        ship_mod.ship("sac", run, overwrite=True)
    rec = ship_mod.ship("ppo", run, overwrite=True)
    assert (models / "ppo.zip").read_bytes() == (MODELS_DIR / "ppo.zip").read_bytes()
    stored = json.loads((models / "shipped.json").read_text())["ppo"]
    assert stored == json.loads(json.dumps(rec)) and rec["seed"] == 7
    assert rec["best_model_at_step"] == 1000
    want = json.loads((MODELS_DIR / "shipped.json").read_text())["ppo"]["cof_nominal"]
    assert rec["cof_nominal"] == want  # the same weights: the same float64 COF
