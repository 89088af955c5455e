import gymnasium as gym
import numpy as np
import pytest
from _helpers import lockstep
from gymnasium.utils.env_checker import check_env

import fohflc_gym  # noqa: F401  (registers the envs)
from agents import PID
from fohflc_gym import metrics
from fohflc_gym.envs import TwoLinkArmEnv, TwoLinkArmVectorEnv
from fohflc_gym.episode import rollout

ENV_ID = "fohflc_gym/TwoLinkArm-v0"


def test_gymnasium_and_sb3_env_checkers():
    check_env(TwoLinkArmEnv(render_mode="rgb_array"), skip_render_check=False)
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    sb3_check_env(TwoLinkArmEnv(), warn=False)
    env = gym.make(ENV_ID, scenario="dist-both")
    assert env.unwrapped.scenario.name == "dist-both"


def test_same_seed_same_episode():
    def play(seed):
        env = gym.make(ENV_ID, control_dt=0.01, reset_noise_scale=0.05)
        obs, _ = env.reset(seed=seed)
        rng = np.random.default_rng(1)
        out = [obs]
        for _ in range(50):
            obs, r, *_ = env.step(rng.uniform(-2, 2, 2))
            out.append(np.append(obs, r))
        return np.concatenate(out)

    np.testing.assert_array_equal(play(3), play(3))
    assert not np.array_equal(play(3), play(4))


def test_return_equals_minus_cof_from_metrics():
    # At control_dt = sim_dt the observations are the whole error series on the RK4 grid.
    env = gym.make(ENV_ID, control_dt=1e-4, scenario="dist-link2")
    ep = rollout(PID(), env, seed=0)
    assert len(ep.t) == 40001 and ep.t[-1] == pytest.approx(4.0)
    iae = metrics.iae(ep.t, ep.e)
    assert ep.ret == pytest.approx(-metrics.cof(iae), rel=1e-12)
    assert ep.ret == pytest.approx(-ep.info["cof"], rel=1e-12)
    np.testing.assert_allclose(ep.info["iae"], iae, rtol=1e-12)
    # Coarser control: the return is still -COF of the fine (sim_dt) error, summed over steps.
    env = gym.make(ENV_ID, control_dt=1e-3)
    ep = rollout(PID(control_dt=1e-3), env, seed=0)
    assert ep.ret == pytest.approx(-float(np.sum(ep.info["iae"])), rel=1e-12)


def test_vector_env_matches_single_envs_step_for_step():
    n, kw = 5, dict(control_dt=0.05, reset_noise_scale=0.1, torque_limit=3.0)
    vec = gym.make_vec(ENV_ID, num_envs=n, vectorization_mode="vector_entry_point", **kw)
    assert isinstance(vec.unwrapped, TwoLinkArmVectorEnv)
    singles = [gym.make(ENV_ID, **kw) for _ in range(n)]
    vobs, _ = vec.reset(seed=10)
    # an int seed: sub-env i's generator is the i-th child of SeedSequence(10)
    for e, child in zip(singles, np.random.SeedSequence(10).spawn(n), strict=True):
        e.unwrapped.np_random = np.random.Generator(np.random.PCG64(child))
    sobs = np.stack([e.reset()[0] for e in singles])
    np.testing.assert_array_equal(vobs, sobs)
    actions = np.random.default_rng(0).uniform(-4, 4, (200, n, 2))  # 80 steps an episode
    seen_reset = 0
    for i, (vo, vr, vte, vtr, vinfo), (o, r, te, tr, info), reset in lockstep(vec, singles,
                                                                               actions):
        if reset:
            seen_reset += 1
        else:
            assert vinfo["saturated"][i].tolist() == info["saturated"].tolist()
            assert vinfo["effort"][i] == info["effort"]
            assert vinfo["torque_variation"][i] == info["torque_variation"]
        np.testing.assert_array_equal(vo, o)
        assert vr == r and vte == te and vtr == tr
    assert seen_reset >= 2 * n


