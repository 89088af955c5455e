"""The lane backend (fohflc_gym.backend) against the numba engine, bit for bit.

Every covered kind, both timings, the deployment conditions, divergence and early stopping per
lane, odd batch sizes (lanes refilled as runs end) and one or two threads must give the very
numbers of the numba engine: not close, equal (NaN where NaN). What is not covered runs on numba
and says so in ``config["backend"]``. Skipped with the reason where no C++ compiler is present.
"""

from __future__ import annotations

import json
from pathlib import Path

import numba
import numpy as np
import pytest

from fohflc_gym import backend as lanes
from fohflc_gym.control import get_kind
from fohflc_gym.control.options import OperatorOptions
from fohflc_gym.deployment import Deployment
from fohflc_gym.evaluate import evaluate_batch
from fohflc_gym.objective import ControllerObjective
from fohflc_gym.scenarios import get_scenario

needs_lanes = pytest.mark.skipif(not lanes.available(),
                                 reason=f"lane backend unavailable: {lanes.status()['error']}")

GOLDEN = json.loads((Path(__file__).parent / "data" / "engine_golden.json").read_text())
FIELDS = ("iae", "cof", "t_end", "peak_torque", "diverged", "stopped_early", "effort",
          "torque_variation")


def _same(a, b) -> None:
    assert b.config["backend"] == "c", b.config["backend"]
    assert a.config["backend"] == "numba"
    for f in FIELDS:
        np.testing.assert_array_equal(getattr(b, f), getattr(a, f), err_msg=f)


def _both(kind, X, sc, **kw):
    return (evaluate_batch(kind, X, sc, backend="numba", **kw),
            evaluate_batch(kind, X, sc, backend="c", **kw))


def _random(kind: str, n: int, seed: int) -> np.ndarray:
    lo, hi = get_kind(kind).layout.bounds.T
    u = np.random.default_rng(seed).random((n, lo.size))
    log = get_kind(kind).layout.log_scale
    return np.where(log, np.exp(np.log(lo) + u * (np.log(hi) - np.log(lo))), lo + u * (hi - lo))


def test_the_covered_kernels_and_timings():
    assert lanes.COVERED == {("hybrid", "continuous"), ("hybrid", "sampled"),
                             ("pid", "continuous"), ("pid", "sampled"),
                             ("model", "continuous"), ("model", "sampled")}


def _case_id(row: dict) -> str:
    bound = "bound" if row["stop_above"] is not None else "full"
    return (f"{row['kind']}-{row['scenario']}-{row['timing']}-{row['control_dt']}-"
            f"{row['torque_limit']}-{bound}")


@needs_lanes
@pytest.mark.parametrize("row", GOLDEN["closed_loop"][::3], ids=_case_id)
def test_golden_closed_loops_bit_for_bit(row):
    X = np.asarray(GOLDEN["candidates"][row["kind"]])
    sc = get_scenario(row["scenario"]).replace(duration=GOLDEN["duration"])
    bound = None if row["stop_above"] is None else np.asarray(row["stop_above"])
    a, b = _both(row["kind"], X, sc, timing=row["timing"], control_dt=row["control_dt"],
                 torque_limit=row["torque_limit"], stop_above=bound)
    _same(a, b)
    np.testing.assert_allclose(b.cof, row["cof"], rtol=1e-12, atol=1e-300)


@needs_lanes
@pytest.mark.parametrize("kind", ["fohflc", "iohflc", "pid"])
@pytest.mark.parametrize("timing,control_dt,profile", [
    ("continuous", None, None), ("sampled", 1e-3, None), ("sampled", 1e-3, "industrial"),
    ("sampled", 2e-3, "hobby"), ("sampled", 1e-4, None)])
def test_random_batches_bit_for_bit(kind, timing, control_dt, profile):
    sc = get_scenario("dist-both").replace(duration=0.3)
    X = _random(kind, 19, seed=len(kind) + round((control_dt or 0) * 1e4))
    dep = None if profile is None else Deployment.from_profile(profile, control_dt)
    full = evaluate_batch(kind, X, sc, timing=timing, control_dt=control_dt, deployment=dep,
                          backend="numba")
    # bounds that stop some runs part way (and none below zero, which would stop all at once)
    bound = np.where(np.arange(19) % 3 == 0, np.inf, 0.6 * full.cof)
    a, b = _both(kind, X, sc, timing=timing, control_dt=control_dt, deployment=dep,
                 stop_above=bound)
    _same(a, b)
    assert 0 < b.stopped_early.sum() < 19


@needs_lanes
@pytest.mark.parametrize("options", [
    OperatorOptions(coupling="same", pi_form="integral"), OperatorOptions(n=2),
    OperatorOptions(pi_form="integral", integral="plain")], ids=["same-integral", "n2", "plain"])
