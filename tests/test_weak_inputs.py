"""The last weak inputs (issue 20): each gets a ValueError naming it, before any work starts.

1. ``str``, ``bool`` and ``complex`` where numbers are expected (NumPy casts a bool array to
   0/1 and drops an imaginary part with only a warning): env actions, plant and scenario
   parameters, tuner bounds, objective values, controller parameters.
2. Memories whose size grows with their value: a measurement delay and a Grünwald–Letnikov
   memory are capped at `fohflc_gym.validation.MAX_MEMORY_SAMPLES` samples.
3. A control period given with continuous timing, which would ignore it: an error.
4. Physically impossible plants: a centre of mass beyond its link.
5. A policy or gains path that is a folder.
6. Learned models' records carry SHA-256 digests: an edited record is refused (or loaded with
   ``trust_edited_record``), a malformed one gets an error naming the field; the digest covers
   the weights too.
7. A measurement delay as long as the episode or longer, where the control period and the
   duration are both known.
8. ``scenario=`` given beside ``scenarios=``: an error naming both, not one dropped.
9. The record tool's command line and YAML files with tags: one-line errors naming the file.
"""

from __future__ import annotations

import dataclasses
import json
import shutil
import warnings
import zipfile
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from _helpers import read_zip_json, replace_zip_members
from conftest import short_scenario

import fohflc_gym  # noqa: F401  (registers the envs)
import tuners
from agents import PID, POLICIES
from fohflc_gym import validation as check
from fohflc_gym.control import get_kind
from fohflc_gym.control.options import OperatorOptions
from fohflc_gym.deployment import Deployment
from fohflc_gym.disturbance import Disturbance
from fohflc_gym.envs.gain_tuning import GainTuningEnv
from fohflc_gym.envs.two_link_arm import TwoLinkArmEnv
from fohflc_gym.envs.two_link_arm_vector import TwoLinkArmVectorEnv, randomized_scenario
from fohflc_gym.evaluate import evaluate, evaluate_batch, run_packed
from fohflc_gym.fractional import FractionalOperator
from fohflc_gym.objective import ControllerObjective
from fohflc_gym.payload import PayloadSchedule
from fohflc_gym.plant import PlantParams
from fohflc_gym.scenarios import Scenario
from fohflc_gym.trajectory import Trajectory
from tuners.space import Space

SHORT = short_scenario(0.05)
PID_KIND = get_kind("pid")
X_PID = PID_KIND.layout.to_vector(PID_KIND.default_params)
X_FOHFLC = get_kind("fohflc").layout.to_vector(get_kind("fohflc").default_params)
#: What NumPy would cast to float64 silently (bool, str) or with a mere warning (complex).
NOT_NUMBERS = {"str": np.array(["1", "2"]), "bool": np.array([True, False]),
               "complex": np.array([1 + 1j, 0]), "str list": ["1", 2], "bool list": [True, 0],
               "complex list": [1j, 0]}


# -- 1. numbers given as str, bool or complex ------------------------------------------------

@pytest.mark.parametrize("what", list(NOT_NUMBERS))
def test_arm_env_step_refuses_non_numbers_and_changes_nothing(what):
    env = TwoLinkArmEnv(SHORT)
    env.reset(seed=0)
    env.step(np.array([1.0, -1.0]))
    state, t = env.state, env.t
    with pytest.raises(ValueError, match=r"^action must be real numbers \(joint torques"):
        env.step(NOT_NUMBERS[what])
    assert env.t == t and np.array_equal(env.state, state)
    # the episode goes on as if nothing happened
    ref = TwoLinkArmEnv(SHORT)
    ref.reset(seed=0)
    ref.step(np.array([1.0, -1.0]))
    assert env.step(np.array([0.5, 0.5]))[1] == ref.step(np.array([0.5, 0.5]))[1]


@pytest.mark.parametrize("what", ["str", "bool", "complex"])
def test_vector_env_and_gain_tuning_refuse_non_numbers(what):
    vec = TwoLinkArmVectorEnv(2, scenario=SHORT)
    vec.reset(seed=0)
    bad = np.stack([NOT_NUMBERS[what]] * 2)
    with pytest.raises(ValueError, match="^action must be real numbers"):
        vec.step(bad)
    env = GainTuningEnv("pid", SHORT)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="^action must be real numbers"):
        env.step(np.resize(NOT_NUMBERS[what], 6))
    # through gym.make too (the registered envs)
    env = gym.make("fohflc_gym/TwoLinkArm-v0", scenario=SHORT)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="^action must be real numbers"):
        env.step(NOT_NUMBERS[what])


@pytest.mark.parametrize("bad", ["0.5", True, 1j, None, np.bool_(True)])
@pytest.mark.parametrize("field", ["m1", "l2", "lc1", "I22", "b11", "g"])
def test_plant_refuses_non_numbers_by_name(field, bad):
    with pytest.raises(ValueError, match=rf"^PlantParams\.{field} must be a finite number"):
        PlantParams(**{field: bad})


