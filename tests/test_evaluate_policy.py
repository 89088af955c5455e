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
    with pytest.raises(ValueError, match=r"takes \['torque_limit'.*got \['x0'\]"):
        evaluate(OnlyPredict(PID(control_dt=DT)), "nominal", timing="sampled", x0=[0, 0, 0, 0])
    with pytest.raises(ValueError, match="or any policy with SB3's predict"):
        evaluate(object(), "nominal")
