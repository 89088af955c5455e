"""The fair study's parts: the seed-unit bootstrap, the family split, the face function, the
activity measure, the multi-objective tuner, the design spaces, and a tiny run end to end."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np
import pytest

from fohflc_gym import stats

# -- the bootstrap resamples tuning seeds whole ---------------------------------------------------


def _seed_effect_scores(n_seeds=6, n_scen=16, n_draws=5, seed=0):
    """COF-like scores where one seed's gains are good or bad on every scenario and draw at
    once (a strong seed effect) and scenarios and draws add little."""
    rng = np.random.default_rng(seed)
    effect = rng.normal(0.0, 1.0, size=n_seeds)
    return 10.0 + effect[:, None, None] + 0.05 * rng.normal(size=(n_seeds, n_scen, n_draws))


def _unit_form(a):
    return stats.unit_bootstrap_ci(a, None, "mean", reps=4000)


def _per_scenario_form(a):
    # the deployment study's form: seeds resampled independently within each scenario
    return stats.stratified_bootstrap_ci(a.mean(axis=2), "mean", reps=4000)


@pytest.mark.parametrize("form", [
    _unit_form,
    pytest.param(_per_scenario_form, marks=pytest.mark.xfail(
        strict=True, reason="resampling seeds per scenario averages a seed's shared luck "
                            "away: the interval is far too narrow")),
])
def test_bootstrap_interval_is_as_wide_as_the_seed_spread(form):
    """The interval of the mean over seeds must be about as wide as the seeds' own spread
    makes it (normal theory: +-1.96 sd / sqrt(n)); the per-scenario form gives a fraction."""
    widths, expected = [], []
    for s in range(5):
        a = _seed_effect_scores(seed=s)
        per_seed = a.reshape(len(a), -1).mean(axis=1)
        _, lo, hi = form(a)
        widths.append(hi - lo)
        expected.append(2 * 1.96 * per_seed.std(ddof=0) / math.sqrt(len(per_seed)))
    assert np.median(np.array(widths) / np.array(expected)) > 0.7


def test_unit_bootstrap_keeps_a_seed_together():
    """Every replicate is a mean of whole seeds: with two seeds of constant scores 1 and 3 the
    replicates can only be 1, 2 or 3."""
    a = np.stack([np.ones((4, 3)), 3 * np.ones((4, 3))])
    point, lo, hi = stats.unit_bootstrap_ci(a, None, "mean", reps=500)
    assert point == 2.0 and lo == 1.0 and hi == 3.0


def test_unit_difference_ci_sign():
    a = _seed_effect_scores(seed=1) - 5.0
    b = _seed_effect_scores(seed=2)
    d, lo, hi = stats.unit_difference_ci(a, b, None, "mean", reps=2000)
    assert d < 0 and hi < 0


def test_versus_each_is_an_intersection_of_pairwise_intervals():
    """"Worse than every one" needs every pairwise interval above 0: far above two entries it
    holds; straddling one of them it does not, though it is still worse than the other."""
    good, mid = _seed_effect_scores(seed=3), _seed_effect_scores(seed=4) + 5.0
    far = stats.versus_each(_seed_effect_scores(seed=5) + 20.0, {"good": good, "mid": mid},
                            None, "mean", reps=2000)
    assert far["worse_than_every"] and not far["better_than_every"]
    assert all(d["low"] > 0 for d in far["vs"].values())
    near = stats.versus_each(mid + 0.01, {"good": good, "mid": mid}, None, "mean", reps=2000)
    assert near["vs"]["good"]["low"] > 0 and near["vs"]["mid"]["low"] < 0
    assert not near["worse_than_every"] and not near["better_than_every"]
    below = stats.versus_each(good - 5.0, {"good": good, "mid": mid}, None, "mean", reps=2000)
    assert below["better_than_every"]
    with pytest.raises(ValueError, match="others"):
        stats.versus_each(good, {})


def test_versus_each_claims_nothing_for_a_one_unit_side():
    """One unit resamples to itself: far above every other entry, its differences are still
    reported, but neither claim is made, whichever side has the single unit."""
    good, mid = _seed_effect_scores(seed=3), _seed_effect_scores(seed=4) + 5.0
    one = _seed_effect_scores(seed=5)[:1] + 20.0
    v = stats.versus_each(one, {"good": good, "mid": mid}, None, "mean", reps=2000)
    assert all(d["low"] > 0 for d in v["vs"].values())
    assert v["single_unit"] and not v["worse_than_every"] and not v["better_than_every"]
    w = stats.versus_each(good, {"one": one}, None, "mean", reps=2000)
    assert w["vs"]["one"]["high"] < 0
    assert w["single_unit"] and not w["better_than_every"]
    assert not stats.versus_each(good, {"mid": mid}, None, "mean", reps=500)["single_unit"]


def test_fair_verdict_tests_learned_entries_against_each_designed_kind():
    """The verdict compares each learned candidate with every designed one (not only with the
    winner) and claims nothing for a one-unit learned entry."""
    from fohflc.studies.fair import verdict

    rng = np.random.default_rng(0)
    scores = {"pid": 1.0 + 0.01 * rng.random((5, 4, 2)),
              "fohflc": 2.0 + 0.01 * rng.random((5, 4, 2)),
              "ppo-x": 3.0 + 0.01 * rng.random((5, 4, 2)),
              "ppo-one": 3.0 + 0.01 * rng.random((1, 4, 2))}
    notes = {k: {"conditioning_per_unit": [0.0] * len(v), "learned": k.startswith("ppo")}
             for k, v in scores.items()}
    out = verdict(scores, notes, {"a": [0, 1], "b": [2, 3]}, 200.0, reps=500)
    for label in ("a", "b", "overall"):
        pairs = out[label]["learned_vs_designed"]
        assert set(pairs) == {"ppo-x", "ppo-one"}
        assert set(pairs["ppo-x"]["vs"]) == {"pid", "fohflc"}
        assert pairs["ppo-x"]["worse_than_every"]
        assert pairs["ppo-one"]["vs"]["fohflc"]["low"] > 0
        assert not pairs["ppo-one"]["worse_than_every"] and pairs["ppo-one"]["single_unit"]


def test_learned_entries_over_every_budget_are_scored_without_one():
    """An entry that is a candidate at no budget still gets its COF in the report (for
    reading); one that is a candidate somewhere is left to the budgets' tables."""
    from fohflc.studies.fair import LEARNED_DT, over_every_budget
    from fohflc_gym.scenarios import SCENARIOS

    def rec(cof, act):
        return {"rows": [[{"cof": cof, "activity": act}] * 2 for _ in SCENARIOS]}

    learned = {"sac-x": [rec(c, 3000.0) for c in (1.0, 2.0, 3.0)],
               "ppo-y": [rec(0.5, 10.0) for _ in range(3)]}
    budgets = {"quiet": {"notes": {"sac-x": {"short_of_budget": 3},
                                   "ppo-y": {"short_of_budget": 3}}},
               "brisk": {"notes": {"sac-x": {"short_of_budget": 1},
                                   "ppo-y": {"short_of_budget": 0}}}}
    cfg = {"scenarios": list(SCENARIOS), "reps": 500}
    over = over_every_budget({}, learned, LEARNED_DT, cfg, {}, budgets)
    assert set(over) == {"sac-x"}
    point, lo, hi = over["sac-x"]["iqm"]["overall"]
    assert point == pytest.approx(stats.iqm([1.0, 2.0, 3.0])) and 1.0 <= lo <= hi <= 3.0
    assert over["sac-x"]["activity"] == [3000.0] * 3
    budgets["quiet"]["notes"]["sac-x"]["short_of_budget"] = 0
    assert over_every_budget({}, learned, LEARNED_DT, cfg, {}, budgets) == {}