@pytest.mark.parametrize("timing", ["continuous", "sampled"])
def test_operator_options_bit_for_bit(options, timing):
    sc = get_scenario("m1m2+5%").replace(duration=0.2)
    X = _random("fohflc", 9, seed=3)
    a, b = _both("fohflc", X, sc, timing=timing, control_dt=1e-3 if timing == "sampled" else None,
                 options=options, torque_limit=np.inf)
    _same(a, b)


@needs_lanes
@pytest.mark.parametrize("timing", ["continuous", "sampled"])
def test_divergence_and_early_stop_per_lane(timing):
    """Lanes of one vector end at different steps (diverged, stopped, full) and are refilled."""
    sc = get_scenario("nominal").replace(duration=0.4)
    X = _random("fohflc", 21, seed=11)
    spec = get_kind("fohflc")
    good = spec.layout.to_vector(spec.default_params)
    lo, hi = spec.layout.bounds.T
    X[::2] = np.clip(good * np.random.default_rng(1).uniform(0.9, 1.1, (11, good.size)), lo, hi)
    # a tight angle bound: the runs that swing beyond it diverge, each at its own step
    kw = dict(timing=timing, control_dt=2e-4 if timing == "sampled" else None,
              torque_limit=np.inf if timing == "continuous" else 20.0, max_angle=0.5)
    full = evaluate_batch("fohflc", X, sc, backend="numba", **kw)
    bound = np.where(np.arange(21) % 4 == 0, 0.5 * full.cof, np.inf)
    a, b = _both("fohflc", X, sc, stop_above=bound, **kw)
    _same(a, b)
    assert b.diverged.any() and b.stopped_early.any()
    assert len(set(b.t_end.tolist())) > 3


@needs_lanes
@pytest.mark.parametrize("n", [1, 7, 9, 17])
def test_batch_sizes_and_threads(n):
    sc = get_scenario("nominal").replace(duration=0.1)
    X = _random("iohflc", n, seed=n)
    ref = evaluate_batch("iohflc", X, sc, backend="numba")
    threads = numba.get_num_threads()
    try:
        for t in {1, threads}:
            numba.set_num_threads(t)
            _same(ref, evaluate_batch("iohflc", X, sc, backend="c"))
    finally:
        numba.set_num_threads(threads)


def test_uncovered_runs_fall_back_to_numba(monkeypatch):
    """What the backend does not run goes to numba and says why (a kernel taken out of
    `COVERED` stands in; tests/test_new_law.py runs one it does not transcribe, SMC)."""
    sc = get_scenario("nominal").replace(duration=0.1)
    X = np.asarray([get_kind("ctc").layout.to_vector(get_kind("ctc").default_params)])
    monkeypatch.setattr(lanes, "COVERED", lanes.COVERED - {("model", "continuous")})
    r = evaluate_batch("ctc", X, sc, backend="c")
    assert r.config["backend"] == "numba (kernel 3 in continuous timing is not covered)"
    ref = evaluate_batch("ctc", X, sc, backend="numba")
    np.testing.assert_array_equal(r.cof, ref.cof)
    monkeypatch.undo()


def test_backend_selection(monkeypatch):
    assert lanes.resolve("numba") == "numba"
    assert lanes.resolve("simd") == lanes.resolve("C") == lanes.resolve("auto") == "c"
    monkeypatch.setenv("FOHFLC_BACKEND", "numba")
    assert lanes.resolve(None) == "numba"
    sc = get_scenario("nominal").replace(duration=0.05)
    assert evaluate_batch("pid", _random("pid", 1, 0), sc).config["backend"] == "numba"
    monkeypatch.setenv("FOHFLC_BACKEND", "")
    assert lanes.resolve(None) == "c"
    monkeypatch.setenv("FOHFLC_BACKEND", "gpu")
    with pytest.raises(ValueError, match="FOHFLC_BACKEND must be one of"):
        evaluate_batch("pid", _random("pid", 1, 0), sc)
    monkeypatch.delenv("FOHFLC_BACKEND")
    with pytest.raises(ValueError, match="backend must be one of"):
        evaluate_batch("pid", _random("pid", 1, 0), sc, backend="fast")
    with pytest.raises(ValueError, match="backend must be one of"):
        ControllerObjective("pid", backend="fast")


@needs_lanes
def test_objective_takes_the_backend():
    sc = get_scenario("nominal").replace(duration=0.2)
    X = _random("fohflc", 5, seed=2)
    a = ControllerObjective("fohflc", sc, backend="numba")
    b = ControllerObjective("fohflc", sc, backend="c")
    bound = np.full(5, 0.01)
    np.testing.assert_array_equal(a(X), b(X))
    for x, y in zip(a(X, bound), b(X, bound), strict=True):
        np.testing.assert_array_equal(x, y)
    assert b.describe() == a.describe()  # the backend changes no number: not a condition


