"""The public interface of docs/design.md ("Public names"), as its snippet writes it."""

import numpy as np
from conftest import short_scenario


def test_spec_public_interface_snippet():
    import gymnasium as gym

    import fohflc_gym  # noqa: F401  (importing registers the envs)

    env = gym.make("fohflc_gym/TwoLinkArm-v0", scenario="nominal")
    assert env.action_space.shape == (2,)
    env = gym.make("fohflc_gym/GainTuning-v0", controller="fohflc")
    assert env.action_space.shape == (18,)

    from fohflc_gym.plant import PlantParams, forward_dynamics

    q = qd = tau = np.zeros((3, 2))
    qdd = forward_dynamics(q, qd, tau, params=PlantParams(), payload=0.56699)
    assert qdd.shape == (3, 2) and np.all(qdd[:, 0] < 0)  # the arm falls under gravity

    from fohflc_gym.fuzzy import CFOFLC_RULES, FOFLC_RULES, MamdaniFLC

    x1, x2 = np.linspace(-1, 1, 5), np.linspace(1, -1, 5)[:, None]
    y = MamdaniFLC(FOFLC_RULES)(x1, x2)
    assert y.shape == (5, 5) and MamdaniFLC(CFOFLC_RULES)(0.0, 0.0) == 0.0

    from fohflc_gym.fractional import oustaloup

    zeros, poles, gain = oustaloup(0.5, wb=1e-3, wh=1e3, n=5)
    assert len(zeros) == len(poles) == 11 and np.all(zeros < 0) and np.all(poles < 0)

    from fohflc_gym.scenarios import SCENARIOS

    assert len(SCENARIOS) == 16

    from agents import FOHFLC, IOHFLC, PID  # noqa: F401

    ctrl = FOHFLC.paper()
    x = ctrl.to_vector()
    assert FOHFLC.from_vector(x).params == ctrl.params
    action, state = ctrl.predict(np.zeros(15), None, None, True)
    assert action.shape == (2,) and state is None

    from fohflc_gym.evaluate import evaluate, evaluate_batch

    short = short_scenario(0.1)
    res = evaluate(ctrl, short)
    assert res.iae.shape == (2,) and np.isfinite(res.cof) and not res.diverged
    assert res.peak_torque.shape == (2,)
    out = evaluate_batch("fohflc", np.stack([x, x]), short)
    assert out.cof.shape == (2,) and out.iae.shape == (2, 2) and out.diverged.shape == (2,)
    samp = evaluate_batch("fohflc", x[None], short, timing="sampled", control_dt=1e-4)
    assert samp.cof.shape == (1,)

    import tuners

    assert {"cuckoo", "de", "random", "rl"} <= set(tuners.available())
    tuner = tuners.get("cuckoo")(n_nests=25, pa=0.25)
    result = tuner.minimize(lambda X: np.sum(X**2, axis=1), np.tile([-1.0, 1.0], (3, 1)),
                            budget=125, seed=0)
    assert result.x.shape == (3,) and result.fun == min(result.history.fun)
    assert len(result.history.fun) == 125