def test_unit_bootstrap_refuses_bad_reduce():
    with pytest.raises(ValueError, match="one value per unit"):
        stats.unit_bootstrap_ci(np.ones((3, 2)), lambda a: a, reps=100)


# -- the scenario families -------------------------------------------------------------------------


def test_family_split_of_the_16():
    from fohflc.studies.fair import families
    from fohflc_gym.scenarios import SCENARIOS

    names = list(SCENARIOS)
    fam = families(names)
    assert [names[i] for i in fam["disturbances"]] == ["dist-link1", "dist-link2", "dist-both"]
    assert len(fam["parameter variations"]) == 13 and "nominal" in \
        [names[i] for i in fam["parameter variations"]]


def test_families_weigh_the_same():
    """13 undisturbed scenarios at 1 and 3 disturbed ones at 10: the balanced score is the
    mean of the two families' means, 5.5, not the scenario mean 2.69."""
    a = np.concatenate([np.ones((2, 13, 5)), 10 * np.ones((2, 3, 5))], axis=1)
    groups = [list(range(13)), [13, 14, 15]]
    assert np.allclose(stats.group_balanced_mean(a, groups), 5.5)
    assert not np.allclose(a.reshape(2, -1).mean(axis=1), 5.5)
    with pytest.raises(ValueError, match="each group"):
        stats.group_balanced_mean(a, [[], [0]])