def test_vector_env_uses_parallel_kernel_consistently():
    kw = dict(control_dt=1e-3, reset_noise_scale=0.05)
    big = TwoLinkArmVectorEnv(num_envs=64, **kw)
    small = TwoLinkArmVectorEnv(num_envs=1, **kw)
    big.reset(seed=0)
    small.reset(seed=0)
    a = np.full((64, 2), 1.5)
    for _ in range(20):
        ob, rb, *_ = big.step(a)
        os_, rs, *_ = small.step(a[:1])
    np.testing.assert_array_equal(ob[0], os_[0])
    assert rb[0] == rs[0]


def test_divergence_terminates_with_finite_penalty():
    env = gym.make(ENV_ID, control_dt=1e-3, torque_limit=np.inf, max_rate=50.0)
    env.reset(seed=0)
    ret, info, steps = 0.0, {}, 0
    while True:
        obs, r, te, tr, info = env.step(np.array([500.0, -500.0]))
        ret += r
        steps += 1
        if te or tr:
            break
    assert te and not tr and info["diverged"]
    assert np.all(np.isfinite(obs))
    assert ret == pytest.approx(-metrics.divergence_penalty(info["t"], 4.0))
    assert 1e4 < -ret < 2e4 and steps < 4000
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(2))


def test_saturation_reported_and_reset_options():
    env = gym.make(ENV_ID, torque_limit=2.0)
    env.reset(options={"scenario": "m2+5%", "state": [0.1, 0.2, 0.0, 0.0]})
    assert env.unwrapped.scenario.name == "m2+5%"
    np.testing.assert_allclose(env.unwrapped.state, [0.1, 0.2, 0.0, 0.0])
    _, _, _, _, info = env.step(np.array([5.0, -1.0]))
    assert info["saturated"].tolist() == [True, False]
    np.testing.assert_allclose(info["torque"], [2.0, -1.0])


def test_render_rgb_array():
    env = gym.make(ENV_ID, render_mode="rgb_array")
    env.reset(seed=0)
    env.step(np.zeros(2))
    img = env.render()
    assert img.dtype == np.uint8 and img.ndim == 3 and img.shape[2] == 3
    assert img.std() > 0


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(scenario="nope"), "scenario"),
        (dict(sim_dt=-1e-4), "sim_dt"),
        (dict(sim_dt=0.0), "sim_dt"),
        (dict(control_dt=0.0), "control_dt"),
        (dict(control_dt=1.5e-4), "whole multiple"),
        (dict(torque_limit=-1.0), "torque_limit"),
        (dict(weights=(1.0,)), "weights"),
        (dict(render_mode="human"), "render_mode"),
    ],
)
def test_bad_constructor_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        TwoLinkArmEnv(**kwargs)


def test_bad_actions_and_options():
    env = TwoLinkArmEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action must have shape"):
        env.step(np.zeros(3))
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([np.nan, 0.0]))
    with pytest.raises(ValueError, match="state"):
        env.reset(options={"state": [0.0, 0.0]})
    with pytest.raises(ValueError, match="scenario"):
        env.reset(options={"scenario": "unknown"})
    vec = TwoLinkArmVectorEnv(num_envs=3)
    vec.reset(seed=0)
    with pytest.raises(ValueError, match=r"action must have shape \(3, 2\)"):
        vec.step(np.zeros((2, 2)))
    with pytest.raises(ValueError, match="num_envs"):
        TwoLinkArmVectorEnv(num_envs=0)


def test_negative_masses_rejected():
    from fohflc_gym.plant import PlantParams
    from fohflc_gym.scenarios import Scenario

    with pytest.raises(ValueError, match="m2"):
        Scenario("bad", plant=PlantParams(m2=-0.1))


def test_vector_env_same_step_autoreset():
    kw = dict(control_dt=0.1, torque_limit=3.0)
    vec = TwoLinkArmVectorEnv(num_envs=2, autoreset_mode="same_step", **kw)
    single = TwoLinkArmEnv(**kw)
    vec.reset(seed=0)
    single.reset(seed=0)
    a = np.array([[1.0, 0.5], [1.0, 0.5]])
    for step in range(40):
        obs, r, te, tr, infos = vec.step(a)
        o, rs, tes, trs, info = single.step(a[0])
        assert r[0] == rs and tr[0] == trs
        if step < 39:
            np.testing.assert_array_equal(obs[0], o)
    assert tr.all() and infos["_final_obs"].all()
    np.testing.assert_array_equal(infos["final_obs"][0], o)
    assert infos["final_info"]["cof"][0] == info["cof"]
    assert infos["final_info"]["effort"][0] == info["effort"] > 0
    assert infos["final_info"]["torque_variation"][0] == info["torque_variation"] > 0
    assert infos["effort"][0] == info["effort"]  # the ended episode's, as iae and cof
    assert np.all(obs[:, 14] == 0.0)  # already reset
    with pytest.raises(ValueError, match="autoreset_mode"):
        TwoLinkArmVectorEnv(num_envs=2, autoreset_mode="later")