def test_plant_stores_floats_and_scaled_factors_are_numbers():
    p = PlantParams(m1=1, l1=np.float32(0.25), lc1=np.array(0.1))
    assert all(type(getattr(p, f)) is float for f in ("m1", "l1", "lc1"))
    for bad in ("1.05", True, 1j):
        with pytest.raises(ValueError, match="^scale factor m1 must be finite and > 0"):
            PlantParams().scaled(m1=bad)


@pytest.mark.parametrize("make, match", [
    (lambda: Scenario("x", duration="4"), r"^Scenario\.duration must be > 0 s"),
    (lambda: Scenario("x", sim_dt=True), r"^Scenario\.sim_dt must be > 0 s"),
    (lambda: Scenario("x", scale=(("m1", "1.05"),)), "^scale factor m1"),
    (lambda: Scenario("x", scale=(("m2", True),)), "^scale factor m2"),
    (lambda: Scenario("x", plant={"m1": 1.0}), r"^Scenario\.plant must be a PlantParams"),
    (lambda: PayloadSchedule((0.0,), ("0.5",), "step"), r"^PayloadSchedule\.values must be"),
    (lambda: PayloadSchedule((True,), (0.5,), "step"), r"^PayloadSchedule\.times must be"),
    (lambda: PayloadSchedule((0.0,), (0.5j,), "step"), r"^PayloadSchedule\.values must be"),
    (lambda: Disturbance("1", 25.0, (1,)), r"^Disturbance\.amplitude must be a finite number"),
    (lambda: Disturbance(True, 25.0, (1,)), r"^Disturbance\.amplitude"),
    (lambda: Disturbance(1.0, 25j, (1,)), r"^Disturbance\.omega"),
    (lambda: Trajectory((0.0, "2.0"), ((0, 0), (1, 1))), r"^Trajectory\.times must be"),
    (lambda: Trajectory((0.0, 2.0), ((0, 0), (1, True))), r"^Trajectory\.positions must be"),
])
def test_scenario_parts_refuse_non_numbers(make, match):
    with pytest.raises(ValueError, match=match):
        make()


@pytest.mark.parametrize("bounds", [[("0", 1)], [(0, 1j)], [(False, True)], [(0, None)],
                                    np.array([["0", "1"]]), [(b"0", 1)]])
def test_tuner_bounds_refuse_non_numbers(bounds):
    with pytest.raises(ValueError, match=r"^bounds must be pairs \(lower, upper\) of finite real"):
        Space(bounds)
    calls = []
    with pytest.raises(ValueError, match="^bounds must be"):
        tuners.get("random")().minimize(lambda X: calls.append(1) or X.sum(1), bounds, budget=4,
                                        seed=0)
    assert calls == []  # before any evaluation


@pytest.mark.parametrize("returns", [
    lambda X: np.array([str(v) for v in X.sum(1)]),
    lambda X: [str(v) for v in X.sum(1)],
    lambda X: X.sum(1) + 1j,
    lambda X: X.sum(1) > 0.5,
    lambda X: [bool(v) for v in X.sum(1) > 0.5],
    lambda X: [None] * len(X),
], ids=["str array", "str list", "complex", "bool array", "bool list", "None"])
def test_objective_values_must_be_real_numbers(returns):
    with pytest.raises(ValueError, match="^the values returned by the objective f must be real "
                                         r"numbers \(NaN for a failed point\)"):
        tuners.get("random")().minimize(returns, [(0, 1)] * 2, budget=4, seed=0)
    # NaN (a failed point) and numbers in lists or object arrays stay accepted
    with pytest.warns(RuntimeWarning, match="NaN"):
        res = tuners.get("random")().minimize(lambda X: np.where(X[:, 0] > 2, 0.0, np.nan),
                                              [(0, 1)] * 2, budget=4, seed=0)
    assert res.n_nan == 4
    ok = tuners.get("random")().minimize(lambda X: np.array(list(X.sum(1)), dtype=object),
                                         [(0, 1)] * 2, budget=4, seed=0)
    assert np.isfinite(ok.fun)


@pytest.mark.parametrize("what", ["str", "bool", "complex"])
def test_controller_vectors_refuse_non_numbers(what):
    x = np.resize(NOT_NUMBERS[what], PID_KIND.layout.dim)
    with pytest.raises(ValueError, match=r"^x must be real numbers \(Kp1, Ki1"):
        PID_KIND.layout.check(x)
    with pytest.raises(ValueError, match="^x must be real numbers"):
        PID_KIND.layout.to_params(list(x))
    with pytest.raises(ValueError, match="^x must be"):
        PID.from_vector(x)
    env = GainTuningEnv("pid", SHORT)
    with pytest.raises(ValueError, match="^x must be real numbers"):
        env.params_to_action(x)