# -- near a face, in the tuner's coordinates ------------------------------------------------------


def test_near_faces_in_log_coordinates():
    from tuners.space import Space, near_faces

    box = Space([[1e-4, 1e6], [1e-4, 1e6], [0.0, 1.0], [0.0, 1.0]],
                ["log", "log", "linear", "linear"])
    # 8e5: 0.9903 of the log range (near); 5e5: 0.970 (not near, though 50 % of 1e6 linearly
    # it is not a face either); 1.2e-4 lower; 0.995 upper on a linear scale
    found = near_faces(box, [8e5, 1.2e-4, 0.5, 0.995], ["a", "b", "c", "d"])
    assert [(f["name"], f["face"]) for f in found] == [("a", "upper"), ("b", "lower"),
                                                      ("d", "upper")]
    assert near_faces(box, [5e5, 1e-2, 0.5, 0.5]) == []
    with pytest.raises(ValueError, match="tol"):
        near_faces(box, [1, 1, 0.5, 0.5], tol=0.6)


def test_every_studied_kind_declares_its_design_space():
    from fohflc.studies.toolkit import CONTROLLERS
    from fohflc_gym.control import get_kind

    for k in CONTROLLERS:
        spec = get_kind(k)
        sp = spec.design_space
        assert sp is not None and sp.bounds.shape == spec.layout.bounds.shape
        # wider than the layout's box (the reproduction's), never narrower
        assert np.all(sp.bounds[:, 0] <= spec.layout.bounds[:, 0])
        assert np.all(sp.bounds[:, 1] >= spec.layout.bounds[:, 1])
        assert all(lo is not None for lo, _ in sp.faces)  # every lower face is "term off"
    # the committed box hit in every seed (PD+gravity's Kp at 300) is far inside the new one
    assert get_kind("pd-gravity").design_space.bounds[0, 1] > 1e5


# -- activity -----------------------------------------------------------------------------------


def test_activity_of_a_smooth_torque_does_not_grow_with_the_sample_rate():
    """A sine of amplitude A and frequency f moves 4 A f per second, sampled every 1e-3 or
    1e-4 s alike (the total variation counts from 0 at the start, as the engine's)."""
    from fohflc.studies.fair import activity

    A, f, T = 3.0, 2.0, 4.0
    got = []
    for dt in (1e-3, 1e-4):
        t = np.arange(0.0, T + dt / 2, dt)
        tau = np.stack([A * np.sin(2 * np.pi * f * t), 0.5 * A * np.sin(2 * np.pi * f * t)], 1)
        tv = np.abs(np.diff(np.vstack([[0.0, 0.0], tau]), axis=0)).sum()
        got.append(float(activity(tv, T)))
    assert got[0] == pytest.approx(got[1], rel=1e-3)
    assert got[1] == pytest.approx(4 * A * f * 1.5, rel=1e-3)
    with pytest.raises(ValueError, match="duration"):
        activity(1.0, 0.0)