def test_no_compiler_falls_back_with_one_warning(monkeypatch, tmp_path):
    monkeypatch.setenv("CXX", str(tmp_path / "no-such-compiler"))
    monkeypatch.setenv("FOHFLC_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(lanes, "_lib", None)
    monkeypatch.setattr(lanes, "_tried", False)
    monkeypatch.setattr(lanes, "_load_error", None)
    sc = get_scenario("nominal").replace(duration=0.05)
    with pytest.warns(RuntimeWarning, match="lane backend unavailable") as rec:
        r = evaluate_batch("pid", _random("pid", 2, 0), sc, backend="c")
        evaluate_batch("pid", _random("pid", 2, 0), sc, backend="c")
    assert len(rec) == 1
    assert r.config["backend"] == "numba (lane backend unavailable)"
    assert lanes.status()["available"] is False


@needs_lanes
def test_build_is_cached_by_digest(monkeypatch, tmp_path):
    monkeypatch.setenv("FOHFLC_CACHE_DIR", str(tmp_path))
    lib = lanes._build()
    files = list(tmp_path.glob("fohflc_lanes-*.so"))
    assert len(files) == 1 and lib.fohflc_lanes_width() in (4, 8)
    stamp = files[0].stat().st_mtime_ns
    lanes._build()  # found, not rebuilt
    assert files[0].stat().st_mtime_ns == stamp
    assert not [p for p in tmp_path.iterdir() if p not in files]  # no temporary left behind


@needs_lanes
@pytest.mark.parametrize("timing", ["continuous", "sampled"])
def test_mixed_section_counts_in_one_vector(timing):
    """An order of exactly 1 has no sections (gamma: the measured rate; delta: the identity),
    so lanes of one vector carry different numbers of sections."""
    X = _random("fohflc", 11, seed=5)
    names = list(get_kind("fohflc").layout.names)
    X[::2, names.index("gamma1")] = 1.0
    X[::3, names.index("delta2")] = 1.0
    sc = get_scenario("nominal").replace(duration=0.2)
    a, b = _both("fohflc", X, sc, timing=timing,
                 control_dt=1e-3 if timing == "sampled" else None)
    _same(a, b)


@needs_lanes
@pytest.mark.parametrize("kind", ["fohflc", "pid"])
def test_initial_state_weights_and_a_partial_last_sample(kind):
    """x0, COF weights and an episode that ends 5 RK4 steps into a control period."""
    sc = get_scenario("b11b21+5%").replace(duration=0.2005)
    X = _random(kind, 10, seed=9)
    kw = dict(x0=(0.01, -0.02, 0.0, 0.1), weights=(0.3, 0.7), torque_limit=15.0)
    for timing, dt in (("continuous", None), ("sampled", 1e-3)):
        a, b = _both(kind, X, sc, timing=timing, control_dt=dt, **kw)
        _same(a, b)
        assert b.t_end.max() == pytest.approx(0.2005)


@needs_lanes
@pytest.mark.parametrize("kind", ["fohflc", "pid", "ctc"])
@pytest.mark.parametrize("timing", ["continuous", "sampled"])
def test_recorded_series_bit_for_bit(kind, timing):
    """Series every control step and every 4th, runs that end (diverge, stop) part way."""
    sc = get_scenario("dist-link2").replace(duration=0.2)
    X = _random(kind, 9, seed=4)
    dt = 1e-3 if timing == "sampled" else None
    full = evaluate_batch(kind, X, sc, timing=timing, control_dt=dt, backend="numba")
    bound = np.where(np.arange(9) % 2 == 0, 0.5 * full.cof, np.inf)
    for series_dt in (None, 4 * (dt or sc.sim_dt)):
        a, b = _both(kind, X, sc, timing=timing, control_dt=dt, return_series=True,
                     series_dt=series_dt, stop_above=bound, max_angle=1.0)
        _same(a, b)
        np.testing.assert_array_equal(b.e, a.e)
        np.testing.assert_array_equal(b.tau, a.tau)
        assert np.isfinite(b.e).any() and np.isnan(b.e).any()  # the stopped runs' tails


@needs_lanes
@pytest.mark.parametrize("kind", ["ctc", "pd-gravity"])
@pytest.mark.parametrize("timing,profile", [("continuous", None), ("sampled", None),
                                            ("sampled", "industrial")])
@pytest.mark.parametrize("oracle", [False, True], ids=["designer", "oracle"])
def test_model_based_kinds_bit_for_bit(kind, timing, profile, oracle):
    """The designer's model per lane, and the oracle's: the scenario's own payload schedule."""
    import dataclasses

    from fohflc_gym.control.model_based import DesignerModel

    sc = get_scenario("dist-both").replace(duration=0.3)
    template = get_kind(kind).default_params
    if oracle:
        template = dataclasses.replace(template, model=DesignerModel.exact(sc))
    X = _random(kind, 11, seed=len(kind))
    dt = 1e-3 if timing == "sampled" else None
    dep = None if profile is None else Deployment.from_profile(profile, dt)
    a, b = _both(kind, X, sc, timing=timing, control_dt=dt, deployment=dep, template=template)
    _same(a, b)


@needs_lanes
@pytest.mark.parametrize("source", ["rate", "angle"])
@pytest.mark.parametrize("timing", ["continuous", "sampled"])
def test_derivative_sources_bit_for_bit(source, timing):
    X = _random("fohflc", 9, seed=6)
    names = list(get_kind("fohflc").layout.names)
    X[::3, names.index("gamma2")] = 1.0  # an exact derivative beside fractional ones
    sc = get_scenario("nominal").replace(duration=0.2)
    a, b = _both("fohflc", X, sc, timing=timing,
                 control_dt=1e-3 if timing == "sampled" else None,
                 options=OperatorOptions(derivative_source=source))
    _same(a, b)


@needs_lanes
@pytest.mark.parametrize("kind", ["fohflc", "pid", "ctc"])
@pytest.mark.parametrize("cutoff", [500.0, np.inf])
def test_encoder_velocity_bit_for_bit(kind, cutoff):
    """The rates from the low-passed difference of the measured angles."""
    import dataclasses

    sensor = Deployment.from_profile("industrial", 1e-3)
    dep = dataclasses.replace(sensor, velocity="encoder-filter", velocity_cutoff=cutoff)
    sc = get_scenario("dist-both").replace(duration=0.3)
    X = _random(kind, 9, seed=8)
    # FOHFLC reads the rates through its derivative slots only with the rate source
    kw = {"options": OperatorOptions(derivative_source="rate")} if kind == "fohflc" else {}
    a, b = _both(kind, X, sc, timing="sampled", control_dt=1e-3, deployment=dep, **kw)
    _same(a, b)
    other = evaluate_batch(kind, X, sc, timing="sampled", control_dt=1e-3, deployment=sensor,
                           backend="c", **kw)
    assert not np.array_equal(other.cof, b.cof)  # the filter's rates were used


@needs_lanes
@pytest.mark.parametrize("kind", ["fohflc", "pid", "ctc"])
@pytest.mark.parametrize("delay", [1, 3])
def test_the_predictor_bit_for_bit(kind, delay):
    """The delayed measurement advanced over the delay on the designer's model, per lane."""
    import dataclasses

    dep = dataclasses.replace(Deployment.from_profile("industrial", 1e-3), predictor="model",
                              delay=delay * 1e-3, profile=None, profile_control_dt=None)
    sc = get_scenario("dist-both").replace(duration=0.3)
    X = _random(kind, 11, seed=2)
    full = evaluate_batch(kind, X, sc, timing="sampled", control_dt=1e-3, deployment=dep,
                          backend="numba")
    bound = np.where(np.arange(11) % 3 == 0, 0.5 * full.cof, np.inf)
    a, b = _both(kind, X, sc, timing="sampled", control_dt=1e-3, deployment=dep,
                 stop_above=bound)
    _same(a, b)
    plain = evaluate_batch(kind, X, sc, timing="sampled", control_dt=1e-3, backend="c",
                           deployment=dataclasses.replace(dep, predictor="none"))
    assert not np.array_equal(plain.cof, full.cof)  # the prediction was used


@needs_lanes
@pytest.mark.parametrize("kind", ["fohflc", "iohflc"])
@pytest.mark.parametrize("memory", [0.005, 0.05])
def test_grunwald_letnikov_bit_for_bit(kind, memory):
    """Shift registers of N past inputs per operator; an integer order beside them keeps its
    sections, so lanes of one vector mix both realisations."""
    X = _random(kind, 10, seed=7)
    if kind == "fohflc":
        names = list(get_kind(kind).layout.names)
        X[::3, names.index("gamma1")] = 1.0
    opts = OperatorOptions(fo_discretization="grunwald-letnikov", gl_memory=memory)
    sc = get_scenario("dist-both").replace(duration=0.2)
    dep = Deployment.from_profile("industrial", 1e-3)
    for d in (None, dep):
        a, b = _both(kind, X, sc, timing="sampled", control_dt=1e-3, options=opts,
                     deployment=d)
        _same(a, b)