def test_gains_and_parameters_refuse_non_numbers():
    from agents.gains import policy_from_gains

    gains = {**dict(zip(PID_KIND.layout.names, X_PID.tolist(), strict=True)), "Kp1": "300"}
    with pytest.raises(ValueError, match="must be"):
        policy_from_gains("pid", gains, control_dt=1e-3)
    for bad in ("1", True, 1j):
        with pytest.raises(ValueError, match="^Kp1 must be a real number"):
            dataclasses.replace(PID_KIND.default_params, Kp1=bad)
    ctc = get_kind("ctc").default_params
    with pytest.raises(ValueError, match="^model must be a DesignerModel or 'exact'"):
        dataclasses.replace(ctc, model=np.array([1.0, 2.0]))  # was "truth value ... ambiguous"
    for kw, match in ((dict(torque_limit="20"), "^torque_limit must be > 0 N m"),
                      (dict(torque_limit=True), "^torque_limit must be > 0 N m"),
                      (dict(weights=("1", "1")), "^weights must be"),
                      (dict(timing="sampled", control_dt="1e-3"), "^control_dt must be None or")):
        with pytest.raises(ValueError, match=match):
            ControllerObjective("pid", SHORT, **kw)


# -- 2. memories capped in samples -----------------------------------------------------------

DELAY_CAP = r"^delay must be at most 100000 samples of control_dt \(100 s at control_dt = 0.001"


def test_a_huge_delay_is_refused_by_name_before_any_allocation():
    assert check.MAX_MEMORY_SAMPLES == 100_000
    big = Deployment(delay=1e6)  # fine alone: the cap is in samples of a period
    with pytest.raises(ValueError, match=DELAY_CAP):
        TwoLinkArmEnv(SHORT, control_dt=1e-3, delay=1e6)
    with pytest.raises(ValueError, match=DELAY_CAP):
        gym.make("fohflc_gym/TwoLinkArm-v0", control_dt=1e-3, delay=1e6)
    with pytest.raises(ValueError, match=DELAY_CAP):
        TwoLinkArmVectorEnv(2, scenario=SHORT, control_dt=1e-3, delay=1e6)
    with pytest.raises(ValueError, match=DELAY_CAP):
        evaluate_batch("pid", X_PID, SHORT, "sampled", 1e-3, deployment=big)
    with pytest.raises(ValueError, match=DELAY_CAP):
        ControllerObjective("pid", SHORT, "sampled", 1e-3, deployment=big)
    with pytest.raises(ValueError, match=r"^delay must be at most .*1e\+300 s"):
        big = Deployment(delay=1e300)
        big.delay_samples(1e-4)
    # the cap itself is allowed (a 3.2 MB ring buffer), one period more is not
    assert Deployment(delay=100.0).delay_samples(1e-3) == 100_000
    with pytest.raises(ValueError, match="^delay must be at most"):
        Deployment(delay=100.001).delay_samples(1e-3)
    # in an episode longer than the delay (section 7)
    TwoLinkArmEnv(short_scenario(100.1), control_dt=1e-3, delay=100.0).reset(seed=0)


def test_a_huge_gl_memory_is_refused_by_name_before_any_simulation(monkeypatch):
    import fohflc_gym.evaluate as ev

    monkeypatch.setattr(ev, "run_batch", lambda *a, **k: pytest.fail("simulated"))
    cap = (r"^gl_memory must be at most 100000 samples of the sample period \(100 s at the "
           r"sample period = 0.001 s\), got 1000000.0 s")
    gl = OperatorOptions(fo_discretization="grunwald-letnikov", gl_memory=1e6)
    with pytest.raises(ValueError, match=cap):
        evaluate_batch("fohflc", X_FOHFLC, SHORT, "sampled", 1e-3, gl)
    with pytest.raises(ValueError, match=cap):
        POLICIES["fohflc"](options=gl, control_dt=1e-3)
    op = FractionalOperator("derivative", 0.5)
    with pytest.raises(ValueError, match="^gl_memory must be at most"):
        op.gl_block(1e-3, 100.1)
    with pytest.raises(ValueError, match="^gl_memory must be at most"):
        FractionalOperator("derivative", 1.0).gl_block(1e-3, 1e6)  # an integer order too
    blk = op.gl_block(1e-3, 100.0)  # at the cap: 100,000 weights
    assert blk[0, 2] == 100_000


# -- 3. a control period with continuous timing ----------------------------------------------

CONTINUOUS_DT = r"^control_dt is for timing 'sampled': continuous timing has no control period"


def test_control_dt_with_continuous_timing_is_an_error_everywhere(monkeypatch):
    import fohflc_gym.evaluate as ev

    monkeypatch.setattr(ev, "run_batch", lambda *a, **k: pytest.fail("simulated"))
    with pytest.raises(ValueError, match=CONTINUOUS_DT):
        evaluate_batch("pid", X_PID, SHORT, "continuous", 1e-3)
    with pytest.raises(ValueError, match=CONTINUOUS_DT):
        evaluate_batch("pid", X_PID, SHORT, control_dt=1e-3)  # the default timing
    with pytest.raises(ValueError, match=CONTINUOUS_DT):
        evaluate(PID(), SHORT, control_dt=1e-3)
    with pytest.raises(ValueError, match=CONTINUOUS_DT):
        run_packed([PID_KIND.pack(PID_KIND.default_params)], SHORT, "continuous", 1e-3)
    with pytest.raises(ValueError, match=CONTINUOUS_DT):
        ControllerObjective("pid", SHORT, "continuous", 1e-3)
    with pytest.raises(ValueError, match=CONTINUOUS_DT):
        GainTuningEnv("pid", SHORT, control_dt=1e-3)
    with pytest.raises(ValueError, match=CONTINUOUS_DT):
        gym.make("fohflc_gym/GainTuning-v0", controller="pid", control_dt=1e-3)