def test_feedforward_activity_is_rate_independent():
    from fohflc.studies.fair import feedforward_activity

    a, b = feedforward_activity(dt=1e-3), feedforward_activity(dt=1e-4)
    assert a == pytest.approx(b, rel=0.01) and 1.0 < b < 3.0


# -- the multi-objective tuner ------------------------------------------------------------------


def _zdt1(X):
    g = 1 + 9 * X[:, 1:].mean(axis=1)
    f1 = X[:, 0]
    return np.column_stack([f1, g * (1 - np.sqrt(f1 / g))])


def test_nsga2_finds_the_front_of_a_toy_problem():
    pytest.importorskip("pymoo")
    from tuners.library.pymoo_nsga2 import PymooNSGA2

    r = PymooNSGA2(pop_size=30).minimize(_zdt1, [[0, 1]] * 3, 1500, seed=3)
    F = r.F[r.front]
    assert r.nfev == 1500 and len(F) >= 10
    assert np.median(F[:, 1] - (1 - np.sqrt(F[:, 0]))) < 0.05  # close to the true front
    assert F[:, 0].min() < 0.05 and F[:, 0].max() > 0.8         # and spread along it
    assert np.all(np.diff(F[:, 1]) >= 0)  # sorted by the last objective


def test_nsga2_resumes_by_replay(tmp_path):
    pytest.importorskip("pymoo")
    from tuners.library.pymoo_nsga2 import PymooNSGA2

    t = PymooNSGA2(pop_size=10)
    first = t.minimize(_zdt1, [[0, 1]] * 3, 100, seed=1, checkpoint=tmp_path / "c")
    calls = []

    def counted(X):
        calls.append(len(X))
        return _zdt1(X)

    more = t.minimize(counted, [[0, 1]] * 3, 150, seed=1, checkpoint=tmp_path / "c",
                      resume=True)
    whole = t.minimize(_zdt1, [[0, 1]] * 3, 150, seed=1)
    assert sum(calls) == 50 and np.array_equal(more.X[:100], first.X)
    assert np.array_equal(more.F, whole.F)
    with pytest.raises(ValueError, match="resume"):
        t.minimize(_zdt1, [[0, 1]] * 3, 100, seed=1, checkpoint=tmp_path / "c")
    with pytest.raises(ValueError, match="another run"):
        t.minimize(_zdt1, [[0, 1]] * 3, 100, seed=2, checkpoint=tmp_path / "c", resume=True)


def test_non_dominated():
    from tuners.library.pymoo_nsga2 import non_dominated

    F = np.array([[1, 3], [2, 2], [2, 2], [3, 3], [3, 1]])
    assert non_dominated(F).tolist() == [True, True, False, False, True]


def test_multi_objective_tuner_is_registered_apart():
    from tuners.library import LIBRARY, MULTI_OBJECTIVE

    assert "pymoo-nsga2" in MULTI_OBJECTIVE and "pymoo-nsga2" not in LIBRARY


# -- the study, tiny, end to end ------------------------------------------------------------------


def _args(out, **kw):
    from fohflc.studies.fair import ACTIVITY_BUDGETS

    base = dict(budget=20, screen_budget=20, screen_seeds=1, seeds=2, pop_size=10,
                profile="industrial", periods=[1e-2], scenarios=["nominal", "dist-both"],
                kinds=["pid", "pd-gravity"], noise_draws=2, activity_budgets=None,
                pipelines=None, learned_models=None, duration=0.3, reps=100, no_rl=True,
                out=str(out), resume=False, overwrite=False, quiet=True, no_nmpc=True,
                nmpc_budget=5, executor=None)
    base.update(kw)
    assert set(ACTIVITY_BUDGETS) == {"quiet", "moderate", "brisk"}
    return argparse.Namespace(**base)


