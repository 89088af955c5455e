"""The engine against the results of the engine it replaced (tests/data/engine_golden.json).

Speed work on the compiled core must not change what it computes: every closed loop of the file
(three kinds, both timings, four scenarios, 20 N m and unlimited, with and without early-stop
bounds) and an env episode on the held-torque path must reproduce to 1e-12 relative, with the
same divergence and early-stop flags. ``make_engine_golden.py`` beside the file says how it was
made and from which commit.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from fohflc_gym.evaluate import evaluate_batch
from fohflc_gym.scenarios import get_scenario

GOLDEN = json.loads((Path(__file__).parent / "data" / "engine_golden.json").read_text())
RTOL = 1e-12


def _close(got, want, what: str) -> None:
    got, want = np.asarray(got, dtype=float), np.asarray(want, dtype=float)
    np.testing.assert_allclose(got, want, rtol=RTOL, atol=1e-300, err_msg=what)


def _case_id(row: dict) -> str:
    bound = "bound" if row["stop_above"] is not None else "full"
    return (f"{row['kind']}-{row['scenario']}-{row['timing']}-{row['control_dt']}-"
            f"{row['torque_limit']}-{bound}")


@pytest.mark.parametrize("row", GOLDEN["closed_loop"], ids=_case_id)
def test_closed_loops_match_the_replaced_engine(row):
    X = np.asarray(GOLDEN["candidates"][row["kind"]])
    sc = get_scenario(row["scenario"]).replace(duration=GOLDEN["duration"])
    bound = None if row["stop_above"] is None else np.asarray(row["stop_above"])
    r = evaluate_batch(row["kind"], X, sc, timing=row["timing"], control_dt=row["control_dt"],
                       torque_limit=row["torque_limit"], stop_above=bound)
    np.testing.assert_array_equal(r.diverged, row["diverged"])
    np.testing.assert_array_equal(r.stopped_early, row["stopped_early"])
    _close(r.iae, row["iae"], "iae")
    _close(r.cof, row["cof"], "cof")
    _close(r.t_end, row["t_end"], "t_end")
    _close(r.peak_torque, row["peak"], "peak torque")


def test_the_golden_set_exercises_divergence_and_early_stopping():
    rows = GOLDEN["closed_loop"]
    assert sum(sum(r["diverged"]) for r in rows) > 10
    assert sum(sum(r["stopped_early"]) for r in rows) > 10
    assert {r["timing"] for r in rows} == {"continuous", "sampled"}


def test_env_episode_matches_the_replaced_engine():
    import gymnasium as gym

    import fohflc_gym  # noqa: F401

    ref = GOLDEN["env"]
    env = gym.make("fohflc_gym/TwoLinkArm-v0", scenario="dist-both", control_dt=1e-3)
    obs, _ = env.reset(seed=ref["seed"])
    observations, rewards = [obs], []
    for a in ref["actions"][:len(ref["rewards"])]:
        obs, r, _, _, _ = env.step(np.asarray(a))
        observations.append(obs)
        rewards.append(r)
    env.close()
    _close(observations, ref["observations"], "observations")
    _close(rewards, ref["rewards"], "rewards")
