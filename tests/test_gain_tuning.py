import gymnasium as gym
import numpy as np
import pytest
from conftest import short_scenario
from gymnasium.utils.env_checker import check_env

import fohflc_gym  # noqa: F401  (registers the envs)
from fohflc_gym.control import KINDS
from fohflc_gym.control.hybrid import FOHFLC_TABLE4
from fohflc_gym.envs.gain_tuning import GainTuningEnv
from fohflc_gym.evaluate import evaluate_batch

SHORT = short_scenario(0.2)


@pytest.mark.parametrize("controller", list(KINDS))
def test_env_checkers_and_registration(controller):
    env = gym.make("fohflc_gym/GainTuning-v0", controller=controller, scenario=SHORT)
    assert isinstance(env.unwrapped, GainTuningEnv)
    assert env.action_space.shape == (KINDS[controller].layout.dim,)
    check_env(env.unwrapped)
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    sb3_check_env(GainTuningEnv(controller, SHORT), warn=False)


def test_action_mapping_is_log_for_gains_and_linear_for_orders():
    env = GainTuningEnv("fohflc", SHORT)
    x = env.action_to_params(np.zeros(18))
    np.testing.assert_allclose(x[:14], np.sqrt(1e-4 * 300))
    np.testing.assert_allclose(x[14:], (1e-4 + 0.9999) / 2)
    bounds = KINDS["fohflc"].layout.bounds
    np.testing.assert_array_equal(env.action_to_params(-np.ones(18)), bounds[:, 0])
    np.testing.assert_array_equal(env.action_to_params(np.ones(18)), bounds[:, 1])
    paper = KINDS["fohflc"].layout.to_vector(FOHFLC_TABLE4)
    np.testing.assert_allclose(env.action_to_params(env.params_to_action(paper)), paper,
                               rtol=1e-6)


def test_reward_is_minus_log10_cof_of_the_same_controller():
    env = gym.make("fohflc_gym/GainTuning-v0", controller="fohflc", scenario=SHORT)
    obs, info = env.reset(seed=0)
    assert obs.shape == (1,) and obs[0] == 0.0 and info == {}
    paper = KINDS["fohflc"].layout.to_vector(FOHFLC_TABLE4)
    action = env.unwrapped.params_to_action(paper)
    obs, r, terminated, truncated, info = env.step(action)
    assert terminated and not truncated
    ref = evaluate_batch("fohflc", info["x"][None, :], SHORT).cof[0]
    assert info["cof"] == ref and r == pytest.approx(-np.log10(ref), rel=1e-12)
    assert info["params"]["Kp1"] == pytest.approx(FOHFLC_TABLE4.Kp1, rel=1e-6)
    assert not info["clipped"] and not info["diverged"]
    # a clipped action is the corner it was clipped to
    _, r2, _, _, info2 = env.step(np.full(18, 3.0, dtype=np.float32))
    assert info2["clipped"]
    np.testing.assert_array_equal(info2["x"], KINDS["fohflc"].layout.bounds[:, 1])


def test_bad_arguments_and_actions():
    with pytest.raises(ValueError, match="controller kind must be one of"):
        GainTuningEnv("lqr")
    with pytest.raises(ValueError, match="scenario must be a Scenario or one of"):
        GainTuningEnv("pid", "windy")
    with pytest.raises(ValueError, match="timing must be one of"):
        GainTuningEnv("pid", timing="discrete")
    for kw, match in ((dict(weights=(np.nan, 1.0)), "^weights must be"),
                      (dict(weights=(0, 0)), "^weights must be"),
                      (dict(torque_limit=-1.0), "^torque_limit must be"),
                      (dict(torque_limit="20"), "^torque_limit must be"),
                      (dict(timing="sampled", control_dt=1.5e-4), "whole multiple"),
                      (dict(options="cross"), "^options must be")):
        with pytest.raises(ValueError, match=match):
            GainTuningEnv("pid", SHORT, **kw)
    env = GainTuningEnv("pid", SHORT)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action must have shape \(6,\)"):
        env.step(np.zeros(5))
    with pytest.raises(ValueError, match="action must be finite"):
        env.step(np.array([0, 0, np.nan, 0, 0, 0]))


def test_torque_limit_defaults_to_the_env_bound():
    x = KINDS["fohflc"].layout.to_vector(FOHFLC_TABLE4)
    runs = {}
    for lim in (20.0, np.inf):
        kw = {} if lim == 20.0 else dict(torque_limit=lim)
        env = GainTuningEnv("fohflc", SHORT, timing="sampled", control_dt=1e-3, **kw)
        env.reset(seed=0)
        runs[lim] = env.step(env.params_to_action(x))[4]
        ref = evaluate_batch("fohflc", runs[lim]["x"], SHORT, "sampled", 1e-3,
                             torque_limit=lim)[0]
        assert runs[lim]["cof"] == ref.cof and runs[lim]["limit_reached"] == ref.limit_reached
    assert runs[20.0]["limit_reached"] and not runs[np.inf]["limit_reached"]


def test_sb3_trains_on_the_registered_env():
    from stable_baselines3 import PPO

    env = gym.make("fohflc_gym/GainTuning-v0", controller="pid", scenario=SHORT)
    model = PPO("MlpPolicy", env, n_steps=8, batch_size=8, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=16)
    action, _ = model.predict(np.zeros(1), deterministic=True)
    assert env.action_space.contains(np.clip(action, -1, 1))