def test_pipelines_are_checked_before_any_work(tmp_path):
    from fohflc.studies import fair

    out = tmp_path / "f"
    with pytest.raises(ValueError, match="unknown fields"):
        fair.run(_args(out, pipelines='{"plain": {}, "x": {"no_such_field": 1}}'))
    with pytest.raises(ValueError, match="plain"):
        fair.run(_args(out, pipelines='{"other": {}}'))
    with pytest.raises(ValueError, match="activity-budgets"):
        fair.run(_args(out, activity_budgets=[200.0, 20.0, 2000.0]))
    assert not out.exists()
    assert fair.parse_pipelines('{"plain": {}, "slow": {"torque_rate_limit": 5000.0}}')


@pytest.mark.slow
def test_tiny_study_end_to_end(tmp_path, capsys):
    from fohflc.studies import fair

    out = tmp_path / "fair"
    assert fair.run(_args(out)) == 0
    rec = json.loads((out / "study.json").read_text())
    assert rec["study"] == "fair"
    for name in fair.OUT_FILES:
        assert (out / name).is_file(), name
    summ = rec["summary"]["0.01"]["budgets"]
    assert set(summ) == {"quiet", "moderate", "brisk"}
    for v in summ.values():
        assert {"parameter variations", "disturbances", "overall"} <= set(v)
    cell = rec["cells"]["pid-0.01"][0]
    design = next(d for d in cell["designs"].values() if d is not None)
    assert len(design["rows"]) == 2 and len(design["rows"][0]) == 2  # scenarios x draws
    assert len(design["conditioning"]["spread_per_draw"]) == 2
    assert "faces" in design
    # --resume reuses every cell (no tune runs again: the checkpoints are not touched)
    stamp = {p: p.stat().st_mtime_ns for p in (out / "tuning").rglob("front.npz")}
    assert fair.run(_args(out, resume=True)) == 0
    assert stamp == {p: p.stat().st_mtime_ns for p in (out / "tuning").rglob("front.npz")}
    # another study's folder is refused, whatever the flags
    other = tmp_path / "dep"
    other.mkdir()
    (other / "study.json").write_text(json.dumps({"study": "deployment", "config": {}}))
    with pytest.raises(ValueError, match="deployment study"):
        fair.run(_args(other, resume=True))
    # another configuration is refused on --resume, naming the field
    with pytest.raises(ValueError, match="noise_draws"):
        fair.run(_args(out, resume=True, noise_draws=3))


def test_a_pipeline_changes_the_measurement_path():
    from fohflc.studies import fair

    cfg = {"profile": "industrial", "pipelines": fair.parse_pipelines(
        '{"plain": {}, "slow": {"torque_rate_limit": 5000.0, "n": 3}}')}
    plain, _ = fair.conditions(cfg, "plain", 1e-3, 7)
    slow, opt = fair.conditions(cfg, "slow", 1e-3, 7)
    assert plain.torque_rate_limit == 1e4 and slow.torque_rate_limit == 5000.0
    assert slow.noise_seed == 7 and slow.delay == plain.delay and opt.n == 3
    assert fair.conditions(cfg, "slow", None, 7)[0] is None  # continuous: ideal sensing
    pipes = fair.parse_pipelines('{"plain": {}, "ops": {"n": 3}, "slow": {"delay": 0.0}}')
    assert fair.applicable("pid", pipes) == ["plain", "slow"]  # PID takes no operator options
    assert fair.applicable("fohflc", pipes) == ["plain", "ops", "slow"]