NOT_REAL = ["1e-3", 1j, True, np.nan, [1e-3]]


@pytest.mark.parametrize("name", ["control_dt", "sim_dt", "torque_limit", "max_angle",
                                  "max_rate", "reset_noise_scale"])
@pytest.mark.parametrize("bad", NOT_REAL)
def test_constructor_refuses_non_numbers(name, bad):
    for make in (TwoLinkArmEnv, lambda **kw: TwoLinkArmVectorEnv(num_envs=2, **kw)):
        with pytest.raises(ValueError, match=f"^{name} must be"):
            make(**{name: bad})


@pytest.mark.parametrize("kwargs, match", [
    (dict(control_dt=None), "^control_dt must be"), (dict(torque_limit=None), "^torque_limit"),
    (dict(max_rate=None), "^max_rate"), (dict(weights=(np.nan, 1.0)), "^weights"),
    (dict(weights=(True, 1.0)), "^weights"), (dict(weights=("1", "1")), "^weights"),
    (dict(weights=(0.0, 0.0)), "^weights"), (dict(gravity=5), "^gravity must be"),
    (dict(reset_noise_scale=-0.1), "^reset_noise_scale"),
])
def test_constructor_refuses_bad_values(kwargs, match):
    with pytest.raises(ValueError, match=match):
        TwoLinkArmEnv(**kwargs)
    with pytest.raises(ValueError, match=match):
        TwoLinkArmVectorEnv(num_envs=2, **kwargs)


@pytest.mark.parametrize("bad", [True, 2.0, "2", None, 0])
def test_vector_env_num_envs_is_an_integer(bad):
    with pytest.raises(ValueError, match="^num_envs must be an integer >= 1"):
        TwoLinkArmVectorEnv(num_envs=bad)


BAD_RESETS = [
    {"scenario": "dist-both", "state": [np.nan, 0.0, 0.0, 0.0]},
    {"scenario": "dist-both", "state": [0.0, 0.0, 0.0, True]},
    {"scenario": "dist-both", "state": ["0", 0.0, 0.0, 0.0]},
    {"scenario": "dist-both", "state": [0.0, 0.0]},
    {"scenario": "nowhere", "state": [0.1, 0.0, 0.0, 0.0]},
    {"scenario": "dist-both", "noise": 0.1},
    ["scenario", "dist-both"],
]


def _play(env, n=5):
    a = np.array([1.0, -0.5])
    if isinstance(env, TwoLinkArmVectorEnv):
        a = np.tile(a, (env.num_envs, 1))
    out = []
    for _ in range(n):
        obs, r, *_ = env.step(a)
        out.append(np.append(np.ravel(obs), r))
    return np.concatenate(out)


@pytest.mark.parametrize("bad", BAD_RESETS)
@pytest.mark.parametrize("vector", [False, True])
def test_failed_reset_leaves_the_env_as_it_was(bad, vector):
    def make():
        kw = dict(scenario="nominal", control_dt=1e-3, reset_noise_scale=0.01)
        env = TwoLinkArmVectorEnv(num_envs=2, **kw) if vector else TwoLinkArmEnv(**kw)
        env.reset(seed=1)
        _play(env, 3)
        return env

    ref, env = make(), make()
    with pytest.raises(ValueError, match="options|scenario|state"):
        env.reset(seed=7, options=bad)
    assert env.config == ref.config and env.config.scenario.name == "nominal"
    if vector:
        np.testing.assert_array_equal(env._x, ref._x)
        np.testing.assert_array_equal(env._k, ref._k)
    else:
        assert env.scenario.name == "nominal" and env.t == ref.t
        np.testing.assert_array_equal(env.state, ref.state)
    np.testing.assert_array_equal(env._obs, ref._obs)
    # The running episode goes on as if nothing happened, and so does the generator.
    np.testing.assert_array_equal(_play(env), _play(ref))
    np.testing.assert_array_equal(env.reset()[0], ref.reset()[0])


