"""fohflc_gym.validation and the checks evaluate/evaluate_batch/run_packed make with it."""

import inspect

import numpy as np
import pytest
from conftest import short_scenario

from agents import FOHFLC, IOHFLC, PID
from fohflc_gym import validation as check
from fohflc_gym.control import KINDS
from fohflc_gym.control.hybrid import FOHFLC_KIND, FOHFLC_TABLE4
from fohflc_gym.evaluate import evaluate, evaluate_batch, run_packed

SHORT = short_scenario(0.05)
X_PID = np.array([300.0, 300.0, 6.0, 150.0, 150.0, 3.0])
X_FOHFLC = KINDS["fohflc"].layout.to_vector(FOHFLC_TABLE4)
NOT_REAL = ["1.0", b"1", 1j, np.complex128(1.0), None, True, np.bool_(False), [1.0], object()]


# -- the validators ---------------------------------------------------------------------------

@pytest.mark.parametrize("bad", NOT_REAL + [np.nan, np.inf, -np.inf, 0.0, -1.0])
def test_real_refuses_what_python_would_coerce(bad):
    with pytest.raises(ValueError, match=r"^max_rate must be a finite number > 0 rad/s, got "):
        check.real("max_rate", bad, low=0.0, unit="rad/s")


def test_real_accepts_real_numbers_and_ranges():
    for v in (1, 1.5, np.float32(2.0), np.int64(3), np.array(4.0)):
        assert type(check.real("a", v, low=0.0)) is float
    assert check.real("a", 0.0, low=0.0, strict_low=False) == 0.0
    assert check.real("a", np.inf, low=0.0, allow_inf=True) == np.inf
    with pytest.raises(ValueError, match=r"a must be a finite number in \(0, 1\], got 1.5"):
        check.real("a", 1.5, low=0.0, high=1.0)
    with pytest.raises(ValueError, match="or inf"):
        check.real("a", -np.inf, low=0.0, allow_inf=True)


@pytest.mark.parametrize("bad", [[0, 0, 0, True], [0, "1", 0, 0], [0, None, 0, 0],
                                 [0, 1j, 0, 0], np.array([True] * 4), np.zeros(4, complex),
                                 np.array(["0"] * 4), [[0, 0], [0]], [0, 0, 0, np.nan]])
def test_array_refuses_coercible_entries(bad):
    with pytest.raises(ValueError, match="^x0 must be"):
        check.array("x0", bad, shape=(4,))


def test_array_returns_a_float64_copy():
    src = np.arange(4)
    out = check.array("x0", src, shape=(4,))
    assert out.dtype == np.float64 and out.tolist() == [0, 1, 2, 3]
    out[0] = 9
    assert src[0] == 0
    with pytest.raises(ValueError, match=r"shape \(4,\)"):
        check.array("x0", [0.0, 0.0], shape=(4,))


def test_multiple_of_is_exact_to_1e_9():
    assert check.multiple_of("series_dt", 3e-4, 1e-4) == 3  # 2.9999999999999996 steps
    assert check.control_dt(1e-3, 1e-4) == (1e-3, 10)
    for bad in (1.5e-4, 0.5e-4, 1e-4 * (1 + 1e-8), 0.0, np.nan, "2e-4", None, True):
        with pytest.raises(ValueError, match="series_dt must be"):
            check.multiple_of("series_dt", bad, 1e-4)


@pytest.mark.parametrize("bad", [(0.0, 0.0), (np.nan, 1.0), (np.inf, 1.0), (-1.0, 1.0), (1.0,),
                                 (1.0, 1.0, 1.0), ("1", 1.0), (True, 1.0), (None, 1.0),
                                 (1j, 1.0), "11"])
def test_weights(bad):
    with pytest.raises(ValueError, match="^weights must be two finite numbers >= 0, not both 0"):
        check.weights(bad)
    assert check.weights((0, 2)) == (0.0, 2.0)


@pytest.mark.parametrize("bad", ["fast", None, 1, ["sampled"]])
def test_timing(bad):
    with pytest.raises(ValueError, match="^timing must be one of"):
        check.timing(bad)


def test_one_default_torque_limit_everywhere():
    from fohflc_gym.envs._arm_config import ArmConfig
    from fohflc_gym.envs.gain_tuning import GainTuningEnv
    from fohflc_gym.envs.two_link_arm import TwoLinkArmEnv
    from fohflc_gym.envs.two_link_arm_vector import TwoLinkArmVectorEnv

    assert check.DEFAULT_TORQUE_LIMIT == 20.0
    for f in (evaluate_batch, run_packed, FOHFLC.__init__, TwoLinkArmEnv.__init__,
              TwoLinkArmVectorEnv.__init__, GainTuningEnv.__init__, ArmConfig.build):
        assert inspect.signature(f).parameters["torque_limit"].default == 20.0, f
    for pol in (FOHFLC.paper(), IOHFLC.paper(), PID()):
        assert pol.torque_limit == 20.0


# -- evaluate / evaluate_batch / run_packed ----------------------------------------------------

BAD_KWARGS = [
    ("weights", (np.nan, 1.0)), ("weights", (0.0, 0.0)), ("weights", ("1", 1.0)),
    ("max_angle", np.nan), ("max_angle", "100"), ("max_angle", -1.0), ("max_angle", True),
    ("max_rate", np.nan), ("max_rate", np.inf), ("max_rate", None), ("max_rate", 1j),
    ("series_dt", 1.5e-4), ("series_dt", np.nan), ("series_dt", "1e-4"), ("series_dt", True),
    ("sim_dt", np.nan), ("sim_dt", "1e-4"), ("sim_dt", True), ("sim_dt", 3e-4),
    ("sim_dt", -1e-4),
    ("x0", [np.nan, 0, 0, 0]), ("x0", [0, 0, 0, True]), ("x0", ["0", 0, 0, 0]),
    ("x0", [1j, 0, 0, 0]), ("x0", [0, None, 0, 0]), ("x0", [0, 0]),
    ("torque_limit", -1.0), ("torque_limit", 0.0), ("torque_limit", np.nan),
    ("torque_limit", "20"), ("torque_limit", None), ("torque_limit", True),
    ("torque_limit", 20j),
    ("return_series", 1), ("return_series", "yes"),
]