@pytest.mark.slow
def test_tiny_study_screens_its_pipelines(tmp_path):
    """With two pipelines each kind is screened per pipeline (tuning values only) and runs at
    the full budget in the one the screening chose."""
    from fohflc.studies import fair

    out = tmp_path / "fair"
    pipes = '{"plain": {}, "slow": {"torque_rate_limit": 2000.0}}'
    assert fair.run(_args(out, kinds=["pd-gravity"], seeds=1, pipelines=pipes,
                          scenarios=["nominal"])) == 0
    rec = json.loads((out / "study.json").read_text())
    assert set(rec["screening"]["pd-gravity-0.01"]) == {"plain", "slow"}
    chosen = rec["pipelines_chosen"]["pd-gravity-0.01"]
    med = rec["screening"]["pd-gravity-0.01"]
    assert chosen == min(med, key=lambda k: float(med[k]))  # "inf" in JSON: none met it
    assert rec["cells"]["pd-gravity-0.01"][0]["config"]["pipeline"] == chosen
    assert rec["pipelines_chosen"]["pd-gravity-continuous"] == "plain"
    screens = sorted(p.name for p in (out / "cells").glob("*-screen.json"))
    assert len(screens) == 2


# -- the cells of a run begun before NMPC and --executor still resume --------------------------

DATA = Path(__file__).parent / "data"


def _running_args():
    """The options of the run the snapshot `data/fair_cell_configs.json` was taken under (the
    fair study at the paper budget with six pipelines; learned models do not enter a cell)."""
    snap = json.loads((DATA / "fair_cell_configs.json").read_text())
    return snap, argparse.Namespace(
        budget="paper", screen_budget=500, screen_seeds=2, seeds=5, pop_size=50,
        profile="industrial", periods=[1e-4, 1e-3, 1e-2], scenarios=["all"],
        kinds=["fohflc", "iohflc", "pid", "ctc", "pd-gravity"], noise_draws=5,
        activity_budgets=None, pipelines=json.dumps(snap["pipelines"]), learned_models=None,
        duration=None, reps=10000, no_rl=True, nmpc_budget=20, no_nmpc=False, executor=None)


def test_cell_configurations_are_those_the_earlier_code_wrote():
    """Every classical cell's configuration (screening and judged, every kind, period and
    pipeline) hashes to what the code before NMPC cells and --executor wrote, so a run begun
    then resumes on this code."""
    import hashlib

    from fohflc.studies import fair
    from fohflc_gym.provenance import json_safe

    snap, args = _running_args()
    cfg, _ = fair.check_args(args)
    got = {}
    for k in fair.CONTROLLERS:
        for p in fair.study_periods(cfg):
            for name in (["plain"] if p is None else fair.applicable(k, cfg["pipelines"])):
                for s, b, judged in ((0, 500, False), (1, 500, False), (0, 5025, True),
                                     (4, 5025, True)):
                    c = fair._cell_config(k, p, name, s, b, cfg)
                    if not judged:
                        c["screening"] = True
                    key = fair.cell_key(k, p, name, s, b) + ("" if judged else "-screen")
                    got[key] = hashlib.sha256(json.dumps(json_safe(c), sort_keys=True)
                                              .encode()).hexdigest()
    assert len(got) == 308 and got == snap["configs_sha256"]


def test_a_screening_record_of_the_earlier_code_is_reused(tmp_path, monkeypatch):
    """A screening cell the earlier code wrote (the running study's) is taken as it is: no
    tune runs, the record comes back unchanged; and the study's record of that time (without
    the NMPC fields) resumes."""
    from fohflc.studies import fair
    from fohflc.studies.toolkit import StudyFolder
    from tuners.library import pymoo_nsga2

    _, args = _running_args()
    cfg, _ = fair.check_args(args)
    rec = json.loads((DATA / "fair_cell_screen.json").read_text())
    (tmp_path / "cells").mkdir()
    (tmp_path / "cells" / "fohflc-0.0001-predictor-b500-seed0-screen.json").write_text(
        json.dumps(rec))

    def no_tune(*a, **k):
        raise AssertionError("a saved cell was tuned again")

    monkeypatch.setattr(pymoo_nsga2.PymooNSGA2, "minimize", no_tune)
    assert fair.run_screen_cell("fohflc", 1e-4, "predictor", 0, 500, cfg, tmp_path) == rec
    old = {k: v for k, v in cfg.items() if k not in ("nmpc", "nmpc_budget")}
    (tmp_path / "study.json").write_text(json.dumps({"study": "fair", "config": old}))
    StudyFolder(tmp_path, "fair", fair.OUT_FILES, ("cells", "tuning"), resume=True,
                config=cfg, extendable=fair.EXTENDABLE).check()