def test_unknown_reset_option_lists_the_allowed_keys():
    for env in (TwoLinkArmEnv(), TwoLinkArmVectorEnv(num_envs=2)):
        with pytest.raises(ValueError, match=r"options keys must be among \['scenario', "
                                             r"'state'\], got \['seed'\]"):
            env.reset(options={"seed": 3})
        with pytest.raises(ValueError, match="options must be a dict"):
            env.reset(options="dist-both")
        env.reset(options={"scenario": "dist-both", "state": None})
        assert env.config.scenario.name == "dist-both"


@pytest.mark.parametrize("conditions", [{}, {"torque_rate_limit": 200.0,
                                             "encoder_resolution": 1e-4,
                                             "sensor_noise": (1e-4, 1e-3), "delay": 1e-3}])
def test_info_effort_and_variation_are_the_sampled_engines(conditions):
    # the episode so far, accumulated as the sampled engine does: bit for bit evaluate's
    from conftest import short_scenario

    from agents import FOHFLC
    from fohflc_gym.deployment import Deployment
    from fohflc_gym.evaluate import evaluate

    sc = short_scenario(0.3)
    for pol in (PID(control_dt=1e-3), FOHFLC.paper(control_dt=1e-3)):
        env = gym.make(ENV_ID, scenario=sc, control_dt=1e-3, **conditions)
        obs, info = env.reset(seed=3)
        assert info["effort"] == 0.0 and info["torque_variation"] == 0.0
        ep = rollout(pol, env, seed=3)
        dep = Deployment(**conditions, noise_seed=3) if conditions else None
        r = evaluate(pol, sc, timing="sampled", control_dt=1e-3, deployment=dep)
        assert ep.info["effort"] == r.effort and ep.info["torque_variation"] == r.torque_variation
        # the definitions: int (tau1^2 + tau2^2) dt of the held torque, sum |tau_k - tau_k-1|
        tau = ep.tau[:-1]
        assert ep.info["effort"] == pytest.approx(np.sum(tau ** 2) * 1e-3, rel=1e-12)
        tv = np.abs(np.diff(np.vstack([np.zeros(2), tau]), axis=0)).sum()
        assert ep.info["torque_variation"] == pytest.approx(tv, rel=1e-12)


def test_single_env_takes_deployment_like_the_vector_env():
    """``deployment=``: a profile name (resolved at control_dt), a dict for Deployment.resolve
    or a Deployment, the same conditions as the individual arguments; not both."""
    from fohflc_gym.deployment import Deployment

    dt = 1e-3
    want = Deployment.from_profile("industrial", dt)
    for spec in ("industrial", {"profile": "industrial"}, want):
        env = TwoLinkArmEnv(control_dt=dt, deployment=spec)
        assert env.config.deployment == want
    env = TwoLinkArmEnv(control_dt=dt, deployment={"profile": "hobby", "delay": 3 * dt})
    assert env.config.deployment.delay == 3 * dt
    ref = TwoLinkArmEnv(control_dt=dt, torque_rate_limit=want.torque_rate_limit,
                        encoder_resolution=want.encoder_resolution,
                        sensor_noise=want.sensor_noise, delay=want.delay)
    a, b = gym.make("fohflc_gym/TwoLinkArm-v0", control_dt=dt, deployment="industrial"), ref
    oa, _ = a.reset(seed=3)
    ob, _ = b.reset(seed=3)
    for _ in range(20):
        assert np.array_equal(oa, ob)
        oa, *_ = a.step(np.array([1.0, -0.5]))
        ob, *_ = b.step(np.array([1.0, -0.5]))
    with pytest.raises(ValueError, match="deployment= and the individual conditions"):
        TwoLinkArmEnv(control_dt=dt, deployment="industrial", delay=0.01)
    with pytest.raises(ValueError, match="profile must be one of"):
        TwoLinkArmEnv(control_dt=dt, deployment="lab")