@pytest.fixture
def no_work(monkeypatch):
    """Make packing and simulating fail loudly: checks must come before any of it."""
    import fohflc_gym.evaluate as ev

    def boom(*a, **k):
        raise AssertionError("work started before the arguments were checked")

    monkeypatch.setattr(ev, "_pack_all", boom)
    monkeypatch.setattr(ev, "run_batch", boom)


@pytest.mark.parametrize("name, value", BAD_KWARGS)
def test_evaluate_batch_checks_kwargs_before_work(no_work, name, value):
    with pytest.raises(ValueError, match=f"^{name} must be"):
        evaluate_batch("pid", X_PID, SHORT, **{name: value})


@pytest.mark.parametrize("name, value", BAD_KWARGS)
def test_run_packed_checks_kwargs_before_work(name, value, monkeypatch):
    packed = [PID.controller_kind().pack(PID().params)]
    import fohflc_gym.evaluate as ev

    monkeypatch.setattr(ev, "run_batch", lambda *a: pytest.fail("simulated"))
    with pytest.raises(ValueError, match=f"^{name} must be"):
        run_packed(packed, SHORT, **{name: value})


@pytest.mark.parametrize("timing, control_dt, match", [
    ("sampled", np.nan, "control_dt"), ("sampled", "1e-3", "control_dt"),
    ("sampled", True, "control_dt"), ("sampled", 1.5e-4, "whole multiple"),
    ("sampled", 0.0, "control_dt"), (None, None, "timing"), ("fast", None, "timing"),
])
def test_evaluate_batch_checks_timing_and_control_dt(no_work, timing, control_dt, match):
    with pytest.raises(ValueError, match=match):
        evaluate_batch("pid", X_PID, SHORT, timing, control_dt)


@pytest.mark.parametrize("bad", ["1", True, None, 1j])
def test_evaluate_batch_refuses_non_real_parameter_entries(no_work, bad):
    x = X_PID.tolist()
    x[2] = bad
    with pytest.raises(ValueError, match="^X must be"):
        evaluate_batch("pid", [x], SHORT)
    with pytest.raises(ValueError, match="^X must be"):
        evaluate_batch("pid", np.array([x], dtype=object), SHORT)


def test_evaluate_batch_refuses_bad_options_and_evaluate_a_bad_x0(no_work):
    with pytest.raises(ValueError, match="^options must be an OperatorOptions"):
        evaluate_batch("fohflc", X_FOHFLC, SHORT, options={"coupling": "same"})
    with pytest.raises(ValueError, match="^x0 must be"):
        evaluate(PID(), SHORT, x0=[0, 0, 0, "1"])
    with pytest.raises(ValueError, match="^torque_limit must be"):
        evaluate(PID(), SHORT, torque_limit=-1.0)


def test_series_dt_is_a_whole_multiple_of_the_control_step():
    res = evaluate_batch("pid", X_PID, SHORT, return_series=True, series_dt=3e-4)
    np.testing.assert_allclose(np.diff(res.t), 3e-4, rtol=1e-12)
    res = evaluate_batch("pid", X_PID, SHORT, "sampled", 1e-3, return_series=True,
                         series_dt=2e-3)
    np.testing.assert_allclose(np.diff(res.t), 2e-3, rtol=1e-12)
    with pytest.raises(ValueError, match="series_dt must be a whole multiple .* control step"):
        evaluate_batch("pid", X_PID, SHORT, "sampled", 1e-3, return_series=True,
                       series_dt=1.5e-3)


def test_cof_is_the_elementwise_weighted_sum():
    w = (0.3, 0.7)
    res = evaluate_batch("fohflc", np.stack([X_FOHFLC, X_FOHFLC * 0.5]), SHORT, weights=w)
    np.testing.assert_array_equal(res.cof, res.iae[:, 0] * w[0] + res.iae[:, 1] * w[1])
    assert res.config["weights"] == [0.3, 0.7]


def test_default_torque_limit_and_limit_reached():
    # Sampled at 1 ms, the paper's FOHFLC asks for ~330 N m: the default 20 N m clips it.
    pol = FOHFLC.paper(control_dt=1e-3)
    lim = evaluate(pol, SHORT, "sampled", 1e-3)
    assert lim.limit_reached and lim.config["torque_limit"] == 20.0
    assert np.max(lim.peak_torque) <= 20.0
    assert lim.to_dict()["limit_reached"] is True
    free = evaluate(pol, SHORT, "sampled", 1e-3, torque_limit=np.inf)
    assert not free.limit_reached and free.config["torque_limit"] == np.inf
    assert np.max(free.peak_torque) > 100.0
    assert free.to_dict()["limit_reached"] is False
    # run_packed's sampled loop clips at its own default too, whatever the packed clip.
    out = run_packed([FOHFLC_KIND.pack(FOHFLC_TABLE4, torque_limit=np.inf)], SHORT, "sampled", 1e-3)
    assert out.limit_reached.tolist() == [True] and np.max(out.peak_torque) <= 20.0
    batch = evaluate_batch("pid", np.stack([X_PID, X_PID * 1e-3]), SHORT, "sampled", 1e-3)
    assert batch.limit_reached.tolist() == [True, False]
    assert batch[1].limit_reached is False