# -- NMPC cells ----------------------------------------------------------------------------------


def _nmpc_cfg(**kw):
    cfg = {"profile": "industrial", "duration": 0.05, "scenarios": ["nominal", "dist-both"],
           "noise_draws": 2, "activity_budgets": {"quiet": 1e-6, "moderate": 1e-5,
                                                  "brisk": 1e9}, "periods": [1e-2],
           "nmpc": True, "nmpc_budget": 5}
    cfg.update(kw)
    return cfg


def test_nmpc_cell_tunes_judges_and_resumes(tmp_path, monkeypatch):
    """One seed's NMPC cell: a tune of the given budget (checkpointed), its design judged on
    every scenario and draw, a candidate only at the budgets its judged activity meets; a
    saved cell is re-checked and reused, and another budget is another cell."""
    pytest.importorskip("casadi")
    from fohflc.studies import fair
    from tuners import cuckoo

    cfg = _nmpc_cfg()
    (tmp_path / "cells").mkdir()
    rec = fair.run_nmpc_cell(1e-2, 0, 5, cfg, tmp_path)
    d = rec["design"]
    assert rec["tune"]["nfev"] == 5 and (tmp_path / "tuning" / "nmpc-0.01-plain-b5-seed0").is_dir()
    assert len(d["rows"]) == 2 and len(d["rows"][0]) == 2  # scenarios x draws
    assert rec["designs"]["quiet"] is None and rec["designs"]["moderate"] is None
    assert rec["designs"]["brisk"] == d and d["judged_nominal_activity"] > 1e-5
    assert d["tuning"]["episode_s"] == 0.05 and set(d["params"]) == set(rec["config"]["weights"])
    # the draws differ (noise seeds 1000 + 100 seed + draw), the rows are the judged runs
    assert d["rows"][0][0]["cof"] != d["rows"][0][1]["cof"]
    def no_tune(*a, **k):
        raise AssertionError("a saved cell was tuned again")

    monkeypatch.setattr(cuckoo.CuckooSearch, "minimize", no_tune)
    assert fair.run_nmpc_cell(1e-2, 0, 5, cfg, tmp_path) == json.loads(
        (tmp_path / "cells" / "nmpc-0.01-plain-b5-seed0.json").read_text())
    with pytest.raises(ValueError, match="another configuration"):
        fair.run_nmpc_cell(1e-2, 0, 5, _nmpc_cfg(noise_draws=3), tmp_path)
    edited = json.loads((tmp_path / "cells" / "nmpc-0.01-plain-b5-seed0.json").read_text())
    edited["design"]["rows"][0][0]["cof"] += 1.0
    (tmp_path / "cells" / "nmpc-0.01-plain-b5-seed0.json").write_text(json.dumps(edited))
    with pytest.raises(ValueError, match="re-evaluation"):
        fair.run_nmpc_cell(1e-2, 0, 5, cfg, tmp_path)


