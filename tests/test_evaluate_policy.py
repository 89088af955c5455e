"""`evaluate` of a policy that is not a compiled kind: one env episode, sampled timing only."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import short_scenario

from agents import PID
from fohflc_gym.evaluate import evaluate

DT = 1e-3
COND = {"encoder_resolution": 1e-4, "sensor_noise": (1e-4, 1e-3), "delay": DT,
        "torque_rate_limit": 3000.0, "noise_seed": 5}


class OnlyPredict:
    """A compiled PID seen only through SB3's predict (as NMPC or a learned policy is)."""

    def __init__(self, inner):
        self.inner = inner
        self.control_dt = inner.control_dt

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return self.inner.predict(obs, state, episode_start, deterministic)

    def reset(self):
        self.inner.reset()


@pytest.mark.parametrize("cond", [None, COND], ids=["ideal", "conditions"])
def test_a_predict_policy_scores_as_its_compiled_law(cond):
    sc = short_scenario(0.3, "dist-both")
    pid = PID(control_dt=DT)
    ref = evaluate(pid, sc, timing="sampled", control_dt=DT, deployment=cond)
    got = evaluate(OnlyPredict(pid), sc, timing="sampled", deployment=cond)
    np.testing.assert_allclose(got.iae, ref.iae, rtol=1e-12)
    np.testing.assert_allclose(got.peak_torque, ref.peak_torque, rtol=1e-12)
    assert got.effort == pytest.approx(ref.effort, rel=1e-10)
    assert got.torque_variation == pytest.approx(ref.torque_variation, rel=1e-10)
    assert got.config["policy"] == "OnlyPredict" and got.config["control_dt"] == DT


def test_a_predict_policy_is_refused_in_continuous_timing_and_unknown_keywords():
    with pytest.raises(ValueError, match="no compiled control law.*timing='sampled'"):
        evaluate(OnlyPredict(PID(control_dt=DT)), "nominal")
    with pytest.raises(ValueError, match=r"takes \['torque_limit'.*got \['max_angle'\]"):
        evaluate(OnlyPredict(PID(control_dt=DT)), "nominal", timing="sampled", max_angle=1.0)
    with pytest.raises(ValueError, match="state"):  # x0 goes through the env's checked reset
        evaluate(OnlyPredict(PID(control_dt=DT)), "nominal", timing="sampled", x0=[0, 0, 0])
    with pytest.raises(ValueError, match="or any policy with SB3's predict"):
        evaluate(object(), "nominal")


# -- the policy's own period (every kind of policy runs at the period it was built for) ----------

def test_a_compiled_policy_runs_at_its_own_control_dt():
    """`evaluate(policy, timing="sampled")` used to run a compiled kind at the scenario's
    sim_dt (1e-4 s) whatever the policy's control_dt; now it is the policy's own."""
    sc = short_scenario(0.3)
    pid = PID(control_dt=DT)
    own = evaluate(pid, sc, timing="sampled")
    assert own.config["control_dt"] == DT
    given = evaluate(pid, sc, timing="sampled", control_dt=DT)
    assert own.cof == given.cof
    # and an env episode of the same policy at its period scores the same
    assert evaluate(OnlyPredict(pid), sc, timing="sampled").cof == pytest.approx(own.cof,
                                                                                rel=1e-12)


def test_a_period_beside_the_policy_that_differs_is_an_error():
    sc = short_scenario(0.2)
    with pytest.raises(ValueError, match=r"control_dt=0\.0001 s differs from the PID's own "
                                         r"control_dt=0\.001 s"):
        evaluate(PID(control_dt=DT), sc, timing="sampled", control_dt=1e-4)
    with pytest.raises(ValueError, match="differs from the OnlyPredict's own"):
        evaluate(OnlyPredict(PID(control_dt=DT)), sc, timing="sampled", control_dt=1e-2)


def test_the_readme_route_runs_at_the_profile_period_with_a_one_period_delay():
    """The README's route: a profile made at 1e-3 s, then evaluate with deployment=."""
    from fohflc_gym.deployment import Deployment

    sc = short_scenario(0.3)
    dep = Deployment.from_profile("industrial", control_dt=DT, noise_seed=3)
    res = evaluate(PID(control_dt=DT), sc, timing="sampled", deployment=dep)
    assert res.config["control_dt"] == DT
    assert res.config["deployment"]["delay"] == DT  # one period, not ten
    # a policy at another period with that profile: refused, naming the profile and both
    with pytest.raises(ValueError, match=r"'industrial' profile was made at "
                                         r"control_dt=0\.001 s.*control_dt=0\.0001 s"):
        evaluate(PID(), sc, timing="sampled", deployment=dep)


def test_the_profile_is_a_label_outside_equality_and_records():
    from fohflc_gym.deployment import Deployment

    dep = Deployment.from_profile("industrial", control_dt=DT)
    assert dep.profile == "industrial" and dep.profile_control_dt == DT
    assert "profile" not in dep.to_dict() and "profile_control_dt" not in dep.to_dict()
    assert Deployment(**dep.to_dict()) == dep  # recorded configs still compare equal
    over = Deployment.resolve({"profile": "industrial", "delay": 0.0}, DT)
    assert over.profile == "industrial" and over.profile_control_dt is None
    with pytest.raises(ValueError, match="deployment keys must be among"):
        Deployment.coerce({"profile": "industrial"})


def test_a_delay_as_long_as_the_episode_is_refused_by_the_evaluator_and_the_objective():
    from fohflc_gym.objective import ControllerObjective

    sc = short_scenario(0.05)
    with pytest.raises(ValueError, match="delay must be shorter than the episode"):
        evaluate(PID(control_dt=DT), sc, timing="sampled", deployment={"delay": 0.05})
    with pytest.raises(ValueError, match="delay must be shorter than the episode"):
        ControllerObjective("pid", sc, "sampled", DT, deployment={"delay": 0.06})
    # one period less is a (poor) closed loop, and runs
    assert np.isfinite(evaluate(PID(control_dt=DT), sc, timing="sampled",
                                deployment={"delay": 0.049}).cof)


def test_a_policy_name_that_is_nothing_known_lists_the_valid_names(tmp_path):
    from agents.evaluation import evaluate_policies

    with pytest.raises(ValueError, match=r"unknown policy 'dqn': a controller kind \[.*'pid'.*\], "
                                         r"a shipped model \[.*'ppo'.*\] or the path of a "
                                         r"model \.zip"):
        evaluate_policies(["pid", "dqn"], "nominal", tmp_path / "out")
    assert not (tmp_path / "out").exists()  # refused before the output folder
    with pytest.raises(ValueError, match="policy file"):  # a .zip path that is not there
        evaluate_policies(["missing.zip"], "nominal", tmp_path / "out")