def test_control_dt_none_is_the_default_and_sampled_keeps_it():
    a = evaluate_batch("pid", X_PID, SHORT, "continuous", None)
    b = evaluate_batch("pid", X_PID, SHORT)
    assert a.cof.tolist() == b.cof.tolist() and a.config["control_dt"] is None
    s = evaluate_batch("pid", X_PID, SHORT, "sampled", 1e-3)
    assert s.config["control_dt"] == 1e-3
    assert ControllerObjective("pid", SHORT).control_dt is None


def test_fohflc_tune_and_simulate_refuse_control_dt_with_continuous_timing(tmp_path, capsys):
    from fohflc.cli import main

    out = tmp_path / "tune"
    assert main(["tune", "--controller", "pid", "--control-dt", "1e-3", "--duration", "0.05",
                 "--budget", "2", "--tuner", "random", "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "--control-dt is for timing 'sampled'" in err and "would be ignored" in err
    assert not out.exists()  # before any work, nothing written
    assert main(["compare-tuners", "--controller", "pid", "--control-dt", "1e-3", "--budget",
                 "2", "--tuners", "random", "--seeds", "1", "--duration", "0.05", "--out",
                 str(tmp_path / "cmp"), "--quiet"]) == 2
    assert "--control-dt is for timing 'sampled'" in capsys.readouterr().err
    assert main(["simulate", "--controller", "pid", "--gains", "default", "--control-dt",
                 "1e-3", "--out", str(tmp_path / "sim")]) == 2
    assert "--control-dt is for timing 'sampled'" in capsys.readouterr().err
    assert not (tmp_path / "sim").exists()


# -- 4. physically impossible plants ---------------------------------------------------------

@pytest.mark.parametrize("kw, match", [
    (dict(lc1=0.3), r"^PlantParams\.lc1 must be <= l1 \(the centre of mass of link 1 lies on "
                    r"the link\), got lc1 = 0.3 m > l1 = 0.2032 m"),
    (dict(lc2=0.2), r"^PlantParams\.lc2 must be <= l2"),
    (dict(l2=0.05), r"^PlantParams\.lc2 must be <= l2"),  # a link shorter than its lc
    (dict(lc1=-0.01), r"^PlantParams\.lc1 must be >= 0"),
    (dict(m1=0.0), r"^PlantParams\.m1 must be > 0"),
    (dict(I11=-1e-3), r"^PlantParams\.I11 must be > 0"),
    (dict(l1=-0.2), r"^PlantParams\.l1 must be > 0"),
    (dict(b21=-0.1), r"^PlantParams\.b21 must be >= 0"),
    (dict(g=np.inf), r"^PlantParams\.g must be a finite number"),
])
def test_impossible_plants_are_refused(kw, match):
    with pytest.raises(ValueError, match=match):
        PlantParams(**kw)
    with pytest.raises(ValueError, match=match):
        Scenario("x", plant=PlantParams(**{**dataclasses.asdict(PlantParams()), **kw}))


def test_scaled_plants_are_checked_too():
    assert PlantParams(lc2=PlantParams().l2).lc2 == PlantParams().l2  # on its end: allowed
    with pytest.raises(ValueError, match=r"^PlantParams\.m1 must be a finite number"):
        PlantParams(m1=1e308).scaled(m1=10.0)  # overflows to inf
    with pytest.raises(ValueError, match=r"^PlantParams\.m1 must be a finite number"):
        Scenario("x", plant=PlantParams(m1=1e308), scale=(("m1", 10.0),))
    with pytest.raises(ValueError, match=r"^PlantParams\.m2 must be a finite number"):
        randomized_scenario(Scenario("x", plant=PlantParams(m2=1e308)), {"m2": 10.0}
                            ).plant_params()
    # a study's edit of the plant goes through the same checks
    with pytest.raises(ValueError, match=r"^PlantParams\.lc2 must be <= l2"):
        dataclasses.replace(PlantParams(), l2=0.05)


# -- 5. a policy or gains path that is a folder ----------------------------------------------

def test_a_folder_is_not_a_policy_or_gains_file(tmp_path, capsys):
    from agents.gains import policy_from_gains, read_gains
    from agents.rl.policies import inspect_model, load_learned
    from fohflc.cli import main

    run = tmp_path / "run.zip"
    run.mkdir()
    with pytest.raises(ValueError, match=rf"^policy file {run} is a folder, not a file$"):
        load_learned(run)
    with pytest.raises(ValueError, match="is a folder, not a file"):
        inspect_model(run)
    (run / "best_model.zip").write_bytes(b"")
    with pytest.raises(ValueError, match=r"is a folder, not a file \(it holds best_model.zip: "
                                         r"pass one of them, e\.g\. .*best_model\.zip\)"):
        load_learned(str(run))
    with pytest.raises(ValueError, match=rf"^gains file {run} is a folder, not a file"):
        read_gains(run)
    with pytest.raises(ValueError, match=rf"^gains file {run} is a folder, not a file"):
        policy_from_gains("pid", str(run), control_dt=1e-3)
    with pytest.raises(ValueError, match="^policy file must be a path, got 3"):
        check.existing_file("policy file", 3)
    out = tmp_path / "ev"
    assert main(["evaluate", "--policy", str(run), "--scenarios", "nominal", "--out", str(out),
                 "--no-progress-bar"]) == 2
    assert "is a folder, not a file" in capsys.readouterr().err
    assert not out.exists()  # refused before the output folder was made
    assert main(["simulate", "--controller", "pid", "--gains", str(run), "--out",
                 str(tmp_path / "sim")]) == 2
    assert "is a folder, not a file" in capsys.readouterr().err


# -- 6. the records of learned models carry digests ------------------------------------------

def _models_dir():
    from agents.rl.policies import MODELS_DIR, SHIPPED

    if not all((MODELS_DIR / f).is_file() for f in SHIPPED.values()):
        pytest.skip("shipped models not built")
    return MODELS_DIR


def _raw_record(path: Path) -> dict:
    return read_zip_json(path, "fohflc_gym.json")


def _edit_record(path: Path, record) -> None:
    """Replace a zip's record as a text editor would: no digest recomputed."""
    replace_zip_members(path, **{"fohflc_gym.json": json.dumps(record).encode()})


def test_shipped_records_carry_their_digests():
    from agents.rl.policies import SHIPPED
    from agents.rl.record import FILE_DIGEST, RECORD_DIGEST, digest, file_digest, read_shipped

    models = _models_dir()
    records = read_shipped()
    assert set(records) == set(SHIPPED)
    for name, entry in records.items():
        assert entry["file"] == SHIPPED[name]
        assert entry[FILE_DIGEST] == file_digest(models / entry["file"])
        assert entry[RECORD_DIGEST] == digest(entry)


def test_an_edited_shipped_record_or_model_is_refused(tmp_path):
    from agents.rl.policies import inspect_model
    from agents.rl.record import SHIPPED_RECORDS, read_shipped, verify_model, write_meta

    models = _models_dir()
    shutil.copy(models / SHIPPED_RECORDS, tmp_path / SHIPPED_RECORDS)
    shutil.copy(models / "ppo.zip", tmp_path / "ppo.zip")
    records = tmp_path / SHIPPED_RECORDS
    zp = tmp_path / "ppo.zip"
    meta = inspect_model(zp).meta
    verify_model(zp, meta, "ppo", records=records)  # as shipped: fine
    data = json.loads(records.read_text())
    data["ppo"]["cof_nominal"] = 0.001  # a better COF, typed in
    records.write_text(json.dumps(data, indent=2))
    with pytest.raises(ValueError, match=r"\['ppo'\] does not match its SHA-256 digest "
                                         r"\(record_sha256\): it was edited"):
        read_shipped(records)
    with pytest.raises(ValueError, match="trust_edited_record=True .*--trust-record"):
        verify_model(zp, meta, "ppo", records=records)
    with pytest.warns(UserWarning, match="loaded anyway"):
        verify_model(zp, meta, "ppo", records=records, trust=True)
    del data["ppo"]["record_sha256"]
    records.write_text(json.dumps(data, indent=2))
    with pytest.raises(ValueError, match="lacks 'record_sha256'"):
        read_shipped(records)
    # the model's own record edited: it no longer matches its own digest, and, re-signed, its
    # zip no longer matches its entry's file_sha256
    shutil.copy(models / SHIPPED_RECORDS, records)
    _edit_record(zp, {**meta, "env_kwargs": {**meta["env_kwargs"], "torque_limit": 40.0}})
    with pytest.raises(ValueError, match=r"ppo.zip: its fohflc-gym record does not match its "
                                         r"SHA-256 digest \(record_sha256\)"):
        verify_model(zp, _raw_record(zp), "ppo", records=records)
    write_meta(zp, _raw_record(zp))
    with pytest.raises(ValueError, match=r"ppo.zip does not match the SHA-256 \(file_sha256\)"):
        verify_model(zp, _raw_record(zp), "ppo", records=records)


def test_an_edited_record_is_refused_unless_trusted(tmp_path):
    from agents.rl.policies import load_learned, write_meta
    from agents.rl.record import RECORD_DIGEST, digest, main

    zp = tmp_path / "ppo.zip"
    shutil.copy(_models_dir() / "ppo.zip", zp)
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        ref = load_learned(zp)
    assert not [w for w in seen if "digest" in str(w.message)]  # a shipped copy: vouched for
    meta = _raw_record(zp)
    before = zp.read_bytes()
    write_meta(zp, meta)  # the project's writer signs the record: the shipped one is signed
    signed = _raw_record(zp)
    assert signed[RECORD_DIGEST] == digest(signed)
    assert signed == meta and zp.read_bytes() == before  # re-signing changes nothing
    assert load_learned(zp).control_dt == ref.control_dt
    _edit_record(zp, {**signed, "env_kwargs": {**signed["env_kwargs"], "control_dt": 0.02}})
    with pytest.raises(ValueError, match=r"ppo.zip: its fohflc-gym record does not match its "
                                         r"SHA-256 digest \(record_sha256\)"):
        load_learned(zp)
    with pytest.warns(UserWarning, match="loaded anyway"):
        assert load_learned(zp, trust_edited_record=True).control_dt == 0.02
    assert main(["sign", str(zp)]) == 0  # an edit made on purpose, re-signed
    assert load_learned(zp).control_dt == 0.02
    # a record without a digest that no shipped entry vouches for loads, with a warning
    _edit_record(zp, {k: v for k, v in meta.items() if k != RECORD_DIGEST})
    with pytest.warns(UserWarning, match="carries no SHA-256 digest"):
        load_learned(zp)


def test_the_cli_takes_trust_record(tmp_path, capsys):
    from fohflc.cli import main

    zp = tmp_path / "ppo.zip"
    shutil.copy(_models_dir() / "ppo.zip", zp)
    meta = _raw_record(zp)
    from agents.rl.policies import write_meta

    write_meta(zp, meta)
    _edit_record(zp, {**_raw_record(zp), "train": {"seed": 99}})
    args = ["evaluate", "--policy", str(zp), "--scenarios", "nominal", "--plots", "none",
            "--no-reference", "--no-progress-bar"]
    assert main([*args, "--out", str(tmp_path / "a")]) == 2
    assert "does not match its SHA-256 digest" in capsys.readouterr().err
    with pytest.warns(UserWarning, match="loaded anyway"):
        assert main([*args, "--trust-record", "--out", str(tmp_path / "b")]) == 0


@pytest.mark.parametrize("change, match", [
    (lambda m: [m], "it must be a JSON object, got list"),
    (lambda m: {k: v for k, v in m.items() if k != "algo"}, "it lacks 'algo'"),
    (lambda m: {**m, "algo": "dqn"}, r"algo must be one of \['sac', 'td3', 'ppo'\]"),
    (lambda m: {**m, "env_kwargs": "nominal"}, "env_kwargs must be a dict, got 'nominal'"),
    (lambda m: {**m, "env_kwargs": {"scenario": "nominal"}}, "env_kwargs lacks 'control_dt'"),
    (lambda m: {**m, "env_kwargs": {**m["env_kwargs"], "control_dt": "0.01"}},
     "env_kwargs.control_dt must be a finite number > 0, got '0.01'"),
    (lambda m: {**m, "env_kwargs": {**m["env_kwargs"], "torque_limit": True}},
     "env_kwargs.torque_limit must be a number > 0 or inf, got True"),
    (lambda m: {**m, "residual": {"base": "fohflc", "params": {"Kp1": "1"},
                                  "residual_scale": 5.0}},
     "residual.params.Kp1 must be a finite number, got '1'"),
    (lambda m: {**m, "residual": ["fohflc"]}, "residual must be a dict or null"),
    (lambda m: {**m, "normalize": {"mean": [0.0], "var": "x", "epsilon": 1e-8,
                                   "clip_obs": 10.0}}, "normalize.var must be a list"),
    (lambda m: {**m, "policy": {**m["policy"], "observation_shape": [15.0]}},
     "policy.observation_shape must be a list of integers > 0"),
    (lambda m: {**m, "obs_asinh_scale": [0.01, "1"]}, "obs_asinh_scale must be a list"),
    (lambda m: {**m, "format": "2"}, "format must be an integer"),
])
def test_a_malformed_record_gets_an_error_naming_the_field(tmp_path, change, match):
    from agents.rl.policies import load_learned, write_meta

    zp = tmp_path / "ppo.zip"
    shutil.copy(_models_dir() / "ppo.zip", zp)
    bad = change(_raw_record(zp))
    _edit_record(zp, bad)
    with pytest.raises(ValueError, match=match):
        load_learned(zp, trust_edited_record=True)
    if isinstance(bad, dict):  # signed by the writer, still malformed: refused alike
        write_meta(zp, bad)
        with pytest.raises(ValueError, match=match):
            load_learned(zp)


# -- 7. a delay as long as the episode -------------------------------------------------------

def test_delay_within_episode():
    check.delay_within_episode(4, 5)
    check.delay_within_episode(0, 1)
    with pytest.raises(ValueError, match=r"^delay must be shorter than the episode \(5 samples\), "
                                         r"got 5 samples"):
        check.delay_within_episode(5, 5)
    with pytest.raises(ValueError, match=r"delay must be shorter than the episode \(0\.05 s, 5 "
                                         r"samples\), got 0\.06 s \(6 samples of 0\.01 s\)"):
        check.delay_within_episode(6, 5, 0.01)


def test_the_envs_refuse_a_delay_as_long_as_the_episode():
    short = short_scenario(0.05)  # 5 samples of 0.01 s
    TwoLinkArmEnv(scenario=short, control_dt=0.01, delay=0.04)  # 4 samples: accepted
    with pytest.raises(ValueError, match=r"delay must be shorter than the episode \(0\.05 s"):
        TwoLinkArmEnv(scenario=short, control_dt=0.01, delay=0.05)
    with pytest.raises(ValueError, match="delay must be shorter than the episode"):
        gym.make("fohflc_gym/TwoLinkArm-v0", scenario=short, control_dt=0.01, delay=1.0)
    with pytest.raises(ValueError, match="delay must be shorter than the episode"):
        TwoLinkArmVectorEnv(2, scenario=short, control_dt=0.01, delay=0.05)
    with pytest.raises(ValueError, match="delay must be shorter than the episode"):
        TwoLinkArmVectorEnv(2, scenario=short, control_dt=0.01,
                            deployment={"profile": "industrial", "delay": 0.2})
    with pytest.raises(ValueError, match="delay must be shorter than the episode"):
        TwoLinkArmVectorEnv(2, scenarios=[short], control_dt=0.01, delay=0.05)


def test_a_reset_to_a_shorter_scenario_refuses_the_delay_and_changes_nothing():
    env = TwoLinkArmEnv(control_dt=0.01, delay=0.1)  # nominal: 4 s, 400 samples
    obs, _ = env.reset(seed=0)
    env.step(np.array([1.0, 1.0]))
    state, t = env.state, env.t
    with pytest.raises(ValueError, match="delay must be shorter than the episode"):
        env.reset(options={"scenario": short_scenario(0.05)})
    assert env.t == t and np.array_equal(env.state, state)
    assert env.scenario.name == "nominal"
    env.reset(options={"scenario": short_scenario(0.2)})  # 20 samples > 10: accepted
    venv = TwoLinkArmVectorEnv(2, control_dt=0.01, delay=0.1)
    venv.reset(seed=0)
    with pytest.raises(ValueError, match="delay must be shorter than the episode"):
        venv.reset(options={"scenario": short_scenario(0.05)})


# -- 8. scenario= beside scenarios= ----------------------------------------------------------

def test_the_vector_env_refuses_scenario_beside_scenarios():
    with pytest.raises(ValueError, match=r"scenario and scenarios exclude each other .*"
                                         r"scenario='dist-both' and scenarios=\['nominal'\]"):
        TwoLinkArmVectorEnv(2, scenario="dist-both", scenarios=["nominal"])
    with pytest.raises(ValueError, match="scenario and scenarios exclude each other"):
        gym.make_vec("fohflc_gym/TwoLinkArm-v0", num_envs=2,
                     vectorization_mode="vector_entry_point", scenario="nominal",
                     scenarios="all")
    assert TwoLinkArmVectorEnv(2, scenarios=["dist-both"]).config.scenario.name == "dist-both"
    assert TwoLinkArmVectorEnv(2, scenario="dist-both").config.scenario.name == "dist-both"
    assert TwoLinkArmVectorEnv(2).config.scenario.name == "nominal"  # the default


def test_training_over_scenarios_keeps_the_yamls_scenario_for_evaluation():
    pytest.importorskip("stable_baselines3")
    from agents.rl.train import make_arm_vec_env

    kw = {"scenario": "nominal", "control_dt": 0.01, "torque_limit": 20.0}
    venv = make_arm_vec_env(2, kw, "native", {"scenarios": ["dist-both", "nominal"]})
    assert [sc.name for sc in venv.venv.scenarios] == ["dist-both", "nominal"]


# -- 6 (cont.). the digests cover the weights ------------------------------------------------

#: The SHA-256 of each shipped zip's policy.pth, as trained and shipped: the records' digests
#: were added later without touching the weights.
SHIPPED_WEIGHTS = {
    "ppo.zip": "0c4c76cd751c20c99606528385da3c6b8cc6546b52d92088d9b74166766bdb7d",
    "sac.zip": "f009972388d9d1ac114e4367a73255e989752fbe4906bedfc039469069d1b0eb",
    "residual_sac.zip": "1bef9b0921d40589e64fc09f60b602324e7df02d3806d84d7c11365ab4ce4771",
}


def test_the_shipped_zips_records_cover_their_weights():
    import hashlib

    from agents.rl.record import RECORD_DIGEST, WEIGHTS_DIGEST, WEIGHTS_NAME, digest

    models = _models_dir()
    for name, weights in SHIPPED_WEIGHTS.items():
        record = _raw_record(models / name)
        with zipfile.ZipFile(models / name) as z:
            assert hashlib.sha256(z.read(WEIGHTS_NAME)).hexdigest() == weights
        assert record[WEIGHTS_DIGEST] == weights
        assert record[RECORD_DIGEST] == digest(record)


def _replace_weights(path: Path) -> None:
    """Swap a zip's policy.pth for slightly other weights of the same architecture, leaving its
    record alone (as a file manager would)."""
    import io

    torch = pytest.importorskip("torch")
    with zipfile.ZipFile(path) as z:
        state = torch.load(io.BytesIO(z.read("policy.pth")), weights_only=True)
    state = {k: v * 1.001 if v.is_floating_point() else v for k, v in state.items()}
    buf = io.BytesIO()
    torch.save(state, buf)
    replace_zip_members(path, **{"policy.pth": buf.getvalue()})


def test_replaced_weights_are_refused_unless_trusted(tmp_path):
    from agents.rl.policies import load_learned
    from agents.rl.record import main

    zp = tmp_path / "ppo.zip"
    shutil.copy(_models_dir() / "ppo.zip", zp)
    obs = np.linspace(-1.0, 1.0, 15)
    ref = load_learned(zp).predict(obs)[0]
    _replace_weights(zp)
    with pytest.raises(ValueError) as err:
        load_learned(zp)
    msg = str(err.value)
    assert "\n" not in msg and msg.startswith(f"{zp}: its weights (policy.pth) do not match the "
                                              "SHA-256 digest its record holds (weights_sha256)")
    assert "--trust-record" in msg and "trust_edited_record=True" in msg
    with pytest.warns(UserWarning, match="loaded anyway"):
        assert not np.array_equal(load_learned(zp, trust_edited_record=True).predict(obs)[0],
                                  ref)
    assert main(["sign", str(zp)]) == 0  # weights changed on purpose, re-signed
    load_learned(zp)


def test_a_record_whose_digest_does_not_cover_the_weights_warns(tmp_path):
    from agents.rl.policies import load_learned
    from agents.rl.record import WEIGHTS_DIGEST, sign

    zp = tmp_path / "ppo.zip"
    shutil.copy(_models_dir() / "ppo.zip", zp)
    old = sign({k: v for k, v in _raw_record(zp).items() if k != WEIGHTS_DIGEST})
    _edit_record(zp, old)  # signed as train-rl signed records before weights_sha256
    with pytest.warns(UserWarning, match="digest does not cover its weights"):
        load_learned(zp)


# -- 9. the record tool's command line and YAML tags -----------------------------------------

@pytest.mark.parametrize("make, match", [
    (lambda d: d / "missing.zip", "the file to sign {p} does not exist"),
    (lambda d: d, "the file to sign {p} is a folder, not a file"),
    (lambda d: _write(d / "notes.txt", "x"), "{p} is neither a model .zip nor a shipped"),
    (lambda d: _write(d / "m.zip", "not a zip"), "{p} is not a readable zip file"),
    (lambda d: _write(d / "shipped.json", "{"), "{p} cannot be read as JSON"),
    (lambda d: _write(d / "shipped.json", "[1]"), r"{p} must be a JSON object \{name: entry\}"),
    (lambda d: _write(d / "shipped.json", '{"sac": {"file": "../sac.zip"}}'),
     r"{p} \['sac'\]: an entry must be a JSON object whose file names a zip beside"),
])
def test_record_sign_refuses_in_one_line_naming_the_file(tmp_path, capsys, make, match):
    import re

    from agents.rl.record import main

    path = make(tmp_path)
    before = path.read_bytes() if path.is_file() else None
    assert main(["sign", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert re.search(match.replace("{p}", re.escape(str(path))), err), err
    assert (path.read_bytes() if path.is_file() else None) == before  # nothing written


def test_record_sign_refuses_a_zip_without_a_record(tmp_path, capsys):
    from agents.rl.record import main

    zp = tmp_path / "plain.zip"
    with zipfile.ZipFile(zp, "w") as z:
        z.writestr("data", "{}")
    assert main(["sign", str(zp)]) == 2
    assert f"{zp} has no fohflc-gym record (fohflc_gym.json) to sign" in capsys.readouterr().err


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


EVIL_YAML = """fohflc_gym/TwoLinkArm-v0:
  n_timesteps: !!python/object/apply:os.system ["touch {marker}"]
  policy: MlpPolicy
"""


def test_yaml_tags_are_refused_in_one_line_and_never_run(tmp_path):
    pytest.importorskip("yaml")
    from agents.rl.config import load_hyperparams
    from agents.rl.zoo import read_zoo_config

    marker = tmp_path / "ran"
    path = _write(tmp_path / "evil.yml", EVIL_YAML.format(marker=marker))
    for load, what in ((lambda p: load_hyperparams("sac", p), "hyperparameter file"),
                       (read_zoo_config, "Zoo config")):
        with pytest.raises(ValueError) as err:
            load(path)
        msg = str(err.value)
        assert "\n" not in msg
        assert msg.startswith(f"{what} {path}, line 2: the YAML tag "
                              "!!python/object/apply:os.system is not allowed")
        assert "safe loader" in msg and "plain data only" in msg
    assert not marker.exists()
    bad = _write(tmp_path / "bad.yml", "a: [1, 2\nb: 3\n")
    with pytest.raises(ValueError, match=r"^hyperparameter file .*bad.yml, line 2: not valid "
                                         r"YAML \(expected ',' or '\]', but got ':'\)$"):
        load_hyperparams("sac", bad)


def test_the_zoo_configs_ordered_dict_tag_still_loads(tmp_path):
    pytest.importorskip("yaml")
    from agents.rl.zoo import read_zoo_config

    path = _write(tmp_path / "config.yml", "!!python/object/apply:collections.OrderedDict\n"
                                           "- - - n_timesteps\n    - 1000\n  - - policy\n"
                                           "    - MlpPolicy\n")
    assert read_zoo_config(path) == {"n_timesteps": 1000, "policy": "MlpPolicy"}