def test_nmpc_design_episode_and_budget_option():
    from fohflc.studies import fair

    assert fair.nmpc_design_duration(1e-3, {"duration": None}) == 2.5
    assert fair.nmpc_design_duration(1e-2, {"duration": None}) is None
    assert fair.nmpc_design_duration(1e-3, {"duration": 0.3}) == 0.3
    with pytest.raises(ValueError, match="--nmpc-budget"):
        fair.check_args(_args("x", nmpc_budget=2, no_nmpc=False))
    cfg, _ = fair.check_args(_args("x", periods=[1e-4, 1e-2], no_nmpc=False))
    assert fair.nmpc_periods(cfg) == [1e-2] and cfg["nmpc_budget"] == 5
    cfg, _ = fair.check_args(_args("x"))
    assert fair.nmpc_periods(cfg) == []
    both = {"periods": [1e-3, 1e-2], "no_nmpc": False}
    cfg, _ = fair.check_args(_args("x", **both))
    assert fair.nmpc_periods(cfg) == [1e-3, 1e-2] and "nmpc_periods" not in cfg
    cfg, _ = fair.check_args(_args("x", nmpc_periods=[1e-2], **both))
    assert fair.nmpc_periods(cfg) == [1e-2] and "nmpc_periods" in fair.EXTENDABLE
    for bad in ([1e-4], [1e-2, 5e-3], []):
        with pytest.raises(ValueError, match="--nmpc-periods"):
            fair.check_args(_args("x", nmpc_periods=bad, **both))


@pytest.mark.slow
def test_tiny_study_with_nmpc_on_a_local_dask_cluster_is_the_in_process_one(tmp_path):
    """NMPC's cells join the study (report, cells.csv, a marker per seed on the fronts), and
    `--executor dask-local:2` (worker processes started afresh: a fork of this process, which
    has run OpenMP kernels, would be unsafe) gives the records of the in-process run (wall
    and solve times apart), the summary and the report."""
    pytest.importorskip("casadi")
    pytest.importorskip("distributed")
    from fohflc.studies import fair

    kw = dict(kinds=["pd-gravity"], duration=0.1, no_nmpc=False)
    assert fair.run(_args(tmp_path / "inline", **kw)) == 0
    assert fair.run(_args(tmp_path / "procs", executor="dask-local:2", **kw)) == 0

    def cells(folder):
        out = {}
        for f in sorted((folder / "cells").glob("*.json")):
            rec = json.loads(f.read_text())
            rec.get("tune", {}).pop("wall_s", None)
            rec.pop("solve_time", None)
            out[f.name] = rec
        return out

    inline, procs = cells(tmp_path / "inline"), cells(tmp_path / "procs")
    assert inline == procs
    assert sorted(n for n in inline if n.startswith("nmpc")) == [
        "nmpc-0.01-plain-b5-seed0.json", "nmpc-0.01-plain-b5-seed1.json"]
    a = json.loads((tmp_path / "inline" / "study.json").read_text())
    b = json.loads((tmp_path / "procs" / "study.json").read_text())
    assert a["summary"] == b["summary"]
    assert "nmpc" in a["summary"]["0.01"]["budgets"]["brisk"]["notes"]
    report = (tmp_path / "inline" / "report.md").read_text()
    assert report == (tmp_path / "procs" / "report.md").read_text() and "NMPC at 0.01 s" in report
    assert ",nmpc,plain," in (tmp_path / "inline" / "cells.csv").read_text() or \
        all(d is None for r in a["cells"]["nmpc-0.01"] for d in r["designs"].values())


def test_learned_models_may_grow_on_a_resume_but_not_change():
    from fohflc.studies import fair

    assert "learned_models" in fair.EXTENDABLE
    old = {"ppo-industrial": ["a/seed0.zip", "a/seed1.zip"]}
    fair.check_learned_extension(old, {**old, "ppo-validated": ["b/seed0.zip"]})
    with pytest.raises(ValueError, match=r"--learned-models: .*\['ppo-industrial'\]"):
        fair.check_learned_extension(old, {"ppo-industrial": ["a/seed0.zip"]})
    with pytest.raises(ValueError, match="not change or drop"):
        fair.check_learned_extension(old, {"ppo-validated": ["b/seed0.zip"]})
